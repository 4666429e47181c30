"""The PID baseline of the position loop: PX4's integrator on the structure of Eq. 7.

The fair baseline of the ablation (``features.position_integrator``, preset ``pid`` of
:mod:`uam_fc.control.ablation`). Same model, errors and limits as
:class:`~uam_fc.control.position.PositionController` (NED, vehicle CoM)::

    r     = e_dot + Lambda e                     filtered error, m/s
    rho   = g - a_d + Lambda e_dot               known terms, m/s^2 (as Eq. 7)
    q'    = -k_p r - a_int - nu f_ff - rho       commanded thrust acceleration
    a_int_dot = k_i r                            integrator, m/s^2 (per axis)

and the same :class:`~uam_fc.control.position.ThrustLimits` on ``q'``. Without the
integrator (``a_int = 0``) this is the PD law the I&I law falls back to with its estimate
off; with it, a constant disturbance force leaves no steady-state error.

What each gain plays in PX4 (``mc_pos_control``: ``vel_sp = v_d + MPC_XY_P (p_d - p)``,
``acc_sp = MPC_XY_VEL_P_ACC (vel_sp - v) + integral(MPC_XY_VEL_I_ACC (vel_sp - v)) dt``;
there ``vel_sp - v = -r`` with ``Lambda = MPC_XY_P``):

* ``lam`` (``POS_LAM_*``): ``MPC_XY_P`` / ``MPC_Z_P``, the position gain;
* ``k_p`` (``POS_KP_*``): ``MPC_XY_VEL_P_ACC`` / ``MPC_Z_VEL_P_ACC``;
* ``k_i`` (``POS_KI_*``): ``MPC_XY_VEL_I_ACC`` / ``MPC_Z_VEL_I_ACC``;
* ``d_hat_max`` (``POS_DHAT_MAX``): the integrator limit. PX4 clamps its vertical
  integrator to 1 g; here the integrator's force ``mass |a_int|`` (norm) is clamped to the
  I&I estimate's clamp, so both laws have the same authority. PX4's velocity D term
  (``MPC_*_VEL_D_ACC``) has no counterpart: it is 0 here, as in the I&I law.

Anti-windup: conditional integration, as PX4 does for its vertical axis. On a tick where
a limit binds (tilt or thrust), the part of the command it cut is ``c = q'_raw - q'``;
an axis whose integration step would push ``q'_raw`` further that way
(``-k_i r_i c_i > 0``) is not integrated on that tick, the others are (PX4 uses tracking
anti-windup horizontally; freezing serves the same purpose with one rule for all axes).
The integrator runs on the previous ticks' errors (explicit Euler after the law, like the
I&I ``omega_hat``), and ``integrate=False`` holds it at zero (the PD law).

Choice of ``k_i`` (default ``estimator_rate * k_p`` = 3.75, 3.75, 4.5 1/s^2). In PI form
the I&I law with ``beta = gamma r`` is (unsaturated, ``omega_hat_dot = gamma k_p r``)
``q' = -(k_p + gamma nu) r - gamma nu k_p integral(r) dt - rho``: a PI on ``r`` with
integral gain ``gamma nu k_p`` and a proportional gain raised by ``gamma nu``. With
``k_i = gamma nu k_p`` the PID has the same integral gain, so after a force step ``d``
(acceleration ``delta = nu d``) both leave the same integrated error
``integral(r) dt = delta / k_i`` (and ``integral(e) dt = delta / (Lambda k_i)``, ``e``
returning to zero); the one difference left is I&I's extra ``gamma nu r``. The PID's
implicit disturbance estimate ``mass a_int`` follows the force as
``k_i / (s^2 + k_p s + k_i)``: poles ``omega_n = 1.94`` rad/s, ``zeta = 0.65``
horizontally, ``2.12`` rad/s, ``0.71`` vertically, -3 dB at 2.1 rad/s on both; the I&I
estimate follows as ``gamma nu / (s + gamma nu)``, -3 dB at 1.5 rad/s. Comparable
bandwidths, without tuning on any flight (``tests/test_ablation.py`` checks the
integrated-error equality on the pure law).

Pure: no I/O, clocks, globals or logging; ``dt`` comes from the caller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .position import PositionParams, PositionResult, ThrustLimits, position_inputs, thrust_and_attitude

__all__ = ["PositionPidStatus", "PositionPidController"]


@dataclass(frozen=True, slots=True)
class PositionPidStatus:
    """Internals of the PID baseline after the last update (NED, SI).

    ``e_ned`` m, ``r_ned`` m/s: tracking and filtered error. ``a_int_ned`` m/s^2: the
    integrator after this tick's step; ``f_int_ned`` N: the force it compensates
    (``mass a_int``, what the law used this tick; the counterpart of I&I's ``d_hat``).
    ``acc_cmd_raw_ned`` / ``acc_cmd_ned`` m/s^2: q' before and after the limits.
    ``frozen``: per axis, the limits stopped its integration this tick.
    ``integrator_limited``: the force clamp bound. ``integrating``: the integrator ran.
    ``updates``: ticks since reset.
    """

    e_ned: np.ndarray
    r_ned: np.ndarray
    a_int_ned: np.ndarray
    f_int_ned: np.ndarray
    acc_cmd_raw_ned: np.ndarray
    acc_cmd_ned: np.ndarray
    thrust_n: float
    tilt_limited: bool
    thrust_limited: bool
    frozen: tuple[bool, bool, bool]
    integrator_limited: bool
    integrating: bool
    updates: int


class PositionPidController:
    """PID baseline position law (see the module docstring); the call shape of
    :class:`~uam_fc.control.position.PositionController`, ``integrate`` in place of
    ``estimate``."""

    def __init__(self, params: PositionParams | None = None):
        self.params = params if params is not None else PositionParams()
        self._set(self.params)
        self.reset()

    def _set(self, p: PositionParams) -> None:
        self._nu = 1.0 / p.mass
        self._limits = ThrustLimits(p)
        self._a_int_max = p.d_hat_max / p.mass

    def set_params(self, params: PositionParams) -> None:
        """New gains, limits and mass from the next :meth:`update` on. The integrator keeps
        its acceleration ``a_int`` (so a gain change does not kick the command); a lower
        limit clamps it on the next tick."""
        if not isinstance(params, PositionParams):
            raise TypeError(f"params must be PositionParams, got {type(params).__name__}")
        self._set(params)
        self.params = params

    def reset(self) -> None:
        """Zero the integrator."""
        self._a_int = [0.0, 0.0, 0.0]
        self._last = None
        self._updates = 0

    def status(self) -> PositionPidStatus:
        a = np.array(self._a_int)
        if self._last is None:
            z = np.zeros(3)
            return PositionPidStatus(
                z, z, a, self.params.mass * a, z, z, 0.0, False, False, (False,) * 3, False, False, 0
            )
        e, r, f, a_raw, a_cmd, thrust, tilt_l, thrust_l, frozen, int_l, integrating = self._last
        return PositionPidStatus(
            np.array(e),
            np.array(r),
            a,
            np.array(f),
            np.array(a_raw),
            np.array(a_cmd),
            thrust,
            tilt_l,
            thrust_l,
            frozen,
            int_l,
            integrating,
            self._updates,
        )

    def update(
        self, p_ned, v_ned, p_d_ned, v_d_ned, a_d_ned, yaw_d: float, dt: float, f_ff_ned=None, integrate: bool = True
    ) -> PositionResult:
        """One outer-loop tick; arguments as :meth:`PositionController.update`, with
        ``integrate``: ``False`` holds the integrator at zero (the PD law).

        The result's ``d_hat_ned`` is the integrator's force ``mass a_int`` the law used.
        Raises ``ValueError`` for non-finite inputs, bad shapes or ``dt <= 0``.
        """
        p = self.params
        ((px, py, pz), (vx, vy, vz), (pdx, pdy, pdz), (vdx, vdy, vdz), (adx, ady, adz), (fx, fy, fz), yaw_d, dt) = (
            position_inputs(p_ned, v_ned, p_d_ned, v_d_ned, a_d_ned, yaw_d, dt, f_ff_ned)
        )

        lam, k_p, k_i = p.lam, p.k_p, p.k_i
        nu = self._nu
        e = (px - pdx, py - pdy, pz - pdz)
        ed = (vx - vdx, vy - vdy, vz - vdz)
        r = tuple(ed[i] + lam[i] * e[i] for i in range(3))
        rho = (-adx + lam[0] * ed[0], -ady + lam[1] * ed[1], p.gravity - adz + lam[2] * ed[2])
        ff = (fx, fy, fz)
        a_int = self._a_int
        if not integrate:
            a_int[0] = a_int[1] = a_int[2] = 0.0
        q_raw = tuple(-k_p[i] * r[i] - a_int[i] - nu * ff[i] - rho[i] for i in range(3))
        ax, ay, az, tilt_limited, thrust_limited = self._limits.apply(*q_raw)
        f_used = (p.mass * a_int[0], p.mass * a_int[1], p.mass * a_int[2])

        frozen = (False, False, False)
        int_limited = False
        if integrate:
            step = [k_i[i] * r[i] * dt for i in range(3)]
            if tilt_limited or thrust_limited:
                # Conditional integration: the step changes q'_raw by -step; skip the axes
                # where that pushes further in the direction the limits cut.
                cut = (q_raw[0] - ax, q_raw[1] - ay, q_raw[2] - az)
                frozen = tuple(-step[i] * cut[i] > 0.0 for i in range(3))
                for i in range(3):
                    if frozen[i]:
                        step[i] = 0.0
            a_int[0] += step[0]
            a_int[1] += step[1]
            a_int[2] += step[2]
            n2 = a_int[0] * a_int[0] + a_int[1] * a_int[1] + a_int[2] * a_int[2]
            amax = self._a_int_max
            if n2 > amax * amax:
                s = amax / math.sqrt(n2)
                a_int[0] *= s
                a_int[1] *= s
                a_int[2] *= s
                int_limited = True

        thrust, q_d = thrust_and_attitude(p.mass, ax, ay, az, yaw_d)
        self._last = (
            e,
            r,
            f_used,
            q_raw,
            (ax, ay, az),
            thrust,
            tilt_limited,
            thrust_limited,
            frozen,
            int_limited,
            bool(integrate),
        )
        self._updates += 1
        return PositionResult(
            thrust, np.array(q_d), np.array((ax, ay, az)), np.array(f_used), tilt_limited, thrust_limited
        )
