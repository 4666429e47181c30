"""Contact admittance along a plane normal, with the contact guard armed by the mission.

While the mission presses the tool on a plane with unit normal ``n`` (NED, out of the
surface) at ``F_d`` newtons, the tool reference moves into the surface by

    depth_dot = g k_i (F_d - F),   0 <= depth <= max_depth
    p_ee' = p_ee - n (depth + g k_p (F_d - F))

with ``F`` the measured normal force (the wrist sensor's, or the sensorless estimate) and
``g`` the chatter scale (:mod:`uam_fc.control.chatter`): a PI admittance whose gains are cut
while the force reverses faster than a surface of the tuned stiffness would make it. A
bad force reading (non-finite or frozen) holds the depth still.

The contact guard (:mod:`uam_fc.control.contact_guard`) is armed from the contact step's
start to its end; once it trips, the commanded force and the depth ramp to zero over
``abort_ramp_s`` and the tool backs off the surface, also while the mission retracts
(the plane no longer commanded, the last one remembered).

With the wrist sensor the force is judged on every wrist sample (:meth:`ContactAdmittance.sense`,
at the sensor's rate): contact on the way in is detected on the touch signal (the force lightly
low-passed) and latched, and from that sample on the approach's tool reference stays where it
was last commanded until the mission presses (at most :data:`TOUCH_HOLD_S`: the touchdown,
docs/contact-touchdown.md); the guard checks the touch
signal against its force limit on every sample too.

Pure: the state is the depth, the last pressed plane's normal, the guard and the chatter
scale; the inputs are this arm tick's samples and setpoints (plain floats, NED).
"""

from __future__ import annotations

import math

from ..vectors import norm3
from .chatter import ChatterScale
from .contact_guard import ContactGuard, GuardInput

__all__ = ["ContactAdmittance", "TOUCH_HOLD_S", "TOUCH_PERSIST_S"]

#: s, how long the touch signal must stay above the contact threshold before a touch is declared
#: (three samples at 500 Hz): a single sample's excursion in free air (the tool's vibration
#: under VIO-class sensing reads up to ~0.3 N for one sample) is no touch; a real touch keeps
#: rising. Part of the touchdown law's stop delay (:mod:`uam_fc.control.touchdown`).
TOUCH_PERSIST_S = 0.004

#: s, longest the tool reference stays stopped at a touch the mission does not take up (a touch
#: outside its approach, e.g. in the transfer: the sequencer acts on contact in the approach only)
TOUCH_HOLD_S = 0.05


