"""Outer-loop position control with immersion-and-invariance force estimate (Eq. 7).

Model (NED, vehicle CoM): ``p_ddot = g + a + nu (d + f_ff)`` with ``a`` the thrust
acceleration the controller commands (m/s^2), ``nu = 1 / mass``, ``d`` the unknown
disturbance force (N) and ``f_ff`` a known external force (N) the caller may pass (e.g.
the RNEA-predicted arm reaction). With the tracking error ``e = p - p_d``::

    r     = e_dot + Lambda e                     filtered error, m/s
    rho   = g - a_d + Lambda e_dot               known terms, m/s^2
    beta  = gamma r                              N
    d_hat = omega_hat + beta                     disturbance force estimate, N
    q'    = -k_p r - nu (d_hat + f_ff) - rho     commanded thrust acceleration (Eq. 7)
    omega_hat_dot = -gamma (q' + nu (omega_hat + beta + f_ff) + rho)
                                                 (Eq. 7 with dbeta/de = 0, dbeta/dr = gamma)

Since ``r_dot = q' + nu (d + f_ff) + rho``, the estimate error ``z = d_hat - d`` obeys
``z_dot = -gamma nu z`` for a constant ``d`` whatever ``q'`` is, and
``r_dot = -k_p r - nu z``: error poles at ``-Lambda``, ``-k_p`` and ``-gamma nu``.
Without the estimate a constant ``d`` leaves ``e = d / (mass k_p Lambda)`` per axis (the
PD law); :mod:`uam_fc.control.position_pid` is the PX4-style PID baseline on the same
structure and the same limits (:class:`ThrustLimits`).

``gamma`` (N s/m) is set through ``estimator_rate = gamma nu`` (1/s), so the estimate's
convergence rate does not change with the mass. ``omega_hat`` is integrated with explicit
Euler at the caller's ``dt`` (fine at 100 Hz: ``gamma nu dt = 0.015``).

Thrust and attitude from ``q'``: thrust along body -z, magnitude ``mass |q'|``, body z axis
(down) ``-q'/|q'|``, then the desired quaternion from that axis and the desired yaw.

Limits, in this order, always keeping the vertical part if possible (PX4's priority):
vertical floor (upward component >= ``thrust_min cos(tilt_max) / mass``), tilt (scale the
horizontal part down so the angle between body -z and NED up is <= ``tilt_max``), then
thrust magnitude ``[thrust_min, thrust_max]`` (above the maximum the horizontal part gives
way first; below the minimum the vector is stretched).

Anti-windup: the estimator is driven by the *applied* (limited) command, not the raw
``q'``. The I&I error equation holds for whatever input is applied, so the estimate stays
correct while a limit binds; in PI terms this is back-calculation
(``omega_hat_dot = gamma k_p r - gamma (q'_applied - q'_raw)``), which stops the
integral part from winding up on a command the vehicle cannot follow.

Deviations from the thesis (documented here, not in it):

* ``omega_hat`` starts (after :meth:`PositionController.reset` or ``estimate=False``) at
  ``-beta`` of the first estimating tick, so ``d_hat`` starts at zero rather than at
  ``gamma r``: I&I leaves ``omega_hat(0)`` free, and a large initial error then does not
  show up as a large force estimate (``z(0) = -d``).
* ``d_hat`` used by the law is clamped to the norm ``d_hat_max``; the estimator itself
  keeps integrating the unclamped value so its error equation is unchanged.
* Optional reference-jump compensation (``jump_compensation``, default on): a jump of the
  reference ``v_d + Lambda p_d`` (a setpoint step) would make ``d_hat = omega_hat + gamma r``
  jump by ``gamma`` times it, although no force changed. The part of the reference change
  that its own derivative ``a_d + Lambda v_d`` does not explain is added to ``omega_hat``
  so ``d_hat`` stays continuous. It is measured against the ``dt (a_d + Lambda v_d)`` the
  previous Euler step assumed, so for a smooth, consistent reference the correction is
  O(dt^2) per step (it also removes the Euler error of the reference terms) and the law is
  the thesis' one. Pass ``v_d`` and ``a_d`` consistent with ``p_d``: a reference given as
  positions only is tracked with the lag of the plain PD law (the estimate does not turn
  the reference error into a force).
* The law acts on ``f_ff`` plus a phase lead of its measured, stepping part
  (``f_lead_src_ned``, :mod:`uam_fc.control.force_lead`) and the estimator on ``f_ff``
  alone; the estimate runs at ``estimator_rate_free`` while the tool is free (``free``),
  ``d_hat`` kept continuous at the switch; ``estimator_thrust`` drives the estimator with
  the thrust acting rather than the command (docs/feedforward.md).
* The desired attitude uses PX4's construction (``y_c = (-sin yaw, cos yaw, 0)``,
  ``x_b = y_c x z_b``, ``y_b = z_b x x_b``) rather than ``x_c = (cos yaw, sin yaw, 0)``,
  ``y_b = z_b x x_c``: it makes the Z-Y-X Euler yaw of ``q_d`` exactly ``yaw_d`` at any tilt
  (the other construction is off by O(roll * pitch)); both agree when level.

Pure: no I/O, clocks, globals or logging; ``dt`` comes from the caller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..vectors import as_floats
from .force_lead import ForceLead
from .param_table import read, rule_violation, section_dataclass
from .position_inputs import position_inputs

__all__ = ["PositionParams", "PositionResult", "PositionStatus", "PositionController"]

Vec3 = tuple[float, float, float]


def _positive3(name: str, value, allow_zero: bool = False) -> Vec3:
    try:
        vals = tuple(float(v) for v in value)
    except TypeError:
        raise ValueError(f"{name} must be 3 numbers, got {value!r}") from None
    if len(vals) != 3 or not all(math.isfinite(v) and (v >= 0.0 if allow_zero else v > 0.0) for v in vals):
        raise ValueError(f"{name} must be 3 finite numbers {'>=' if allow_zero else '>'} 0, got {value!r}")
    return vals  # type: ignore[return-value]


@dataclass(frozen=True, slots=True)
@section_dataclass("position")
class PositionParams:
    """Parameters of the Eq. 7 position controller (SI units, NED).

    ``mass`` kg: the mass the thrust has to carry (vehicle plus arm; the caller sets it,
    default 1.85 = 1.5 + 0.35 of ``config/vehicle.yaml``).
    ``lam`` 1/s per axis (N, E, D): Lambda of ``r = e_dot + Lambda e``.
    ``k_p`` 1/s per axis: gain on ``r``. ``lam = k_p = w`` gives critically damped error
    poles ``(s + w)^2``; defaults 2.5 rad/s horizontal, 3.0 vertical.
    ``k_i`` 1/s^2 per axis, >= 0: integral gain on ``r`` of the PID baseline
    (:class:`~uam_fc.control.position_pid.PositionPidController`; this law ignores it).
    Defaults ``estimator_rate * k_p`` = 3.75, 3.75, 4.5: the integral gain the I&I law has
    in its PI form (see :mod:`uam_fc.control.position_pid`).
    ``estimator_rate`` 1/s: ``gamma nu``, the convergence rate of ``d_hat`` (default 1.5;
    ``gamma = estimator_rate * mass`` N s/m). A feasibility trial with ``gamma ~3`` and a
    contact-force feedforward oscillated at ~1.4 Hz; keep it moderate.
    ``estimator_rate_free`` 1/s: the rate while the tool neither presses nor touches (the
    ``free`` flag of :meth:`PositionController.update`); 0: ``estimator_rate`` always.
    ``tilt_max`` rad: largest angle between body -z and NED up (default 35 deg, < 90 deg).
    ``thrust_min``, ``thrust_max`` N: collective thrust limits (defaults 0.1 and 0.9 of the
    4 x 10.29 N = 41.1 N the default rotors can give).
    ``d_hat_max`` N: norm clamp of the force estimate used by the law (default 10 N); the
    PID baseline clamps its integrator's force ``mass |a_int|`` to it.
    ``gravity`` m/s^2 (g_ned = (0, 0, gravity)).
    ``jump_compensation``: keep ``d_hat`` continuous across reference jumps (see module doc).
    ``estimator_thrust``: the caller drives the estimator with the thrust acceleration acting
    now (``a_thrust_ned`` of :meth:`PositionController.update`) rather than the command.
    ``ff_lead`` s, ``ff_lead_tau`` s, ``ff_lead_max`` N: the phase lead the law adds to the
    stepping part of the known force (``f_lead_src_ned`` of :meth:`PositionController.update`;
    :mod:`uam_fc.control.force_lead`).
    """

    mass: float
    lam: Vec3
    k_p: Vec3
    k_i: Vec3
    estimator_rate: float
    estimator_rate_free: float
    tilt_max: float
    thrust_min: float
    thrust_max: float
    d_hat_max: float
    gravity: float
    jump_compensation: bool
    estimator_thrust: bool
    ff_lead: float
    ff_lead_tau: float
    ff_lead_max: float

    def __post_init__(self):
        for name in ("lam", "k_p"):
            object.__setattr__(self, name, _positive3(name, getattr(self, name)))
        object.__setattr__(self, "k_i", _positive3("k_i", self.k_i, allow_zero=True))
        for name in ("mass", "estimator_rate", "tilt_max", "thrust_max", "d_hat_max", "gravity", "ff_lead_tau"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {v}")
            object.__setattr__(self, name, v)
        rf = float(self.estimator_rate_free)
        if not (math.isfinite(rf) and rf >= 0.0):
            raise ValueError(f"estimator_rate_free must be finite and >= 0, got {rf}")
        object.__setattr__(self, "estimator_rate_free", rf)
        lead = float(self.ff_lead)
        if not (math.isfinite(lead) and lead >= 0.0):
            raise ValueError(f"ff_lead must be finite and >= 0, got {lead}")
        object.__setattr__(self, "ff_lead", lead)
        lead_max = float(self.ff_lead_max)
        if not (math.isfinite(lead_max) and lead_max > 0.0):
            raise ValueError(f"ff_lead_max must be finite and > 0, got {lead_max}")
        object.__setattr__(self, "ff_lead_max", lead_max)
        tmin = float(self.thrust_min)
        if not (math.isfinite(tmin) and 0.0 <= tmin):
            raise ValueError(f"thrust_min must be finite and >= 0, got {tmin}")
        object.__setattr__(self, "thrust_min", tmin)
        broken = rule_violation("position", self)
        if broken is not None:
            raise ValueError(broken)
        if not self.tilt_max < 0.5 * math.pi:
            raise ValueError(f"tilt_max must be < pi/2 rad, got {self.tilt_max}")
        object.__setattr__(self, "jump_compensation", bool(self.jump_compensation))
        object.__setattr__(self, "estimator_thrust", bool(self.estimator_thrust))

    @property
    def gamma(self) -> float:
        """I&I gain gamma of ``beta = gamma r``, N s/m (= estimator_rate * mass)."""
        return self.estimator_rate * self.mass

    @classmethod
    def from_reader(cls, reader, *, mass: float | None = None, gravity: float | None = None) -> PositionParams:
        """Read the parameters (declared in :mod:`uam_fc.control.param_table`; the YAML key
        of ``tilt_max`` is ``tilt_max_deg``, in degrees) from a :class:`uam_fc.config.Reader`.
        ``mass``/``gravity`` default to the keyword arguments when given (e.g.
        ``vehicle.total_mass``). Unknown keys and bad values raise ``ConfigError``.
        """
        return read(reader, "position", cls, mass=mass, gravity=gravity)


@dataclass(frozen=True, slots=True)
class PositionResult:
    """Output of :meth:`PositionController.update`.

    ``thrust_n`` N: collective thrust magnitude (along body -z).
    ``q_d_wxyz`` (4,): desired attitude (FRD -> NED, ``w >= 0``) for the attitude loop.
    ``acc_cmd_ned`` (3,) m/s^2: the applied (limited) thrust acceleration q'.
    ``d_hat_ned`` (3,) N: disturbance force estimate used by the law (clamped; zero when
    not estimating).
    ``tilt_limited``: the tilt limit scaled the horizontal command down.
    ``thrust_limited``: a thrust bound (or the vertical floor) changed the command.
    """

    thrust_n: float
    q_d_wxyz: np.ndarray
    acc_cmd_ned: np.ndarray
    d_hat_ned: np.ndarray
    tilt_limited: bool
    thrust_limited: bool


@dataclass(frozen=True, slots=True)
class PositionStatus:
    """Internals of the position controller after the last update (NED, SI).

    ``e_ned`` m, ``r_ned`` m/s: tracking and filtered error. ``beta_ned``,
    ``omega_hat_ned`` N: the two parts of the estimate (``omega_hat`` is the value after
    this tick's integration step). ``d_hat_raw_ned`` N: unclamped estimate,
    ``d_hat_ned`` N: what the law used. ``acc_cmd_raw_ned`` / ``acc_cmd_ned`` m/s^2: q'
    before and after the limits. ``d_hat_limited``: the clamp bound. ``estimating``:
    the estimator ran this tick. ``updates``: ticks since reset.
    """

    e_ned: np.ndarray
    r_ned: np.ndarray
    beta_ned: np.ndarray
    omega_hat_ned: np.ndarray
    d_hat_raw_ned: np.ndarray
    d_hat_ned: np.ndarray
    acc_cmd_raw_ned: np.ndarray
    acc_cmd_ned: np.ndarray
    thrust_n: float
    tilt_limited: bool
    thrust_limited: bool
    d_hat_limited: bool
    estimating: bool
    updates: int


class PositionController:
    """Eq. 7 position controller: thrust and desired attitude from position errors.

    Call :meth:`update` once per outer-loop tick (100 Hz by default) with the measured and
    desired states; feed ``q_d_wxyz`` to the attitude loop and ``thrust_n`` to the mixer.
    """

    def __init__(self, params: PositionParams | None = None):
        self.params = params if params is not None else PositionParams()
        p = self.params
        self._nu = 1.0 / p.mass
        self._free = True  # the free flag of the last update: which estimator rate is in use
        self._gamma = _gamma(p, True)
        self._limits = ThrustLimits(p)
        self._lead = ForceLead(p.ff_lead, p.ff_lead_tau, p.ff_lead_max)
        self.reset()

    def set_params(self, params: PositionParams) -> None:
        """New gains, limits and mass from the next :meth:`update` on, keeping the estimate.

        The force estimate ``d_hat = omega_hat + gamma r`` is what the estimator has learnt;
        ``omega_hat`` alone means nothing without the ``gamma`` and ``Lambda`` it was
        integrated with. So while estimating, ``omega_hat`` is re-based so that the last
        tick's errors give the same ``d_hat`` under the new gains
        (``omega_hat += gamma_old r - gamma_new r'`` with ``r' = r + (Lambda_new -
        Lambda_old) e``): a gain change in flight does not kick the estimate. A change of
        ``Lambda`` also drops the remembered reference of the jump compensation (it is
        expressed with the old ``Lambda``; the next tick would read the difference as a
        setpoint jump), which costs only that tick's O(dt^2) correction.
        """
        if not isinstance(params, PositionParams):
            raise TypeError(f"params must be PositionParams, got {type(params).__name__}")
        p = params
        nu = 1.0 / p.mass
        gamma = _gamma(p, self._free)
        limits = ThrustLimits(p)
        old = self.params
        if self._estimating and self._last is not None:
            e, r = self._last[0], self._last[1]
            g_old, wh = self._gamma, self._wh
            for i in range(3):
                r_new = r[i] + (p.lam[i] - old.lam[i]) * e[i]
                wh[i] += g_old * r[i] - gamma * r_new
        if p.lam != old.lam:
            self._ref_prev = None
        self.params = p
        self._nu, self._gamma, self._limits = nu, gamma, limits
        self._lead.set_params(p.ff_lead, p.ff_lead_tau, p.ff_lead_max)

    def reset(self) -> None:
        """Zero the estimate and forget the previous reference."""
        self._wh = [0.0, 0.0, 0.0]
        self._estimating = False  # omega_hat is initialised on the next estimating tick
        self._ref_prev = None  # (v_d + Lambda p_d, a_d + Lambda v_d, dt) of the last tick
        self._last = None
        self._updates = 0
        self._lead.reset()

    def status(self) -> PositionStatus:
        if self._last is None:
            z = np.zeros(3)
            return PositionStatus(z, z, z, np.array(self._wh), z, z, z, z, 0.0, False, False, False, False, 0)
        e, r, beta, dh_raw, dh, a_raw, a, thrust, tilt_l, thrust_l, dh_l, est = self._last
        return PositionStatus(
            np.array(e),
            np.array(r),
            np.array(beta),
            np.array(self._wh),
            np.array(dh_raw),
            np.array(dh),
            np.array(a_raw),
            np.array(a),
            thrust,
            tilt_l,
            thrust_l,
            dh_l,
            est,
            self._updates,
        )

    def update(
        self,
        p_ned,
        v_ned,
        p_d_ned,
        v_d_ned,
        a_d_ned,
        yaw_d: float,
        dt: float,
        f_ff_ned=None,
        estimate: bool = True,
        a_thrust_ned=None,
        f_lead_src_ned=None,
        free: bool = True,
    ) -> PositionResult:
        """One outer-loop tick.

        ``p_ned`` m, ``v_ned`` m/s: measured position/velocity of the vehicle CoM.
        ``p_d_ned``, ``v_d_ned``, ``a_d_ned``: reference position (m), velocity (m/s) and
        acceleration (m/s^2). ``yaw_d`` rad: desired heading (Z-Y-X Euler yaw).
        ``dt`` s: time since the previous tick (> 0); the estimator step.
        ``f_ff_ned`` (3,) N: optional known external force on the vehicle (enters both the
        law and the estimator, so ``d_hat`` only finds the unknown remainder).
        ``estimate``: ``False`` runs the law with ``d_hat = 0`` and holds the estimator at
        zero (the ablation of the thesis' estimate).
        ``a_thrust_ned`` (3,) m/s^2: optional thrust acceleration acting on the vehicle now
        (the rotors' thrust along the measured body -z, over the mass). Given, the estimator
        is driven by it instead of this tick's applied command (when ``estimator_thrust``):
        the attitude loop turns the thrust to a new command only after its lag, and an
        estimator told that the command acted at once learns the lag as a force (and gives
        it back as an overshoot).
        ``f_lead_src_ned`` (3,) N: the part of ``f_ff_ned`` that can step (the measured wrist
        force); the law acts on ``f_ff`` plus a phase lead of it
        (:mod:`uam_fc.control.force_lead`, ``ff_lead``), the estimator on ``f_ff`` alone.
        ``free``: the tool neither presses nor touches. The lead is added and the estimator
        runs at ``estimator_rate_free`` (if set) only then; otherwise the lead's filter keeps
        following ``f_lead_src_ned`` without adding it, and the rate is ``estimator_rate``.
        A change of rate keeps ``d_hat`` continuous (``omega_hat`` is re-based on this
        tick's ``r``).

        Raises ``ValueError`` for non-finite inputs, bad shapes or ``dt <= 0``.
        """
        p = self.params
        ((px, py, pz), (vx, vy, vz), (pdx, pdy, pdz), (vdx, vdy, vdz), (adx, ady, adz), (fx, fy, fz), yaw_d, dt) = (
            position_inputs(p_ned, v_ned, p_d_ned, v_d_ned, a_d_ned, yaw_d, dt, f_ff_ned)
        )

        if f_lead_src_ned is None:
            gx = gy = gz = 0.0
            self._lead.reset()
        else:
            gx, gy, gz = self._lead.update(as_floats(f_lead_src_ned, 3, "f_lead_src_ned"), dt)
            if not free:
                gx = gy = gz = 0.0
        if not p.estimator_thrust:
            a_thrust_ned = None
        if a_thrust_ned is not None:
            tx, ty, tz = as_floats(a_thrust_ned, 3, "a_thrust_ned")
            if not math.isfinite(tx + ty + tz):
                raise ValueError(f"a_thrust_ned must be finite, got {[tx, ty, tz]}")
        lx, ly, lz = p.lam
        kx, ky, kz = p.k_p
        nu, gamma = self._nu, self._gamma
        ex, ey, ez = px - pdx, py - pdy, pz - pdz
        edx, edy, edz = vx - vdx, vy - vdy, vz - vdz
        rx, ry, rz = edx + lx * ex, edy + ly * ey, edz + lz * ez
        rhox = -adx + lx * edx
        rhoy = -ady + ly * edy
        rhoz = p.gravity - adz + lz * edz

        wh = self._wh
        self._free = free = bool(free)
        g_new = _gamma(p, free)
        if g_new != gamma:
            # d_hat = omega_hat + gamma r kept at this tick's value under the new gamma
            wh[0] += (gamma - g_new) * rx
            wh[1] += (gamma - g_new) * ry
            wh[2] += (gamma - g_new) * rz
            gamma = self._gamma = g_new
        if estimate:
            bx, by, bz = gamma * rx, gamma * ry, gamma * rz
            if not self._estimating:
                # first estimating tick: start from d_hat = 0 whatever the initial error
                wh[0], wh[1], wh[2] = -bx, -by, -bz
                self._ref_prev = None
                self._estimating = True
            if p.jump_compensation:
                # reference part of r is -(v_d + Lambda p_d); its expected change is dt (a_d + Lambda v_d)
                refx, refy, refz = vdx + lx * pdx, vdy + ly * pdy, vdz + lz * pdz
                prev = self._ref_prev
                if prev is not None:
                    # The last Euler step assumed the reference moved by dt_prev S_prev; the
                    # unexplained rest J makes r jump by -J and beta by -gamma J: undo it.
                    qx, qy, qz, sx, sy, sz, dtp = prev
                    wh[0] += gamma * (refx - qx - dtp * sx)
                    wh[1] += gamma * (refy - qy - dtp * sy)
                    wh[2] += gamma * (refz - qz - dtp * sz)
                self._ref_prev = (refx, refy, refz, adx + lx * vdx, ady + ly * vdy, adz + lz * vdz, dt)
            hx, hy, hz = wh[0] + bx, wh[1] + by, wh[2] + bz
            n2 = hx * hx + hy * hy + hz * hz
            dmax = p.d_hat_max
            dh_limited = n2 > dmax * dmax
            if dh_limited:
                s = dmax / math.sqrt(n2)
                cx, cy, cz = hx * s, hy * s, hz * s
            else:
                cx, cy, cz = hx, hy, hz
        else:
            wh[0] = wh[1] = wh[2] = 0.0
            self._estimating = False
            bx = by = bz = hx = hy = hz = cx = cy = cz = 0.0
            dh_limited = False

        # Eq. 7 control law
        qx_raw = -kx * rx - nu * (cx + fx + gx) - rhox
        qy_raw = -ky * ry - nu * (cy + fy + gy) - rhoy
        qz_raw = -kz * rz - nu * (cz + fz + gz) - rhoz

        ax, ay, az, tilt_limited, thrust_limited = self._limits.apply(qx_raw, qy_raw, qz_raw)

        if estimate:
            # I&I estimator on the applied command (anti-windup, see module doc); explicit Euler
            k = -gamma * dt
            if a_thrust_ned is None:
                tx, ty, tz = ax, ay, az
            wh[0] += k * (tx + nu * (hx + fx) + rhox)
            wh[1] += k * (ty + nu * (hy + fy) + rhoy)
            wh[2] += k * (tz + nu * (hz + fz) + rhoz)

        thrust, q_d = thrust_and_attitude(p.mass, ax, ay, az, yaw_d)

        self._last = (
            (ex, ey, ez),
            (rx, ry, rz),
            (bx, by, bz),
            (hx, hy, hz),
            (cx, cy, cz),
            (qx_raw, qy_raw, qz_raw),
            (ax, ay, az),
            thrust,
            tilt_limited,
            thrust_limited,
            dh_limited,
            bool(estimate),
        )
        self._updates += 1
        return PositionResult(
            thrust, np.array(q_d), np.array((ax, ay, az)), np.array((cx, cy, cz)), tilt_limited, thrust_limited
        )


def _gamma(p: PositionParams, free: bool) -> float:
    """The I&I gain in use, N s/m: ``estimator_rate_free`` (if set) in free air, else
    ``estimator_rate``, times the mass."""
    rate = p.estimator_rate_free if free and p.estimator_rate_free > 0.0 else p.estimator_rate
    return rate * p.mass


class ThrustLimits:
    """The thrust-acceleration limits of a position law (see the module doc), shared by
    :class:`PositionController` and :class:`~uam_fc.control.position_pid.PositionPidController`
    so that both apply exactly the same limits in the same order.

    Built from :class:`PositionParams` (``tilt_max``, ``thrust_min``, ``thrust_max``,
    ``mass``); :meth:`apply` maps a raw thrust acceleration q' (NED, m/s^2) to the applied one.
    """

    __slots__ = ("_tan_tilt", "_a_min", "_a_max", "_up_floor")

    def __init__(self, p: PositionParams):
        self._tan_tilt = math.tan(p.tilt_max)
        self._a_min = p.thrust_min / p.mass
        self._a_max = p.thrust_max / p.mass
        self._up_floor = self._a_min * math.cos(p.tilt_max)

    def apply(self, ax: float, ay: float, az: float) -> tuple[float, float, float, bool, bool]:
        """``(ax, ay, az, tilt_limited, thrust_limited)``: vertical floor, tilt and thrust
        limits applied to the thrust acceleration (NED, m/s^2)."""
        tilt_limited = thrust_limited = False
        up = -az
        if up < self._up_floor:
            up = self._up_floor
            thrust_limited = True
        h2 = ax * ax + ay * ay
        h_max = self._tan_tilt * up
        if h2 > h_max * h_max:
            s = h_max / math.sqrt(h2)
            ax, ay = ax * s, ay * s
            h2 = h_max * h_max
            tilt_limited = True
        n2 = h2 + up * up
        a_max, a_min = self._a_max, self._a_min
        if n2 > a_max * a_max:
            thrust_limited = True
            if up >= a_max:
                up, ax, ay = a_max, 0.0, 0.0
            else:
                s = math.sqrt(a_max * a_max - up * up) / math.sqrt(h2)
                ax, ay = ax * s, ay * s
        elif n2 < a_min * a_min:
            thrust_limited = True
            s = a_min / math.sqrt(n2)
            ax, ay, up = ax * s, ay * s, up * s
        return ax, ay, -up, tilt_limited, thrust_limited


def thrust_and_attitude(mass: float, ax: float, ay: float, az: float, yaw_d: float):
    """``(thrust_n, q_d_wxyz)`` of an applied thrust acceleration (NED, m/s^2): thrust
    ``mass |q'|`` along body -z, body z axis along ``-q'/|q'|``, yaw ``yaw_d``."""
    n = math.sqrt(ax * ax + ay * ay + az * az)
    thrust = mass * n
    if n > 1e-9:
        inv = -1.0 / n
        q_d = _attitude_from_body_z(ax * inv, ay * inv, az * inv, yaw_d)
    else:  # only with thrust_min = 0 and a command to fall: no thrust, level attitude
        q_d = _attitude_from_body_z(0.0, 0.0, 1.0, yaw_d)
    return thrust, q_d


def _attitude_from_body_z(zx: float, zy: float, zz: float, yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (w >= 0) of the attitude whose body z axis (FRD down) is the unit NED
    vector ``z`` and whose Z-Y-X yaw is ``yaw`` (PX4's construction).

    ``x_b = y_c x z_b`` normalised with ``y_c = (-sin yaw, cos yaw, 0)``; if ``z_b`` is
    (nearly) parallel to ``y_c`` (body z horizontal, excluded by any tilt limit < 90 deg)
    the heading is taken from ``x_c = (cos yaw, sin yaw, 0)`` instead (``y_b = z_b x x_c``).
    """
    c, s = math.cos(yaw), math.sin(yaw)
    # x_b = y_c x z_b, y_c = (-s, c, 0)
    xx, xy, xz = c * zz, s * zz, -s * zy - c * zx
    n = math.sqrt(xx * xx + xy * xy + xz * xz)
    if n > 1e-6:
        xx, xy, xz = xx / n, xy / n, xz / n
        # y_b = z_b x x_b
        yx, yy, yz = zy * xz - zz * xy, zz * xx - zx * xz, zx * xy - zy * xx
    else:
        # y_b = z_b x x_c, x_c = (c, s, 0); then x_b = y_b x z_b
        yx, yy, yz = -zz * s, zz * c, zx * s - zy * c
        n = math.sqrt(yx * yx + yy * yy + yz * yz)
        yx, yy, yz = yx / n, yy / n, yz / n
        xx, xy, xz = yy * zz - yz * zy, yz * zx - yx * zz, yx * zy - yy * zx
    # R = [x_b y_b z_b] (columns) -> quaternion, Shepperd's method
    m00, m11, m22 = xx, yy, zz
    tr = m00 + m11 + m22
    if tr > 0.0:
        t = 2.0 * math.sqrt(1.0 + tr)
        q = (0.25 * t, (yz - zy) / t, (zx - xz) / t, (xy - yx) / t)
    elif m00 > m11 and m00 > m22:
        t = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = ((yz - zy) / t, 0.25 * t, (yx + xy) / t, (zx + xz) / t)
    elif m11 > m22:
        t = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((zx - xz) / t, (yx + xy) / t, 0.25 * t, (zy + yz) / t)
    else:
        t = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((xy - yx) / t, (zx + xz) / t, (zy + yz) / t, 0.25 * t)
    if q[0] < 0.0:
        q = (-q[0], -q[1], -q[2], -q[3])
    return q


def thrust_acceleration(q_wxyz, thrust_n: float, mass: float) -> tuple[float, float, float]:
    """The thrust acceleration (NED, m/s^2) of a collective thrust ``thrust_n`` (N) along the
    body -z axis of the attitude ``q_wxyz`` (FRD -> NED), over ``mass`` (kg)."""
    w, x, y, z = q_wxyz
    k = -thrust_n / mass
    # third column of R(q): the body z axis in NED
    return (k * 2.0 * (x * z + w * y), k * 2.0 * (y * z - w * x), k * (1.0 - 2.0 * (x * x + y * y)))
