"""The wrist-force part of the flight controller's tick: what a wrist sample becomes.

:class:`WristForceTick` is a mixin of :class:`~uam_fc.flight_controller.FlightController`
(its state lives there, see ``FlightController.reset``): on every base tick that brings a
wrist sample the controller calls :meth:`WristForceTick._force_tick`, which compensates the
reading (tool load and sensor bias, :mod:`uam_fc.control.wrist_ft`), low-passes it twice
(the force loop's ``contact.force_filter_tau`` and the touch signal's
``contact.touch_filter_tau``) and hands both, along the plane normal, to the admittance's
contact detection and the guard's force check
(:meth:`uam_fc.control.contact_admittance.ContactAdmittance.sense`), at the sensor's rate
rather than the arm loop's (docs/contact-touchdown.md). Hot path: Python floats only.
"""

from __future__ import annotations

import numpy as np

from .controller_io import Setpoints
from .geometry import rotmat9
from .messages import ArmState
from .vectors import dot3, floats, mv, norm3

__all__ = ["WristForceTick", "GROUND_TARE"]

#: The wrist sensor's tare "step" on the ground before take-off (contact steps count from 0).
GROUND_TARE = -1


class WristForceTick:
    """The wrist-sample methods of the flight controller (a mixin; see the module docstring)."""

    def _force_tick(self, t_s: float, est, sp: Setpoints) -> None:
        """A new wrist sample: the contact force filtered (:meth:`_contact_force`) and the
        touch signal with it, then contact detection and the guard's force check
        (:meth:`ContactAdmittance.sense`), at the sensor's rate rather than the arm loop's."""
        a = self.arm_state
        t_prev = self._t_force
        self._t_force = a.t_s
        dt = self.dt_nominal if t_prev is None else min(max(a.t_s - t_prev, self.dt_nominal), 0.05)
        R = rotmat9(*est[2])
        ff = self._contact_force(t_s, a, est, R, sp, dt)
        ft = self._f_touch
        pressing = sp.ee is not None and sp.contact is not None
        if pressing:
            n = floats(sp.contact.normal_ned)
            f_n, f_touch = dot3(mv(R, *ff), n), dot3(mv(R, *ft), n)
            f_cmd = float(sp.contact.force_n)
        else:
            f_n, f_touch, f_cmd = norm3(ff), norm3(ft), 0.0
        self.admittance.sense(t_s, f_n, f_touch, self._force_bad, f_cmd, pressing)

    def _contact_force(self, t_s: float, a: ArmState, est, R, sp: Setpoints, dt: float) -> list:
        """The wrist force (FRD, floats), compensated (:meth:`_wrist_force`), faded after a
        guard trip while the reading is bad, and low-passed; without the wrist sensor the last
        filtered value (zero)."""
        ff = self._f_tip_filt
        if not self._wrist:
            return ff
        fm = floats(a.f_tip_frd)
        wf = self.params.wrist_ft
        if wf.compensate_tool or wf.tare or wf.track_bias:
            # the raw reading (its faults judged in _take_arm) less the tool load and bias
            fm = self._wrist_force(t_s, a, fm, est, R, sp, dt)
        fm = self.admittance.fade(t_s, fm, self._force_bad)
        pc = self.params.contact
        alpha = min(1.0, dt / max(pc.force_filter_tau, 1e-6))
        ff = [ff[0] + alpha * (fm[0] - ff[0]), ff[1] + alpha * (fm[1] - ff[1]), ff[2] + alpha * (fm[2] - ff[2])]
        ft = self._f_touch  # the touch signal: the same force, lightly filtered
        alpha = min(1.0, dt / max(pc.touch_filter_tau, 1e-6))
        self._f_touch = [
            ft[0] + alpha * (fm[0] - ft[0]),
            ft[1] + alpha * (fm[1] - ft[1]),
            ft[2] + alpha * (fm[2] - ft[2]),
        ]
        self._f_tip_filt = ff
        self.f_tip_frd_filt = np.array(ff)
        return ff

    def _wrist_force(self, t_s: float, a: ArmState, fm: list, est, R, sp: Setpoints, dt: float) -> tuple:
        """The contact force from the raw wrist reading ``fm`` (FRD): less the tool load and the
        sensor bias (:mod:`uam_fc.control.wrist_ft`), tared on the ground before take-off (the
        start-up zero: without it a flight with no contact step fed the whole bias forward) and
        in free air while a contact step is armed, the bias tracked along the normal from the
        I&I estimate while pressing."""
        pressing = sp.ee is not None and sp.contact is not None
        step = sp.task.step if sp.task is not None else (None if self.airborne else GROUND_TARE)
        # d_hat is a force estimate with I&I on, or the PID baseline's integrator force
        estimate = self.airborne and (self.params.features.force_estimator or self._use_pid)
        return self.wrist_ft.update(
            t_s,
            fm,
            a.q,
            a.qdot,
            self.arm_setpoint.qddot_ref,
            est[3],
            self.specific_force_frd,
            force_ok=not self._force_bad,
            step=step,
            pressing=pressing,
            in_contact=self.admittance.in_contact,
            d_hat_ned=self.d_hat_ned.tolist() if estimate else None,
            R_ned_frd=R,
            normal_ned=floats(sp.contact.normal_ned) if pressing else None,
            f_ff_frd=self._f_tip_filt if (self._ff and self._contact_ff) else None,
            tau_s=self.params.contact.force_filter_tau,
            dt=dt,
            refresh_load=self.tick % self.arm_div == 0,  # the load's inverse dynamics at the arm rate
        )
