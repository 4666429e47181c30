"""Inner-loop attitude control law of the thesis (Eqs. 5-6).

For each body axis ``i`` (FRD, x = roll, y = pitch, z = yaw)::

    q_e = q_d^-1 * q                                   (Eq. 6, short way: q_e.w >= 0)
    s_i = lambda_i * ((omega_i - omega_d_i) + rho_i * q_e_i)
    T_i = -sat_M2_i( tau_hat_i + sat_M1_i(s_i) )       (Eq. 5)

``q_e_i`` is component ``i`` of the vector part of ``q_e`` (about half the error angle for
small errors), ``tau_hat`` the estimated disturbance torque acting on the vehicle (the
thesis' ``T_arm``: arm reaction plus what the environment applies at the tool), to which
the caller may add any known feedforward torque; the law cancels it.

Linearised about ``q = q_d`` with ``tau_hat`` equal to the true disturbance, each axis is
``J_i theta_ddot = -lambda_i (theta_dot + rho_i theta / 2)``: natural frequency
``sqrt(lambda_i rho_i / (2 J_i))`` and damping ``lambda_i / (2 sqrt(lambda_i rho_i J_i / 2))``.
The closed loop is locally asymptotically stable for any positive gains (as the thesis
states) as long as neither saturation binds at the equilibrium.

Deviation from the thesis: an optional body-rate reference ``omega_d_frd`` (rad/s, FRD) is
subtracted from the measured rate, so a trajectory generator can feed forward the rate of
``q_d``; the default ``omega_d = 0`` is exactly the thesis' law.

The controller is stateless apart from the last result it keeps for :meth:`status`.
Pure: no I/O, clocks, globals or logging.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..vectors import as_floats
from .param_table import read, rule_violation, section_dataclass

__all__ = ["AttitudeParams", "AttitudeResult", "AttitudeStatus", "AttitudeController"]

Vec3 = tuple[float, float, float]
Bool3 = tuple[bool, bool, bool]


def _positive3(name: str, value) -> Vec3:
    try:
        vals = tuple(float(v) for v in value)
    except TypeError:
        raise ValueError(f"{name} must be 3 numbers, got {value!r}") from None
    if len(vals) != 3:
        raise ValueError(f"{name} must be 3 numbers, got {value!r}")
    for v in vals:
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"{name} must be finite and > 0 per axis, got {list(vals)}")
    return vals  # type: ignore[return-value]


@dataclass(frozen=True, slots=True)
@section_dataclass("attitude")
class AttitudeParams:
    """Gains and limits of Eq. 5, one entry per body axis ``(x roll, y pitch, z yaw)`` FRD.

    ``lam``: lambda, rate gain, N m s/rad. ``rho``: attitude-to-rate gain, 1/s (multiplies
    the quaternion error vector, which is ~half the angle). ``m1``: inner saturation M_i1 of
    the feedback term, N m. ``m2``: outer saturation M_i2 of the total torque, N m; keep it
    within what the rotors can produce. ``m1 <= m2`` so a saturated feedback still leaves
    room for ``tau_hat``.

    Defaults are tuned for ``config/vehicle.yaml`` (J = diag(0.029, 0.029, 0.055) kg m^2,
    rotors 10.3 N max at 0.159 m from the roll/pitch axes, yaw coefficient 0.016 m):

    * roll/pitch: lambda 0.75, rho 20 -> rigid-body natural frequency 16.1 rad/s, damping
      0.80 (with the 0.35 kg arm, J ~0.043: 13.2 rad/s, 0.66). With the 20 ms motor lag and
      one 2 ms sample of delay the worst damping is still ~0.53.
    * yaw: lambda 0.5, rho 5.5 -> 5.0 rad/s, damping 0.91.
    * M2 = (3.0, 3.0, 0.3) N m, below the rotors' 2 * 10.3 * 0.159 = 3.27 N m roll/pitch
      and 2 * 10.3 * 0.016 = 0.33 N m yaw; M1 = (2.0, 2.0, 0.2) N m.

    ``yaw_error_max`` (rad): the largest heading error the law acts on. Beyond it the desired
    attitude is turned about its own down axis (its thrust direction kept) until the heading
    error is that large: a yaw disturbance beyond the rotors' authority then costs heading,
    not tilt control. Without it, a large heading error mixes into the roll/pitch part of
    ``q_e`` (by ``cos(psi/2)`` and a rotation of its axes) and the position loop loses the
    attitude it commands. In normal flight the error stays far below it and the law is
    exactly Eq. 5.
    """

    lam: Vec3
    rho: Vec3
    m1: Vec3
    m2: Vec3
    yaw_error_max: float

    def __post_init__(self):
        for name in ("lam", "rho", "m1", "m2"):
            object.__setattr__(self, name, _positive3(name, getattr(self, name)))
        broken = rule_violation("attitude", self)
        if broken is not None:
            raise ValueError(broken)

    @classmethod
    def from_reader(cls, reader) -> AttitudeParams:
        """Read the keys ``lam``, ``rho``, ``m1``, ``m2`` (declared in
        :mod:`uam_fc.control.param_table`) from a :class:`uam_fc.config.Reader`; unknown
        keys and out-of-range values raise ``ConfigError`` naming the key path."""
        return read(reader, "attitude", cls)


@dataclass(frozen=True, slots=True)
class AttitudeResult:
    """Output of :meth:`AttitudeController.update`.

    ``torque_frd`` (3,) N m: body torque command T of Eq. 5.
    ``q_e_wxyz`` (4,): error quaternion q_d^-1 * q with ``w >= 0`` (Eq. 6).
    ``saturated_inner``: per axis, whether M1 clipped the feedback term.
    ``saturated_outer``: per axis, whether M2 clipped the total torque.
    """

    torque_frd: np.ndarray
    q_e_wxyz: np.ndarray
    saturated_inner: Bool3
    saturated_outer: Bool3


@dataclass(frozen=True, slots=True)
class AttitudeStatus:
    """Internals for logging: the last result (``None`` before the first update or after
    :meth:`AttitudeController.reset`) and the number of updates since reset."""

    last: AttitudeResult | None
    updates: int


class AttitudeController:
    """Eqs. 5-6 quaternion attitude law with estimated-torque cancellation.

    Call :meth:`update` once per inner-loop tick (500 Hz by default). The law has no
    internal state, so it needs no ``dt``.
    """

    __slots__ = (
        "params",
        "_lam",
        "_lr",
        "_m1",
        "_m2",
        "_last",
        "_raw",
        "_updates",
        "_psi_max",
        "_tan_half_psi",
        "yaw_given_up",
    )

    def __init__(self, params: AttitudeParams | None = None):
        self.params = params if params is not None else AttitudeParams()
        p = self.params
        self._lam = p.lam
        self._lr = (p.lam[0] * p.rho[0], p.lam[1] * p.rho[1], p.lam[2] * p.rho[2])
        self._m1 = p.m1
        self._m2 = p.m2
        self._psi_max = p.yaw_error_max
        self._tan_half_psi = math.tan(0.5 * min(p.yaw_error_max, math.pi))
        self.yaw_given_up = False  # the last update bounded the heading error
        self._last: AttitudeResult | None = None
        self._raw: tuple | None = None  # the last update_floats result, made an AttitudeResult on demand
        self._updates = 0

    def set_params(self, params: AttitudeParams) -> None:
        """New gains and saturations from the next :meth:`update` on (in flight: the law has
        no state to keep; the last result and the update count stay)."""
        if not isinstance(params, AttitudeParams):
            raise TypeError(f"params must be AttitudeParams, got {type(params).__name__}")
        p = params
        lr = (p.lam[0] * p.rho[0], p.lam[1] * p.rho[1], p.lam[2] * p.rho[2])
        self.params = p
        self._lam, self._lr, self._m1, self._m2 = p.lam, lr, p.m1, p.m2
        self._psi_max = p.yaw_error_max
        self._tan_half_psi = math.tan(0.5 * min(p.yaw_error_max, math.pi))

    def reset(self) -> None:
        """Forget the last result (the law itself is stateless)."""
        self._last = None
        self._raw = None
        self._updates = 0

    def status(self) -> AttitudeStatus:
        if self._raw is not None:
            u, e, i, o = self._raw
            self._last = AttitudeResult(np.array(u), np.array(e), i, o)
            self._raw = None
        return AttitudeStatus(self._last, self._updates)

    def update_floats(self, q_wxyz, omega_frd, q_d_wxyz, tau_hat_frd) -> tuple[float, float, float]:
        """:meth:`update` for the control tick: the torque command (FRD, N m) as floats, no
        result object (:meth:`status` still reports it). The inputs are sequences of Python
        floats of the right lengths, checked once where they entered the controller; the
        finiteness check stays (a non-finite intermediate raises ``ValueError``)."""
        raw = self._law(q_wxyz, omega_frd, q_d_wxyz, tau_hat_frd, None, True)
        self._raw = raw
        self._updates += 1
        return raw[0]

    def update(self, q_wxyz, omega_frd, q_d_wxyz, tau_hat_frd, omega_d_frd=None) -> AttitudeResult:
        """Torque command of Eq. 5.

        ``q_wxyz`` (4,): measured attitude, body FRD -> NED, any non-zero norm (normalised
        here). ``omega_frd`` (3,) rad/s: measured body rate. ``q_d_wxyz`` (4,): desired
        attitude. ``tau_hat_frd`` (3,) N m: estimated disturbance torque on the vehicle plus
        any known feedforward torque, FRD; cancelled by the law. ``omega_d_frd`` (3,) rad/s:
        optional body-rate reference (deviation from the thesis; default zero).

        Raises ``ValueError`` for non-finite inputs, zero quaternions or wrong shapes.
        """
        u, e, i, o = self._law(q_wxyz, omega_frd, q_d_wxyz, tau_hat_frd, omega_d_frd)
        result = AttitudeResult(np.array(u), np.array(e), i, o)
        self._last = result
        self._raw = None
        self._updates += 1
        return result

    def _law(self, q_wxyz, omega_frd, q_d_wxyz, tau_hat_frd, omega_d_frd, floats_given: bool = False):
        if floats_given:  # the tick's form: already Python floats of the right lengths
            qw, qx, qy, qz = q_wxyz
            dw, dx, dy, dz = q_d_wxyz
            wx, wy, wz = omega_frd
            tx, ty, tz = tau_hat_frd
        else:
            qw, qx, qy, qz = as_floats(q_wxyz, 4, "q_wxyz")
            dw, dx, dy, dz = as_floats(q_d_wxyz, 4, "q_d_wxyz")
            wx, wy, wz = as_floats(omega_frd, 3, "omega_frd")
            tx, ty, tz = as_floats(tau_hat_frd, 3, "tau_hat_frd")
        if omega_d_frd is not None:
            ox, oy, oz = as_floats(omega_d_frd, 3, "omega_d_frd")
            wx -= ox
            wy -= oy
            wz -= oz
        nq = qw * qw + qx * qx + qy * qy + qz * qz
        nd = dw * dw + dx * dx + dy * dy + dz * dz
        # One sum catches any NaN/inf among all inputs for the price of a single check.
        if not math.isfinite(nq + nd + wx + wy + wz + tx + ty + tz) or nq == 0.0 or nd == 0.0:
            _raise_bad_input(q_wxyz, omega_frd, q_d_wxyz, tau_hat_frd, omega_d_frd)
        # q_e = conj(q_d) * q / (|q_d| |q|)   (Hamilton product, inputs normalised)
        s = 1.0 / math.sqrt(nq * nd)
        ew = (dw * qw + dx * qx + dy * qy + dz * qz) * s
        ex = (dw * qx - dx * qw - dy * qz + dz * qy) * s
        ey = (dw * qy + dx * qz - dy * qw - dz * qx) * s
        ez = (dw * qz - dx * qy + dy * qx - dz * qw) * s
        if ew < 0.0:  # short way: q and -q are the same attitude
            ew, ex, ey, ez = -ew, -ex, -ey, -ez
        # Heading error (the twist of q_e about body z) beyond yaw_error_max: give it up.
        # q_e' = q_z(-delta) q_e turns the (w, z) pair by -delta/2, so the twist becomes
        # +-yaw_error_max; the tilt part (x, y) is re-expressed in the turned frame.
        # (ew >= 0, so |psi| > psi_max exactly when |ez| > tan(psi_max / 2) ew: no atan2 per tick)
        self.yaw_given_up = abs(ez) > self._tan_half_psi * ew
        if self.yaw_given_up:
            psi = 2.0 * math.atan2(ez, ew)
            half = 0.5 * (psi - math.copysign(self._psi_max, psi))
            c, sn = math.cos(half), math.sin(half)
            ew, ex, ey, ez = c * ew + sn * ez, c * ex + sn * ey, c * ey - sn * ex, c * ez - sn * ew

        lam, lr, m1, m2 = self._lam, self._lr, self._m1, self._m2
        s0 = lam[0] * wx + lr[0] * ex
        s1 = lam[1] * wy + lr[1] * ey
        s2 = lam[2] * wz + lr[2] * ez
        i0, i1, i2 = abs(s0) > m1[0], abs(s1) > m1[1], abs(s2) > m1[2]
        if i0:
            s0 = math.copysign(m1[0], s0)
        if i1:
            s1 = math.copysign(m1[1], s1)
        if i2:
            s2 = math.copysign(m1[2], s2)
        u0, u1, u2 = tx + s0, ty + s1, tz + s2
        o0, o1, o2 = abs(u0) > m2[0], abs(u1) > m2[1], abs(u2) > m2[2]
        if o0:
            u0 = math.copysign(m2[0], u0)
        if o1:
            u1 = math.copysign(m2[1], u1)
        if o2:
            u2 = math.copysign(m2[2], u2)
        return (-u0, -u1, -u2), (ew, ex, ey, ez), (i0, i1, i2), (o0, o1, o2)


def _raise_bad_input(q, omega, q_d, tau_hat, omega_d):
    for name, v in (
        ("q_wxyz", q),
        ("omega_frd", omega),
        ("q_d_wxyz", q_d),
        ("tau_hat_frd", tau_hat),
        ("omega_d_frd", omega_d),
    ):
        if v is None:
            continue
        vals = np.asarray(v, dtype=float)
        if not np.all(np.isfinite(vals)):
            raise ValueError(f"{name} must be finite, got {vals.tolist()}")
    raise ValueError(f"quaternions must be non-zero, got q_wxyz={list(q)}, q_d_wxyz={list(q_d)}")