class ContactAdmittance:
    """See the module docstring. Per arm tick: :meth:`follow_task`, then :meth:`press` while a
    plane is commanded, :meth:`approach` while the tool has a NED target without one, or
    :meth:`release` while it has a body-fixed one.

    Read-only state for telemetry: ``force_n`` (the normal force the last tick judged),
    ``in_contact``, ``depth_m``, ``guard`` (its ``reason``, ``limit_n``, ``abort``) and
    ``chatter.scale``.
    """

    def __init__(self, params) -> None:
        """``params``: the controller's ``contact`` section (:class:`ContactParams`)."""
        self.params = params
        self.guard = ContactGuard(params)
        self.chatter = ChatterScale()
        self.reset()

    def set_params(self, params) -> None:
        self.params = params
        self.guard.set_params(params)

    def reset(self) -> None:
        self.guard.disarm()
        self.chatter.reset()
        self.depth_m = 0.0
        self.normal_ned = None  # the plane normal of the contact step's last pressed tick
        self.force_n = 0.0
        self.in_contact = False
        self.touched = False  # contact detected on the way in (latched until pressing)
        self._t_touch = 0.0
        self._t_above = None  # since when the touch signal is above the threshold (None: it is not)
        self._p_last = None  # the approach's last commanded tool reference (NED)
        self._p_touch = None  # where the tool reference stopped at the touch

    # -- the guard's lifecycle ---------------------------------------------------------
    def follow_task(self, task) -> None:
        """Arm the guard on the mission's contact step ``task`` (a
        :class:`~uam_fc.messages.ContactTask`, None between steps): a new step starts with
        an untripped guard and the tuned gains; no step disarms it."""
        guard = self.guard
        if task is None:
            if guard.step is not None:
                guard.disarm()
                self.normal_ned = None
        else:
            if task.step != guard.step:
                self.chatter.reset()
                self._untouch()
            guard.arm(task.step, task.force_n)

    def fade(self, t_s: float, f_frd: list, force_bad: bool) -> list:
        """A held (bad) force reading after a trip fades out with the force the tool lets
        go of: what is fed forward must not keep pushing against a contact that ended."""
        guard = self.guard
        if force_bad and guard.tripped:
            k = guard.fraction(t_s)
            return [f_frd[0] * k, f_frd[1] * k, f_frd[2] * k]
        return f_frd

    # -- every wrist sample ---------------------------------------------------------------
    def sense(
        self, t_s: float, force_n: float, touch_n: float, force_bad: bool, force_cmd_n: float, pressing: bool
    ) -> None:
        """One wrist sample: ``force_n`` the filtered normal force (any direction's magnitude
        before a plane is commanded), ``touch_n`` the same lightly filtered. Before pressing,
        contact is ``touch_n`` above the threshold for :data:`TOUCH_PERSIST_S`, latched, and it
        stops the approach's tool reference where it was (:meth:`approach`); the guard trips at
        once when ``touch_n`` is above its force limit (:meth:`ContactGuard.check_force`)."""
        th = self.params.contact_threshold
        self.force_n = force_n
        if pressing:
            self.in_contact = force_n > th
        else:
            guard = self.guard
            approaching = guard.armed and not guard.tripped and self.normal_ned is None
            above = approaching and not force_bad and touch_n > th
            if not above:
                self._t_above = None
            elif self._t_above is None:
                self._t_above = t_s
            if above and not self.touched and t_s - self._t_above >= TOUCH_PERSIST_S - 1e-9:
                self.touched = True
                self._t_touch = t_s
                self._p_touch = self._p_last
            self.in_contact = self.touched or force_n > th
        guard = self.guard
        if guard.armed and not force_bad:
            guard.check_force(t_s, touch_n, force_cmd_n, self.depth_m)

    def _untouch(self) -> None:
        self.touched = False
        self._t_touch = 0.0
        self._t_above = None
        self._p_last = self._p_touch = None

    # -- the law -------------------------------------------------------------------------
    def press(
        self,
        t_s: float,
        p_ee: list,
        n: list,
        force_n: float,
        force_cmd_n: float,
        force_bad: bool,
        dt: float,
        watch: tuple,
    ) -> list:
        """The tool reference (NED) pushed along ``-n`` until the normal force ``force_n``
        matches ``force_cmd_n``; ``watch``: what the guard checks besides the force (see
        :meth:`_watch`)."""
        pc = self.params
        guard = self.guard
        if self.touched:
            self._untouch()
        self.normal_ned = n
        self.force_n = force_n
        self.in_contact = force_n > pc.contact_threshold
        if guard.armed:
            self._watch(t_s, p_ee, n, force_cmd_n, force_bad, watch)
            force_cmd_n = guard.force_cap(t_s, force_cmd_n)
        err = 0.0 if force_bad else force_cmd_n - force_n
        g = self.chatter.update(force_n, not force_bad, dt, pc.chatter_force, pc.gain_scale_min)
        depth = min(max(self.depth_m + g * pc.force_ki * err * dt, 0.0), pc.max_depth)
        self.depth_m = guard.depth_cap(t_s, depth)
        if guard.tripped:  # let go: the push ramps out and the tool backs off
            k = self.depth_m - guard.back_off(t_s)
        else:
            k = self.depth_m + g * pc.force_kp * err
        return [p_ee[0] - n[0] * k, p_ee[1] - n[1] * k, p_ee[2] - n[2] * k]

    def approach(self, t_s: float, p_ee: list, force_n: float, force_bad: bool, watch: tuple) -> list:
        """No plane commanded (approaching one, or retracting): contact is any force above the
        threshold (or a touch :meth:`sense` latched: the tool reference then stays where it
        stopped until the mission presses); after a trip the tool stays backed off the last
        pressed plane."""
        guard = self.guard
        self.depth_m = 0.0
        self.chatter.pause()
        self.force_n = force_n
        self.in_contact = self.touched or force_n > self.params.contact_threshold
        if guard.armed:
            self._watch(t_s, None, None, 0.0, force_bad, watch)
            if guard.tripped and self.normal_ned is not None:
                n, b = self.normal_ned, guard.back_off(t_s)
                return [p_ee[0] + n[0] * b, p_ee[1] + n[1] * b, p_ee[2] + n[2] * b]
        if self.touched and t_s - self._t_touch > TOUCH_HOLD_S:
            self._untouch()  # the mission did not take the contact (not its approach): follow it again
        if self.touched and self._p_touch is not None:
            return self._p_touch
        self._p_last = p_ee
        return p_ee

    def release(self) -> None:
        """A body-fixed arm target: no push."""
        self.depth_m = 0.0
        if self.touched:
            self._untouch()

    def _watch(self, t_s: float, p_ee, n, force_cmd_n: float, force_bad: bool, watch: tuple) -> None:
        """One guard check. ``p_ee``/``n``: the tool reference and plane normal while pressing
        (None before). ``watch``: ``(ee_est_ned, q_wxyz, yaw_limited, rp_limited)``, the tool
        estimate for the in-plane error, the attitude for the tilt, and the mixer's limits."""
        ee_est, q, yaw_limited, rp_limited = watch
        e_in = 0.0
        if p_ee is not None:
            dx, dy, dz = ee_est[0] - p_ee[0], ee_est[1] - p_ee[1], ee_est[2] - p_ee[2]
            k = dx * n[0] + dy * n[1] + dz * n[2]
            e_in = norm3((dx - k * n[0], dy - k * n[1], dz - k * n[2]))
        w, x, y, z = q
        cos_tilt = 1.0 - 2.0 * (x * x + y * y)
        tilt_rad = math.acos(min(1.0, max(-1.0, cos_tilt)))
        self.guard.update(
            GuardInput(
                t_s,
                self.force_n,
                not force_bad,
                p_ee is not None,
                force_cmd_n,
                self.in_contact,
                e_in,
                yaw_limited,
                rp_limited,
                tilt_rad,
            ),
            self.depth_m,
        )
