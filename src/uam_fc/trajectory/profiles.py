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


def _ramp_s(x: float) -> float:
    """Integral of :func:`smooth` from 0 to ``x`` in [0, 1] (``x^4 (2.5 - 3x + x^2)``; 0.5 at 1)."""
    return x**4 * (2.5 - 3.0 * x + x * x)


class TwoSpeedProfile:
    """Arc length ``s(t)`` over ``length`` (m) at two cruise speeds: up to ``fast`` (m/s) with
    the quintic ramp of :class:`RampProfile` (peak acceleration ``accel``), down to ``slow``
    by the same ramp so that ``slow`` is reached at ``s = fast_length``, at ``slow`` to the end,
    and a last ramp to rest at ``length``. The touchdown's approach: fast to the band where
    the tool may touch, slow through it (:mod:`uam_fc.control.touchdown`).

    Without room for both ramps before ``fast_length`` (or with ``slow >= fast``) it is the
    one-speed :class:`RampProfile` at ``slow``."""

    __slots__ = ("length", "_v", "_seg", "duration", "single")

    def __init__(self, length: float, fast_length: float, fast: float, slow: float, accel: float):
        self.length = L = float(length)
        vf, vs, a = float(fast), float(slow), float(accel)
        t_up = _MJ_V * vf / a
        t_dn = _MJ_V * (vf - vs) / a
        t_end = _MJ_V * vs / a
        s_up, s_dn, s_end = 0.5 * vf * t_up, vs * t_dn + 0.5 * (vf - vs) * t_dn, 0.5 * vs * t_end
        s_cruise = float(fast_length) - s_up - s_dn
        self.single = None
        if vs >= vf or vs <= 0.0 or s_cruise < 0.0 or L - float(fast_length) < s_end:
            self.single = RampProfile(L, min(vs, vf) if vs > 0.0 else vf, a)
            self.duration = self.single.duration
            return
        t_fast = s_cruise / vf
        t_slow = (L - float(fast_length) - s_end) / vs
        self._v = (vf, vs)
        # segment end times and the arc length at each segment's start
        t1 = t_up
        t2 = t1 + t_fast
        t3 = t2 + t_dn
        t4 = t3 + t_slow
        self._seg = (t_up, t_dn, t_end, t1, t2, t3, t4, s_up, s_up + s_cruise, float(fast_length))
        self.duration = t4 + t_end

    def sample(self, t: float) -> tuple[float, float, float]:
        """``(s, ds/dt, d2s/dt2)`` at time ``t`` (s) from the start; clamped outside."""
        if self.single is not None:
            return self.single.sample(t)
        vf, vs = self._v
        t_up, t_dn, t_end, t1, t2, t3, t4, s1, s2, s3 = self._seg
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        if t >= self.duration:
            return self.length, 0.0, 0.0
        if t < t1:
            x = t / t_up
            h, dh, _ = smooth(x)
            return vf * t_up * _ramp_s(x), vf * h, vf * dh / t_up
        if t < t2:
            return s1 + vf * (t - t1), vf, 0.0
        if t < t3:
            tau = t - t2
            x = tau / t_dn
            h, dh, _ = smooth(x)
            dv = vf - vs
            return s2 + vf * tau - dv * t_dn * _ramp_s(x), vf - dv * h, -dv * dh / t_dn
        if t < t4:
            return s3 + vs * (t - t3), vs, 0.0
        x = (self.duration - t) / t_end
        h, dh, _ = smooth(x)
        return self.length - vs * t_end * _ramp_s(x), vs * h, -vs * dh / t_end
