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

__all__ = ["Mixer", "MixResult"]


@dataclass(frozen=True, slots=True)
class MixResult:
    """Outcome of :meth:`Mixer.mix`.

    ``thrusts`` (n,) N per rotor after saturation; ``achieved`` (4,) the
    ``[T, tau_x, tau_y, tau_z]`` those produce; ``saturated`` whether any limit bit;
    ``yaw_limited`` / ``thrust_limited`` / ``roll_pitch_limited`` say which authority gave way.
    """

    thrusts: np.ndarray
    achieved: np.ndarray
    saturated: bool
    yaw_limited: bool
    thrust_limited: bool
    roll_pitch_limited: bool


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
        Plain floats: it runs every inner-loop tick.
        """
        thrust = float(thrust)
        tx, ty, tz = float(torque_frd[0]), float(torque_frd[1]), float(torque_frd[2])
        if not (math.isfinite(thrust) and math.isfinite(tx) and math.isfinite(ty) and math.isfinite(tz)):
            raise ValueError(f"mixer: non-finite request thrust={thrust}, torque=({tx}, {ty}, {tz})")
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
        t_yaw = [c * tz for c in cz]
        k = _fit_fraction(base, t_yaw, f_lo, f_hi)
        if k < 1.0:
            yaw_limited = True
        f = [min(max(b + k * y, f_lo), f_hi) for b, y in zip(base, t_yaw)]
        A = self._A_rows
        achieved = np.array([sum(a * v for a, v in zip(row, f)) for row in A])
        saturated = rp_limited or yaw_limited or thrust_limited
        return MixResult(np.array(f), achieved, saturated, yaw_limited, thrust_limited, rp_limited)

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
