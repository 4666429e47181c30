"""Rotor allocation: per-rotor thrusts <-> collective thrust and body torques.

Rotor i at ``r_i`` (FRD, from the vehicle CoM) produces thrust ``f_i >= 0`` along -z FRD
and a drag torque ``spin_i * k_m * f_i`` about +z FRD. Hence

    [T, tau_x, tau_y, tau_z]^T = A f,   A[:, i] = [1, -y_i, x_i, spin_i k_m]

with ``T`` the collective thrust magnitude (N, the body force is ``(0, 0, -T)``).
Rotor speed and command follow ``f = k_f w^2`` and ``w = w_min + u (w_max - w_min)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import VehicleParams

__all__ = ["Mixer", "MixResult", "yaw_headroom"]


def yaw_headroom(tz_request: float, tz_available: float) -> float:
    """The yaw headroom of a mix, as a fraction: ``1 - |tau_z asked| / tau_z available`` in
    the asked direction, with roll/pitch and thrust as mixed (they come first). 1: no yaw
    asked; 0: at the limit; below 0 the mixer gave up the rest (floored at -1: twice what it
    can give, or more)."""
    if tz_available <= 0.0:
        return 0.0 if tz_request == 0.0 else -1.0
    return max(-1.0, 1.0 - abs(tz_request) / tz_available)


@dataclass(frozen=True, slots=True)
class MixResult:
    """Outcome of :meth:`Mixer.mix`.

    ``thrusts`` (n,) N per rotor after saturation; ``achieved`` (4,) the
    ``[T, tau_x, tau_y, tau_z]`` those produce; ``saturated`` whether any limit bit;
    ``yaw_limited`` / ``thrust_limited`` / ``roll_pitch_limited`` say which authority gave way;
    ``yaw_headroom`` how much yaw authority was left (:func:`yaw_headroom`).
    """

    thrusts: np.ndarray
    achieved: np.ndarray
    saturated: bool
    yaw_limited: bool
    thrust_limited: bool
    roll_pitch_limited: bool
    yaw_headroom: float


class Mixer:
    """Allocation matrix of the configured rotors, its inverse and the motor mapping."""

    def __init__(self, params: VehicleParams):
        motor = params.motor
        self.k_f = motor.thrust_coefficient
        self.k_m = motor.torque_coefficient
        self.w_min = motor.min_speed
        self.w_max = motor.max_speed
        self.f_min = motor.min_thrust
        self.f_max = motor.max_thrust
        self.n = len(params.rotors)
        A = np.empty((4, self.n))
        # Full 6-D wrench per unit thrust (force FRD, torque FRD about the CoM).
        W = np.empty((6, self.n))
        for i, rotor in enumerate(params.rotors):
            x, y, _ = (float(v) for v in rotor.position_frd)
            # unit force (0, 0, -1) at r: torque r x F = (-y, x, 0); the rotor height drops out
            W[:, i] = (0.0, 0.0, -1.0, -y, x, rotor.spin * self.k_m)
            A[:, i] = (1.0, -y, x, rotor.spin * self.k_m)
        self.A = A
        self.W = W
        self.A_pinv = np.linalg.pinv(A)
        self._pinv_cols = tuple(tuple(float(v) for v in self.A_pinv[:, j]) for j in range(4))
        self._mean_cT = sum(self._pinv_cols[0]) / self.n
        self._A_rows = tuple(tuple(float(v) for v in A[i]) for i in range(4))
        if np.linalg.matrix_rank(A) < 4:
            raise ValueError("rotor layout cannot produce independent thrust, roll, pitch and yaw")

    # -- forward -----------------------------------------------------------------------
    def wrench(self, thrusts) -> tuple[np.ndarray, np.ndarray]:
        """Body force (N, FRD) and torque about the vehicle CoM (N m, FRD) of per-rotor thrusts."""
        w = self.W @ np.asarray(thrusts, dtype=float)
        return w[0:3], w[3:6]

    # -- inverse -----------------------------------------------------------------------
    def allocate(self, thrust: float, torque_frd) -> np.ndarray:
        """Unsaturated per-rotor thrusts for a collective thrust (N) and body torque (N m)."""
        return self.A_pinv @ np.array((thrust, torque_frd[0], torque_frd[1], torque_frd[2]), dtype=float)

    def mix(self, thrust: float, torque_frd) -> MixResult:
        """Per-rotor thrusts within ``[f_min, f_max]``, giving up authority in this order:
        yaw torque first, then collective thrust, and roll/pitch torque only last.

        Raises ``ValueError`` for a non-finite request (it must never reach the motors).
        """
        f, achieved, yaw_limited, thrust_limited, rp_limited, headroom = self.mix_floats(
            thrust, float(torque_frd[0]), float(torque_frd[1]), float(torque_frd[2])
        )
        saturated = rp_limited or yaw_limited or thrust_limited
        return MixResult(np.array(f), np.array(achieved), saturated, yaw_limited, thrust_limited, rp_limited, headroom)

    def mix_floats(self, thrust: float, tx: float, ty: float, tz: float) -> tuple:
        """:meth:`mix` on plain floats, the inner-loop form: returns ``(thrusts, achieved,
        yaw_limited, thrust_limited, roll_pitch_limited, yaw_headroom)`` with ``thrusts`` a
        list of ``n`` floats (N), ``achieved`` the 4-tuple ``(T, tau_x, tau_y, tau_z)`` and
        ``yaw_headroom`` as :func:`yaw_headroom` gives it for this mix."""
        thrust = float(thrust)
        if not (math.isfinite(thrust) and math.isfinite(tx) and math.isfinite(ty) and math.isfinite(tz)):
            raise ValueError(f"mixer: non-finite request thrust={thrust}, torque=({tx}, {ty}, {tz})")
        if self.n == 4:
            return self._mix4(thrust, tx, ty, tz)
        return self._mix_general(thrust, tx, ty, tz)

    def _mix_general(self, thrust: float, tx: float, ty: float, tz: float) -> tuple:
        """:meth:`mix_floats` for any number of rotors (finite inputs)."""
        f_lo, f_hi = self.f_min, self.f_max
        cT, cx, cy, cz = self._pinv_cols
        t_rp = [a * tx + b * ty for a, b in zip(cx, cy)]
        rp_limited = yaw_limited = thrust_limited = False
        # 1. Roll/pitch alone must fit in the band width; scale it down if not.
        spread = max(t_rp) - min(t_rp)
        if spread > f_hi - f_lo:
            scale = (f_hi - f_lo) / spread
            t_rp = [v * scale for v in t_rp]
            rp_limited = True
        # 2. Thrust level: keep the requested collective if roll/pitch fit around it, else shift.
        base = [r + c * thrust for r, c in zip(t_rp, cT)]
        shift = _band_shift(base, f_lo, f_hi)
        if shift != 0.0:
            thrust_limited = True
            thrust = thrust + shift / self._mean_cT
            base = [r + c * thrust for r, c in zip(t_rp, cT)]
        # 3. Yaw: the largest fraction of the yaw request that fits.
        headroom = yaw_headroom(tz, _yaw_room(base, cz, tz, f_lo, f_hi))
        t_yaw = [c * tz for c in cz]
        k = _fit_fraction(base, t_yaw, f_lo, f_hi)
        if k < 1.0:
            yaw_limited = True
        f = [min(max(b + k * y, f_lo), f_hi) for b, y in zip(base, t_yaw)]
        achieved = tuple([sum(a * v for a, v in zip(row, f)) for row in self._A_rows])
        return f, achieved, yaw_limited, thrust_limited, rp_limited, headroom

    def _mix4(self, thrust: float, tx: float, ty: float, tz: float) -> tuple:
        """:meth:`mix_floats` written out for four rotors (the same arithmetic, in the same
        order, as the general path)."""
        f_lo, f_hi = self.f_min, self.f_max
        (c0, c1, c2, c3), (x0, x1, x2, x3), (y0, y1, y2, y3), (z0, z1, z2, z3) = self._pinv_cols
        r0, r1, r2, r3 = x0 * tx + y0 * ty, x1 * tx + y1 * ty, x2 * tx + y2 * ty, x3 * tx + y3 * ty
        rp_limited = yaw_limited = thrust_limited = False
        # 1. Roll/pitch alone must fit in the band width; scale it down if not.
        spread = max(r0, r1, r2, r3) - min(r0, r1, r2, r3)
        if spread > f_hi - f_lo:
            scale = (f_hi - f_lo) / spread
            r0, r1, r2, r3 = r0 * scale, r1 * scale, r2 * scale, r3 * scale
            rp_limited = True
        # 2. Thrust level: keep the requested collective if roll/pitch fit around it, else shift.
        b0, b1, b2, b3 = r0 + c0 * thrust, r1 + c1 * thrust, r2 + c2 * thrust, r3 + c3 * thrust
        bmin, bmax = min(b0, b1, b2, b3), max(b0, b1, b2, b3)
        if not (bmin >= f_lo and bmax <= f_hi):  # _band_shift
            if bmax - bmin > f_hi - f_lo:
                shift = 0.5 * (f_lo + f_hi) - 0.5 * (bmin + bmax)
            else:
                shift = f_lo - bmin if bmin < f_lo else f_hi - bmax
            if shift != 0.0:
                thrust_limited = True
                thrust = thrust + shift / self._mean_cT
                b0, b1, b2, b3 = r0 + c0 * thrust, r1 + c1 * thrust, r2 + c2 * thrust, r3 + c3 * thrust
        # 3. Yaw: the largest fraction of the yaw request that fits (_fit_fraction).
        headroom = yaw_headroom(tz, _yaw_room((b0, b1, b2, b3), (z0, z1, z2, z3), tz, f_lo, f_hi))
        e0, e1, e2, e3 = z0 * tz, z1 * tz, z2 * tz, z3 * tz
        k = 1.0
        if e0 > 0.0 and b0 + e0 > f_hi:
            k = min(k, max(0.0, (f_hi - b0) / e0))
        elif e0 < 0.0 and b0 + e0 < f_lo:
            k = min(k, max(0.0, (f_lo - b0) / e0))
        if e1 > 0.0 and b1 + e1 > f_hi:
            k = min(k, max(0.0, (f_hi - b1) / e1))
        elif e1 < 0.0 and b1 + e1 < f_lo:
            k = min(k, max(0.0, (f_lo - b1) / e1))
        if e2 > 0.0 and b2 + e2 > f_hi:
            k = min(k, max(0.0, (f_hi - b2) / e2))
        elif e2 < 0.0 and b2 + e2 < f_lo:
            k = min(k, max(0.0, (f_lo - b2) / e2))
        if e3 > 0.0 and b3 + e3 > f_hi:
            k = min(k, max(0.0, (f_hi - b3) / e3))
        elif e3 < 0.0 and b3 + e3 < f_lo:
            k = min(k, max(0.0, (f_lo - b3) / e3))
        if not math.isfinite(k):
            k = 0.0
        if k < 1.0:
            yaw_limited = True
        # min(max(v, f_lo), f_hi) per rotor
        g0, g1, g2, g3 = b0 + k * e0, b1 + k * e1, b2 + k * e2, b3 + k * e3
        g0 = f_lo if f_lo > g0 else g0
        g1 = f_lo if f_lo > g1 else g1
        g2 = f_lo if f_lo > g2 else g2
        g3 = f_lo if f_lo > g3 else g3
        g0 = f_hi if f_hi < g0 else g0
        g1 = f_hi if f_hi < g1 else g1
        g2 = f_hi if f_hi < g2 else g2
        g3 = f_hi if f_hi < g3 else g3
        f = [g0, g1, g2, g3]
        # The same sums as sum(row * f): a running float total from 0.
        (a00, a01, a02, a03), (a10, a11, a12, a13), (a20, a21, a22, a23), (a30, a31, a32, a33) = self._A_rows
        achieved = (
            0.0 + a00 * g0 + a01 * g1 + a02 * g2 + a03 * g3,
            0.0 + a10 * g0 + a11 * g1 + a12 * g2 + a13 * g3,
            0.0 + a20 * g0 + a21 * g1 + a22 * g2 + a23 * g3,
            0.0 + a30 * g0 + a31 * g1 + a32 * g2 + a33 * g3,
        )
        return f, achieved, yaw_limited, thrust_limited, rp_limited, headroom

    def thrusts_to_commands(self, thrusts) -> list[float]:
        """Normalized commands (plain floats) for per-rotor thrusts: the hot-path form of
        :meth:`thrust_to_command`."""
        k_f, w_min, span = self.k_f, self.w_min, self.w_max - self.w_min
        out = []
        for f in thrusts:
            u = (math.sqrt(f / k_f) - w_min) / span if f > 0.0 else -w_min / span
            out.append(0.0 if u < 0.0 else (1.0 if u > 1.0 else u))
        return out

    # -- motor mapping -----------------------------------------------------------------
    def thrust_to_speed(self, thrust):
        """Rotor speed (rad/s) giving ``thrust`` (N); negative thrust maps to 0."""
        return np.sqrt(np.maximum(np.asarray(thrust, dtype=float), 0.0) / self.k_f)

    def speed_to_thrust(self, speed):
        speed = np.asarray(speed, dtype=float)
        return self.k_f * speed * speed

    def speed_to_command(self, speed):
        """Normalized motor command in [0, 1] for a rotor speed (rad/s)."""
        return np.clip((np.asarray(speed, dtype=float) - self.w_min) / (self.w_max - self.w_min), 0.0, 1.0)

    def command_to_speed(self, command):
        """Rotor speed (rad/s) for a normalized command (clipped to [0, 1])."""
        return self.w_min + np.clip(np.asarray(command, dtype=float), 0.0, 1.0) * (self.w_max - self.w_min)

    def thrust_to_command(self, thrust):
        return self.speed_to_command(self.thrust_to_speed(thrust))

    def command_to_thrust(self, command):
        return self.speed_to_thrust(self.command_to_speed(command))


def _band_shift(f, lo: float, hi: float) -> float:
    """Smallest common offset that moves every entry of ``f`` into ``[lo, hi]`` (0 if inside).

    If the spread is wider than the band, centres it (the caller has already limited it).
    """
    fmin, fmax = min(f), max(f)
    if fmin >= lo and fmax <= hi:
        return 0.0
    if fmax - fmin > hi - lo:
        return 0.5 * (lo + hi) - 0.5 * (fmin + fmax)
    return lo - fmin if fmin < lo else hi - fmax


def _fit_fraction(base, extra, lo: float, hi: float) -> float:
    """Largest k in [0, 1] with ``lo <= base + k * extra <= hi`` elementwise."""
    k = 1.0
    for b, e in zip(base, extra):
        if e > 0.0 and b + e > hi:
            k = min(k, max(0.0, (hi - b) / e))
        elif e < 0.0 and b + e < lo:
            k = min(k, max(0.0, (lo - b) / e))
    return k if math.isfinite(k) else 0.0


def _yaw_room(base, cz, tz: float, f_lo: float, f_hi: float) -> float:
    """The largest yaw torque (N m, >= 0) in the direction of ``tz`` that fits in the thrust
    band around the rotor thrusts ``base`` (roll/pitch and collective already mixed)."""
    sign = -1.0 if tz < 0.0 else 1.0
    room = math.inf
    for b, c in zip(base, cz):
        d = c * sign  # thrust change of this rotor per N m of yaw
        if d > 0.0:
            room = min(room, (f_hi - b) / d)
        elif d < 0.0:
            room = min(room, (f_lo - b) / d)
    return max(0.0, room) if math.isfinite(room) else 0.0
