"""The phases a step is made of, each sampled at its own time ``tau`` (s from its start).

A phase has a ``name`` (the ``Reference.phase`` it reports), a ``duration`` (s; None: for
ever), the ``frame`` of its tool reference (``"frd"`` body-fixed or ``"ned"`` world-fixed),
the contact ``normal`` it reports with a force (or None) and ``sample(tau)`` ->
:class:`PhaseSample`:

* :class:`Blend`: min-jerk of the vehicle, its yaw, the tool and the force between two rest
  states (moves, holds, the ``ee_path`` transfer without a turn);
* :class:`TurnBlend`: the ``ee_path`` transfer that turns the vehicle round the tool;
* :class:`OnPlane`: a tool motion in the coordinates of an ``ee_path``'s plane, the vehicle
  following at a fixed offset (approach, contact, press, dwell, path, release, retract).

The sequencer (:mod:`uam_fc.trajectory.sequencer`) builds them at step and phase starts and
samples one on every control tick, so ``sample`` works on tuples of Python floats and builds
nothing beyond its result (the hot-path rule of docs/conventions.md).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ..mission import DEFAULTS
from ..vectors import ZERO3, rz, sub3, wrap_angle
from .profiles import YAW_ACCEL, minjerk_duration, smooth


class PhaseSample(NamedTuple):
    """A phase's references at one instant (m, m/s, m/s^2, rad, rad/s, N).

    The vehicle CoM position, velocity, acceleration (NED) and its yaw and yaw rate; the tool
    position, velocity, acceleration in the phase's ``frame`` (FRD relative to the CoM, or
    NED); the normal force to apply, or None outside contact. Each vector a 3-tuple of floats.
    """

    vehicle_p_ned: tuple
    vehicle_v_ned: tuple
    vehicle_a_ned: tuple
    yaw: float
    yaw_rate: float
    tool_p: tuple
    tool_v: tuple
    tool_a: tuple
    force_n: float | None


#: ``_new(PhaseSample, (fields...))`` makes a sample as the tuple it is: phases sample on
#: every sequencer call, and the NamedTuple's own constructor costs twice as much.
_new = tuple.__new__


class Blend:
    """Min-jerk of the vehicle (position, yaw), the tool (in ``frame``) and the force over
    ``duration`` s (None: hold the end values for ever)."""

    __slots__ = ("name", "duration", "frame", "vp0", "vp1", "yaw0", "dyaw", "yaw1", "tp0", "tp1", "f0", "f1", "normal")

    def __init__(self, name, duration, vp0, vp1, yaw0, yaw1, frame, tp0, tp1, f0=None, f1=None, normal=None):
        self.name, self.duration, self.frame = name, duration, frame
        self.vp0, self.vp1, self.tp0, self.tp1 = tuple(vp0), tuple(vp1), tuple(tp0), tuple(tp1)
        self.yaw0, self.yaw1 = yaw0, yaw1
        self.dyaw = wrap_angle(yaw1 - yaw0)
        self.f0, self.f1, self.normal = f0, f1, normal

    def sample(self, tau: float) -> PhaseSample:
        T = self.duration
        if T is None or T <= 0.0:
            s, ds, dds = 1.0, 0.0, 0.0
        else:
            s, ds, dds = smooth(tau / T)
            ds, dds = ds / T, dds / (T * T)
        r = 1.0 - s
        a0, a1, b0, b1 = self.vp0, self.vp1, self.tp0, self.tp1
        vp = (a0[0] * r + a1[0] * s, a0[1] * r + a1[1] * s, a0[2] * r + a1[2] * s)
        dv = sub3(a1, a0)
        tp = (b0[0] * r + b1[0] * s, b0[1] * r + b1[1] * s, b0[2] * r + b1[2] * s)
        dt = sub3(b1, b0)
        yaw = self.yaw1 if s == 1.0 else wrap_angle(self.yaw0 + self.dyaw * s)
        force = None if self.f0 is None else self.f0 * r + self.f1 * s
        return _new(
            PhaseSample,
            (
                vp,
                (dv[0] * ds, dv[1] * ds, dv[2] * ds),
                (dv[0] * dds, dv[1] * dds, dv[2] * dds),
                yaw,
                self.dyaw * ds,
                tp,
                (dt[0] * ds, dt[1] * ds, dt[2] * ds),
                (dt[0] * dds, dt[1] * dds, dt[2] * dds),
                force,
            ),
        )


class OnPlane:
    """A tool motion in plane coordinates (u, v, w); the vehicle follows at ``offset_ned``.

    ``profile(tau) -> ((u, v, w), (du, dv, dw), (ddu, ddv, ddw))``; ``force``: None, a
    constant (N), or ``(f0, f1, T)`` for a quintic ramp from ``f0`` to ``f1`` over ``T`` s. The
    yaw is constant and the tool is world-fixed (``frame`` ``"ned"``)."""

    __slots__ = ("name", "duration", "frame", "plane", "offset", "yaw", "profile", "force", "normal", "_axes")

    def __init__(self, name, duration, plane, offset_ned, yaw, profile, force=None):
        self.name, self.duration, self.frame = name, duration, "ned"
        self.plane, self.offset, self.yaw, self.profile = plane, offset_ned, yaw, profile
        self.force = force  # None, a float, or (f0, f1, T) for a quintic ramp
        self.normal = plane.normal_ned if force is not None else None
        # The plane's point and axes as Python floats: indexing its arrays in sample() costs
        # more than the arithmetic (the same IEEE operations either way).
        self._axes = tuple(
            tuple(float(c) for c in a) for a in (plane.point_ned, plane.u_ned, plane.v_ned, plane.normal_ned)
        )

    def sample(self, tau: float) -> PhaseSample:
        (u, v, w), (du, dv, dw), (ddu, ddv, ddw) = self.profile(tau)
        (o0, o1, o2), (U0, U1, U2), (V0, V1, V2), (N0, N1, N2) = self._axes
        tp = (o0 + U0 * u + V0 * v + N0 * w, o1 + U1 * u + V1 * v + N1 * w, o2 + U2 * u + V2 * v + N2 * w)
        tv = (U0 * du + V0 * dv + N0 * dw, U1 * du + V1 * dv + N1 * dw, U2 * du + V2 * dv + N2 * dw)
        ta = (U0 * ddu + V0 * ddv + N0 * ddw, U1 * ddu + V1 * ddv + N1 * ddw, U2 * ddu + V2 * ddv + N2 * ddw)
        f = self.force
        if isinstance(f, tuple):
            f0, f1, T = f
            s = 1.0 if T <= 0.0 else smooth(tau / T)[0]
            f = f0 * (1.0 - s) + f1 * s
        return _new(PhaseSample, (sub3(tp, self.offset), tv, ta, self.yaw, 0.0, tp, tv, ta, f))


def const_uvw(u, v, w):
    """An :class:`OnPlane` profile that holds the tool at ``(u, v, w)``."""

    def f(tau):
        return (u, v, w), ZERO3, ZERO3

    return f


def w_profile(u, v, fn):
    """Motion along the normal only: ``fn(tau) -> (w, dw, ddw)``."""

    def f(tau):
        w, dw, ddw = fn(tau)
        return (u, v, w), (0.0, 0.0, dw), (0.0, 0.0, ddw)

    return f


def slowed_sample(smp: PhaseSample, rate: float) -> PhaseSample:
    """A sample of the ``path`` phase traced at ``rate`` of its planned speed: velocities
    times ``rate``, accelerations times ``rate**2`` (the rate's own change left out)."""
    r2 = rate * rate
    return _new(
        PhaseSample,
        (
            smp.vehicle_p_ned,
            tuple(x * rate for x in smp.vehicle_v_ned),
            tuple(x * r2 for x in smp.vehicle_a_ned),
            smp.yaw,
            smp.yaw_rate * rate,
            smp.tool_p,
            tuple(x * rate for x in smp.tool_v),
            tuple(x * r2 for x in smp.tool_a),
            smp.force_n,
        ),
    )


# ----------------------------------------------------------------------------------
# ee_path transfer with a heading change
# ----------------------------------------------------------------------------------
def turn_duration(posture0, posture1, dyaw: float, speed: float, accel: float) -> float:
    """Shortest transfer (s) that turns the vehicle by ``dyaw`` (rad) within the peak yaw rate
    of goto steps (``DEFAULTS["goto.yaw_rate"]``, :data:`~uam_fc.trajectory.profiles.YAW_ACCEL`),
    and swings the vehicle round the tool (an arc of ``|dyaw|`` x the horizontal lever) within
    the transfer's peak ``speed`` and ``accel``, as the sequencer bounds the straight parts at
    the ``ee_path`` start."""
    lever = max(math.hypot(posture0[0], posture0[1]), math.hypot(posture1[0], posture1[1]))
    turn = minjerk_duration(dyaw, DEFAULTS["goto.yaw_rate"], YAW_ACCEL)
    return max(turn, minjerk_duration(dyaw * lever, speed, accel))


class TurnBlend:
    """The ``transfer`` of an ``ee_path`` that turns the vehicle from ``yaw0`` to ``yaw1``.

    One min-jerk ``s(tau)`` over ``duration`` drives the tool straight from ``tp0`` to ``tp1``
    (NED), the yaw ``yaw0 + dyaw s`` (the short way) and the posture (tool relative to the
    vehicle, FRD) straight from ``posture0`` to ``posture1``; the vehicle is the tool minus
    ``R_z(yaw) posture``. The arm's posture in the body thus moves along a straight line while
    the vehicle swings round the tool (a :class:`Blend` of the two vehicle end points would
    swing the tool through the joint-1 axis under the shoulder on a half turn). Ends exact:
    ``vp0``/``yaw0`` at ``tau <= 0``, ``vp1``/``yaw1`` once ``s`` reaches 1.

    Derivatives with ``psi' = dyaw s'``, ``p' = dp s'`` and ``J (x, y, z) = (-y, x, 0)``:
    ``d/dt R_z p = R_z (psi' J p + p')``,
    ``d2/dt2 R_z p = R_z (psi'' J p + 2 psi' J p' - psi'^2 (p_x, p_y, 0) + p'')``.
    """

    __slots__ = ("name", "duration", "frame", "vp0", "vp1", "yaw0", "yaw1", "dyaw", "tp0", "tp1", "pp0", "dp", "normal")

    def __init__(self, name, duration, vp0, vp1, yaw0, yaw1, tp0, tp1, posture0, posture1):
        self.name, self.duration, self.frame, self.normal = name, duration, "ned", None
        self.vp0, self.vp1, self.tp0, self.tp1 = tuple(vp0), tuple(vp1), tuple(tp0), tuple(tp1)
        self.yaw0, self.yaw1 = yaw0, yaw1
        self.dyaw = wrap_angle(yaw1 - yaw0)
        self.pp0 = tuple(float(x) for x in posture0)
        self.dp = sub3(tuple(float(x) for x in posture1), self.pp0)

    def sample(self, tau: float) -> PhaseSample:
        T = self.duration
        if T <= 0.0 or tau >= T:
            return _new(PhaseSample, (self.vp1, ZERO3, ZERO3, self.yaw1, 0.0, self.tp1, ZERO3, ZERO3, None))
        if tau <= 0.0:
            return _new(PhaseSample, (self.vp0, ZERO3, ZERO3, self.yaw0, 0.0, self.tp0, ZERO3, ZERO3, None))
        s, ds, dds = smooth(tau / T)
        ds, dds = ds / T, dds / (T * T)
        b0, b1, dp = self.tp0, self.tp1, self.dp
        dt = sub3(b1, b0)
        tp = (b0[0] + dt[0] * s, b0[1] + dt[1] * s, b0[2] + dt[2] * s)
        tv = (dt[0] * ds, dt[1] * ds, dt[2] * ds)
        ta = (dt[0] * dds, dt[1] * dds, dt[2] * dds)
        yaw = wrap_angle(self.yaw0 + self.dyaw * s)
        w, dw = self.dyaw * ds, self.dyaw * dds  # yaw rate, yaw acceleration
        p = (self.pp0[0] + dp[0] * s, self.pp0[1] + dp[1] * s, self.pp0[2] + dp[2] * s)
        pv = (dp[0] * ds, dp[1] * ds, dp[2] * ds)
        pa = (dp[0] * dds, dp[1] * dds, dp[2] * dds)
        # body-frame (level) rates of the offset R_z(yaw) p, then rotated into NED
        ov = (-w * p[1] + pv[0], w * p[0] + pv[1], pv[2])
        oa = (
            -dw * p[1] - 2.0 * w * pv[1] - w * w * p[0] + pa[0],
            dw * p[0] + 2.0 * w * pv[0] - w * w * p[1] + pa[1],
            pa[2],
        )
        off, off_v, off_a = rz(yaw, p), rz(yaw, ov), rz(yaw, oa)
        return _new(PhaseSample, (sub3(tp, off), sub3(tv, off_v), sub3(ta, off_a), yaw, w, tp, tv, ta, None))
