"""One-dimensional motion profiles of the reference generator, all starting and ending at rest.

* :func:`smooth`: the quintic smoothstep ``10x^3 - 15x^4 + 6x^5`` every min-jerk move is
  made of, and :func:`minjerk_duration`, the shortest such move within a peak speed and a
  peak acceleration;
* :class:`RampProfile`: an arc length that ramps up to a cruise speed and down again (the
  ``ee_path`` approach and each run of its path);
* :func:`quintic_stop`: from a moving state to rest (the approach stopping at contact);
* :func:`minjerk_1d`: a min-jerk move between two values (the retract).

Pure functions of Python floats, sampled on every control tick.
"""

from __future__ import annotations

import math

YAW_ACCEL = 1.0  # rad/s^2, peak yaw acceleration of goto profiles without a duration
_MJ_V = 1.875  # peak velocity of the min-jerk profile: 1.875 d / T
_MJ_A = 10.0 / math.sqrt(3.0)  # peak acceleration: 5.7735 d / T^2


def smooth(x: float) -> tuple[float, float, float]:
    """Quintic smoothstep ``10x^3 - 15x^4 + 6x^5`` and its first two derivatives in x."""
    if x <= 0.0:
        return 0.0, 0.0, 0.0
    if x >= 1.0:
        return 1.0, 0.0, 0.0
    x2 = x * x
    return x2 * x * (10.0 - 15.0 * x + 6.0 * x2), 30.0 * x2 * (1.0 - x) ** 2, 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x)


def minjerk_duration(distance: float, speed: float, accel: float) -> float:
    """Shortest min-jerk duration (s) over ``distance`` with peak speed <= ``speed`` and peak
    acceleration <= ``accel``; 0 for a zero distance."""
    d = abs(distance)
    if d == 0.0:
        return 0.0
    return max(_MJ_V * d / speed, math.sqrt(_MJ_A * d / accel))


class RampProfile:
    """Arc length ``s(t)`` over ``length`` (m): speed ramps 0 -> ``speed`` with a quintic
    velocity profile ``v = V (10x^3 - 15x^4 + 6x^5)`` lasting ``1.875 V / accel`` (peak
    acceleration ``accel``), cruises, ramps down symmetrically. A run too short to reach
    ``speed`` peaks at ``sqrt(length * accel / 1.875)``. Duration ``length / V + T_ramp``.
    """

    __slots__ = ("length", "peak_speed", "ramp_time", "duration")

    def __init__(self, length: float, speed: float, accel: float):
        self.length = float(length)
        v = float(speed)
        if self.length < v * (_MJ_V * v / accel):
            v = math.sqrt(self.length * accel / _MJ_V)
        self.peak_speed = v
        self.ramp_time = _MJ_V * v / accel if v > 0.0 else 0.0
        self.duration = self.length / v + self.ramp_time if v > 0.0 else 0.0

    def sample(self, t: float) -> tuple[float, float, float]:
        """``(s, ds/dt, d2s/dt2)`` at time ``t`` (s) from the start; clamped outside."""
        V, Tr, T = self.peak_speed, self.ramp_time, self.duration
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        if t >= T:
            return self.length, 0.0, 0.0
        if t < Tr:
            x = t / Tr
            h, dh, _ = smooth(x)
            return V * Tr * x**4 * (2.5 - 3.0 * x + x * x), V * h, V * dh / Tr
        if t <= T - Tr:
            return 0.5 * V * Tr + V * (t - Tr), V, 0.0
        x = (T - t) / Tr
        h, dh, _ = smooth(x)
        return self.length - V * Tr * x**4 * (2.5 - 3.0 * x + x * x), V * h, -V * dh / Tr


def quintic_stop(p0, v0, a0, T):
    """1-D quintic from (p0, v0, a0) to rest at ``p0 + v0 T/2 + a0 T^2/12`` after T s.

    Returns ``(f, p1)``: ``f(tau) -> (p, dp, ddp)`` (clamped at rest from ``tau >= T``) and the
    rest point ``p1``."""
    p1 = p0 + v0 * T / 2.0 + a0 * T * T / 12.0
    d = p1 - p0
    c2 = a0 / 2.0
    c3 = (20.0 * d - 12.0 * v0 * T - 3.0 * a0 * T * T) / (2.0 * T**3)
    c4 = (-30.0 * d + 16.0 * v0 * T + 3.0 * a0 * T * T) / (2.0 * T**4)
    c5 = (12.0 * d - 6.0 * v0 * T - a0 * T * T) / (2.0 * T**5)

    def f(tau):
        if tau >= T:
            return p1, 0.0, 0.0
        t = max(tau, 0.0)
        return (
            p0 + t * (v0 + t * (c2 + t * (c3 + t * (c4 + t * c5)))),
            v0 + t * (2.0 * c2 + t * (3.0 * c3 + t * (4.0 * c4 + t * 5.0 * c5))),
            2.0 * c2 + t * (6.0 * c3 + t * (12.0 * c4 + t * 20.0 * c5)),
        )

    return f, p1


def minjerk_1d(p0, p1, T):
    """Min-jerk from ``p0`` to ``p1`` over ``T`` s: ``f(tau) -> (p, dp, ddp)``; ``p1`` at once
    for ``T <= 0``."""

    def f(tau):
        if T <= 0.0:
            return p1, 0.0, 0.0
        s, ds, dds = smooth(tau / T)
        return p0 * (1.0 - s) + p1 * s, (p1 - p0) * ds / T, (p1 - p0) * dds / (T * T)

    return f
