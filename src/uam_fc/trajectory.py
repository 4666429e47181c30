"""Reference generator: turns a :class:`~uam_fc.mission.MissionPlan` into setpoints over time.

Pure and deterministic: no clocks, no I/O. :class:`MissionSequencer` is driven by the mission
time ``t_s`` (s, 0 when the mission starts, non-decreasing between calls) and by two
measurements: ``in_contact`` (the controller's contact detector, used by ``ee_path``) and
``vehicle_p_ned`` (used only by steps with a ``tolerance``). The same call sequence always
gives the same references. Step and phase boundaries fall at exact times (a step that ends
between two calls starts the next one at its end time, not at the call), so the schedule does
not depend on the call rate; events (contact, tolerance reached) take the time of the call
that reports them.

Every step starts and ends at rest (zero velocity and acceleration), and each starts from the
previous step's final *reference* (not from the measured state), so position and velocity of
all references are continuous across steps; inside a step they are continuous too:

* ``takeoff``/``goto``/``land``/``arm_move``: straight-line minimum-jerk (quintic
  ``10x^3 - 15x^4 + 6x^5``) profiles, end points exact. Duration: ``duration`` if given, else
  ``max(1.875 d / speed, sqrt(5.7735 d / accel))`` (peak speed and peak acceleration of the
  min-jerk profile), for goto also ``1.875 |dyaw| / yaw_rate`` and
  ``sqrt(5.7735 |dyaw| / YAW_ACCEL)``. Yaw turns the short way. Completion is time-based; with
  ``tolerance`` the final setpoint is then held (phase ``"wait"``) until
  ``|vehicle_p_ned - target| <= tolerance`` or ``timeout`` s (then a warning and, unless the
  step's ``on_timeout`` is ``continue``, a ``timeout`` :class:`SequencerFailure`).
* ``hold``: every reference constant for ``duration`` s.
* ``ee_path``: phases ``transfer`` (min-jerk of the tool to ``standoff`` above the path start
  along the plane normal, the vehicle moving with it to keep ``posture_frd``), ``approach``
  (along -normal at ``approach_speed`` with smooth ramps, until ``in_contact``; if no contact
  by ``search_depth`` below the commanded plane: warning and ``contact_not_found`` failure,
  then ``retract``), ``contact``
  (quintic stop from the approach velocity: the normal height where it stops is the path's
  height), ``press`` (force 0 -> ``force``, quintic over ``force_ramp`` s), ``dwell``
  (``settle`` s), ``path`` (the chain of lines and arcs at ``speed``; the speed ramps up and
  down with a quintic velocity profile of peak acceleration ``accel`` at the path ends and at
  every corner, where the reference stops; junctions whose directions differ by less than
  ``CORNER_ANGLE`` rad are passed at speed), ``release`` (force -> 0), ``retract`` (min-jerk
  along +normal to ``max(w + retract, standoff)``), ``settle`` (everything held until
  ``|vehicle_p_ned - vehicle reference| <= release_tolerance`` or ``release_timeout`` s, then a
  warning and, as for ``wait``, a ``timeout`` failure; no wait without ``vehicle_p_ned``: the
  next step holds the tool body-fixed, so a vehicle that sank when the contact let
  go would lower it onto the surface again). ``in_contact`` is acted upon only during
  ``approach``; a later loss of contact does not stop the path (the force loop handles it).
  Path acceleration is discontinuous only where the curvature jumps (line <-> arc at speed).

Tool reference frames: the arm target is either body-fixed (``Reference.arm_frd``, FRD
relative to the vehicle CoM; the arm keeps the tool there whatever the vehicle does) or
world-fixed (``Reference.ee``, NED; the controller turns it into joint targets through the
measured vehicle pose). Exactly one is set. ``arm_move target_ned`` and ``ee_path`` make it
NED; ``arm_move target_frd``, ``takeoff``, ``goto`` and ``land`` make it FRD; ``hold`` keeps it.
Conversions happen at rest at a step start using the *reference* vehicle pose taken level
(roll = pitch = 0) at the reference yaw, so the tool reference is continuous in NED.

During ``ee_path`` the vehicle reference is the tool reference minus ``R_z(yaw) posture_frd``
(the tool position relative to the vehicle, FRD, level), so vehicle and tool move together
and the arm absorbs the vehicle's error.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from .contact_plan import task_heading
from .messages import ContactSetpoint, ContactTask, EndEffectorSetpoint, PositionSetpoint
from .mission import (
    DEFAULTS,
    ArcSegment,
    ArmMoveStep,
    EePathStep,
    GotoStep,
    HoldStep,
    LandStep,
    MissionPlan,
    TakeoffStep,
)

__all__ = [
    "StartState",
    "ArmTarget",
    "EeReference",
    "Reference",
    "SequencerStatus",
    "SequencerFailure",
    "MissionSequencer",
    "PlanePath",
    "RampProfile",
    "minjerk_duration",
    "CORNER_ANGLE",
    "YAW_ACCEL",
]

CORNER_ANGLE = 1e-3  # rad: junctions turning less than this are passed at speed
YAW_ACCEL = 1.0  # rad/s^2, peak yaw acceleration of goto profiles without a duration
_MJ_V = 1.875  # peak velocity of the min-jerk profile: 1.875 d / T
_MJ_A = 10.0 / math.sqrt(3.0)  # peak acceleration: 5.7735 d / T^2
_STOP_MIN = 0.1  # s, shortest contact stop
ABORT_RAMP_S = 0.2  # s, force ramp to 0 after the contact guard trips (the controller's default)


# ----------------------------------------------------------------------------------
# Public result types
# ----------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class StartState:
    """The state the mission starts from (t = 0), e.g. the first measurements.

    ``p_ned`` (3,) vehicle CoM, m; ``yaw`` rad; ``tool_frd`` (3,) the tool point relative to
    the vehicle CoM in FRD, m (forward kinematics of the measured joint angles).
    """

    p_ned: np.ndarray
    yaw: float
    tool_frd: np.ndarray


@dataclass(frozen=True, slots=True)
class ArmTarget:
    """Body-fixed tool reference: FRD relative to the vehicle CoM; m, m/s, m/s^2."""

    p_frd: np.ndarray
    v_frd: np.ndarray
    a_frd: np.ndarray


@dataclass(frozen=True, slots=True)
class EeReference:
    """World-fixed tool reference in NED; m, m/s, m/s^2."""

    p_ned: np.ndarray
    v_ned: np.ndarray
    a_ned: np.ndarray

    def setpoint(self) -> EndEffectorSetpoint:
        return EndEffectorSetpoint(self.p_ned, self.v_ned)


@dataclass(frozen=True, slots=True)
class Reference:
    """Everything the controller tracks at mission time ``t_s`` (s).

    ``step_index`` (0-based; the last step's once done), ``step_type``, ``phase`` (``move``,
    ``wait``, ``hold``, ``transfer``, ``approach``, ``contact``, ``press``, ``dwell``,
    ``path``, ``release``, ``retract``, ``settle``, ``done``). ``vehicle``: CoM position/velocity/
    acceleration (NED) and yaw (rad), always set; ``yaw_rate`` rad/s. Tool: exactly one of
    ``arm_frd`` (body-fixed) and ``ee`` (NED). ``contact``: plane normal (NED, out of the
    surface) and normal force (N) to apply, from contact detection to the end of ``release``;
    else None. ``ee_tracking``: the tool follows a world-fixed reference (``ee`` is set), so its
    NED tracking error is meaningful. ``done``: the mission is complete (references frozen).
    ``task``: during an ``ee_path`` step, the step and its force for the contact guard.
    """

    t_s: float
    step_index: int
    step_type: str
    phase: str
    vehicle: PositionSetpoint
    yaw_rate: float
    arm_frd: ArmTarget | None
    ee: EeReference | None
    contact: ContactSetpoint | None
    ee_tracking: bool
    done: bool
    task: ContactTask | None = None


@dataclass(frozen=True, slots=True)
class SequencerFailure:
    """A mission task not done as planned, so that a run never skips one in silence: ``kind``
    ``contact_not_found`` (an ``ee_path`` approach reached ``search_depth`` without contact;
    the path was skipped) or ``timeout`` (a ``wait`` or ``settle`` ran out and the step's
    ``on_timeout`` is ``fail``); mission time ``t_s`` (s) when it was decided, ``step`` index
    and a ``detail`` that names the step (``steps[3] (ee_path): ...``)."""

    kind: str
    t_s: float
    step: int
    detail: str

    def to_dict(self) -> dict:
        """JSON-ready ``{"kind", "t_s", "step", "detail"}``."""
        return {"kind": self.kind, "t_s": float(self.t_s), "step": int(self.step), "detail": self.detail}


@dataclass(frozen=True, slots=True)
class SequencerStatus:
    """Internals for logs: current step/phase and their start times (s), the time contact was
    detected in the current ``ee_path`` (or None), and the warnings so far (e.g. a tolerance
    timeout or an approach that found no contact) and the failures among them."""

    step_index: int
    step_type: str
    phase: str
    step_start_s: float
    phase_start_s: float
    contact_s: float | None
    done: bool
    warnings: tuple[str, ...]
    aborts: tuple[tuple[float, int, str], ...] = ()  # (t_s, step, reason) of each guard abort
    failures: tuple[SequencerFailure, ...] = ()


# ----------------------------------------------------------------------------------
# Profiles
# ----------------------------------------------------------------------------------
def _smooth(x: float) -> tuple[float, float, float]:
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
            h, dh, _ = _smooth(x)
            return V * Tr * x**4 * (2.5 - 3.0 * x + x * x), V * h, V * dh / Tr
        if t <= T - Tr:
            return 0.5 * V * Tr + V * (t - Tr), V, 0.0
        x = (T - t) / Tr
        h, dh, _ = _smooth(x)
        return self.length - V * Tr * x**4 * (2.5 - 3.0 * x + x * x), V * h, -V * dh / Tr


class PlanePath:
    """The chain of lines and arcs of an ``ee_path`` placed at ``start_uv`` (plane coordinates,
    m), timed at ``speed`` with ramps of peak acceleration ``accel``.

    ``runs``: groups of consecutive segments joined without a corner (direction change below
    :data:`CORNER_ANGLE`); the reference stops only between runs. ``sample(t)`` returns plane
    coordinates ``(u, v)``, their rates and accelerations (tuples of 2).
    """

    def __init__(self, segments, start_uv, speed: float, accel: float):
        su, sv = float(start_uv[0]), float(start_uv[1])
        self.segments = []  # (kind, data, length)
        for seg in segments:
            if isinstance(seg, ArcSegment):
                c = (seg.center_uv[0] + su, seg.center_uv[1] + sv)
                self.segments.append(("arc", (c, seg.radius, seg.start_angle, seg.angle), seg.length))
            else:
                p0 = (seg.start_uv[0] + su, seg.start_uv[1] + sv)
                p1 = (seg.end_uv[0] + su, seg.end_uv[1] + sv)
                L = seg.length
                self.segments.append(("line", (p0, ((p1[0] - p0[0]) / L, (p1[1] - p0[1]) / L)), L))
        self.start_uv = (su, sv)
        self.length = float(sum(s[2] for s in self.segments))
        runs, current = [], [0]
        for i in range(1, len(self.segments)):
            if _turn_angle(self._tangent(i - 1, end=True), self._tangent(i, end=False)) > CORNER_ANGLE:
                runs.append(current)
                current = []
            current.append(i)
        runs.append(current)
        self.runs = []  # (segment indices, cumulative start lengths, profile)
        self.run_start_s = []
        t = 0.0
        for idx in runs:
            starts, acc = [], 0.0
            for i in idx:
                starts.append(acc)
                acc += self.segments[i][2]
            self.runs.append((idx, starts, RampProfile(acc, speed, accel)))
            self.run_start_s.append(t)
            t += self.runs[-1][2].duration
        self.duration = t

    def _tangent(self, i: int, end: bool) -> tuple[float, float]:
        kind, data, L = self.segments[i]
        if kind == "line":
            return data[1]
        c, r, th0, ang = data
        phi = th0 + ang if end else th0
        sgn = 1.0 if ang > 0.0 else -1.0
        return (-sgn * math.sin(phi), sgn * math.cos(phi))

    def corners(self) -> list[tuple[float, float]]:
        """Plane coordinates of the points where the reference stops (run junctions)."""
        out = []
        for idx, _, _ in self.runs[1:]:
            out.append(self._point(idx[0], 0.0))
        return out

    def _point(self, i: int, s: float) -> tuple[float, float]:
        return self._eval(i, s, 0.0, 0.0)[0]

    def _eval(self, i, s, sd, sdd):
        kind, data, L = self.segments[i]
        if kind == "line":
            (x0, y0), (tx, ty) = data
            return (x0 + tx * s, y0 + ty * s), (tx * sd, ty * sd), (tx * sdd, ty * sdd)
        (cx, cy), r, th0, ang = data
        sgn = 1.0 if ang > 0.0 else -1.0
        phi = th0 + sgn * s / r
        c, sn = math.cos(phi), math.sin(phi)
        tx, ty = -sgn * sn, sgn * c
        k = sd * sd / r
        return (cx + r * c, cy + r * sn), (tx * sd, ty * sd), (tx * sdd - c * k, ty * sdd - sn * k)

    def sample(self, t: float):
        """``((u, v), (du, dv), (ddu, ddv))`` at time ``t`` (s) from the path start."""
        if t <= 0.0:
            j, t_run = 0, 0.0
        else:
            j = max(0, bisect.bisect_right(self.run_start_s, t) - 1)
            t_run = t - self.run_start_s[j]
        idx, starts, prof = self.runs[j]
        s, sd, sdd = prof.sample(t_run)
        k = max(0, bisect.bisect_right(starts, s) - 1)
        return self._eval(idx[k], s - starts[k], sd, sdd)


def _turn_angle(a, b) -> float:
    return abs(math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1]))


def _wrap(angle: float) -> float:
    return math.remainder(angle, 2.0 * math.pi)


def _rz(yaw: float, x) -> tuple[float, float, float]:
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * x[0] - s * x[1], s * x[0] + c * x[1], float(x[2]))


def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dist(a, b) -> float:
    return math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)


_ZERO = (0.0, 0.0, 0.0)


# ----------------------------------------------------------------------------------
# Phases (internal)
# ----------------------------------------------------------------------------------
class _Blend:
    """Min-jerk of the vehicle (position, yaw), the tool (in ``frame``) and the force over
    ``duration`` s (None: hold the end values for ever)."""

    __slots__ = ("name", "duration", "frame", "vp0", "vp1", "yaw0", "dyaw", "yaw1", "tp0", "tp1", "f0", "f1", "normal")

    def __init__(self, name, duration, vp0, vp1, yaw0, yaw1, frame, tp0, tp1, f0=None, f1=None, normal=None):
        self.name, self.duration, self.frame = name, duration, frame
        self.vp0, self.vp1, self.tp0, self.tp1 = tuple(vp0), tuple(vp1), tuple(tp0), tuple(tp1)
        self.yaw0, self.yaw1 = yaw0, yaw1
        self.dyaw = _wrap(yaw1 - yaw0)
        self.f0, self.f1, self.normal = f0, f1, normal

    def sample(self, tau: float):
        T = self.duration
        if T is None or T <= 0.0:
            s, ds, dds = 1.0, 0.0, 0.0
        else:
            s, ds, dds = _smooth(tau / T)
            ds, dds = ds / T, dds / (T * T)
        r = 1.0 - s
        a0, a1, b0, b1 = self.vp0, self.vp1, self.tp0, self.tp1
        vp = (a0[0] * r + a1[0] * s, a0[1] * r + a1[1] * s, a0[2] * r + a1[2] * s)
        dv = _sub(a1, a0)
        tp = (b0[0] * r + b1[0] * s, b0[1] * r + b1[1] * s, b0[2] * r + b1[2] * s)
        dt = _sub(b1, b0)
        yaw = self.yaw1 if s == 1.0 else _wrap(self.yaw0 + self.dyaw * s)
        force = None if self.f0 is None else self.f0 * r + self.f1 * s
        return (
            vp,
            (dv[0] * ds, dv[1] * ds, dv[2] * ds),
            (dv[0] * dds, dv[1] * dds, dv[2] * dds),
            yaw,
            self.dyaw * ds,
            tp,
            (dt[0] * ds, dt[1] * ds, dt[2] * ds),
            (dt[0] * dds, dt[1] * dds, dt[2] * dds),
            force,
        )


class _OnPlane:
    """A tool motion in plane coordinates (u, v, w); the vehicle follows at ``offset_ned``."""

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

    def sample(self, tau: float):
        (u, v, w), (du, dv, dw), (ddu, ddv, ddw) = self.profile(tau)
        (o0, o1, o2), (U0, U1, U2), (V0, V1, V2), (N0, N1, N2) = self._axes
        tp = (o0 + U0 * u + V0 * v + N0 * w, o1 + U1 * u + V1 * v + N1 * w, o2 + U2 * u + V2 * v + N2 * w)
        tv = (U0 * du + V0 * dv + N0 * dw, U1 * du + V1 * dv + N1 * dw, U2 * du + V2 * dv + N2 * dw)
        ta = (U0 * ddu + V0 * ddv + N0 * ddw, U1 * ddu + V1 * ddv + N1 * ddw, U2 * ddu + V2 * ddv + N2 * ddw)
        f = self.force
        if isinstance(f, tuple):
            f0, f1, T = f
            s = 1.0 if T <= 0.0 else _smooth(tau / T)[0]
            f = f0 * (1.0 - s) + f1 * s
        return _sub(tp, self.offset), tv, ta, self.yaw, 0.0, tp, tv, ta, f


def _const_uvw(u, v, w):
    def f(tau):
        return (u, v, w), _ZERO, _ZERO

    return f


def _w_profile(u, v, fn):
    """Motion along the normal only: ``fn(tau) -> (w, dw, ddw)``."""

    def f(tau):
        w, dw, ddw = fn(tau)
        return (u, v, w), (0.0, 0.0, dw), (0.0, 0.0, ddw)

    return f


def _quintic_stop(p0, v0, a0, T):
    """1-D quintic from (p0, v0, a0) to rest at ``p0 + v0 T/2 + a0 T^2/12`` after T s."""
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


def _minjerk_1d(p0, p1, T):
    def f(tau):
        if T <= 0.0:
            return p1, 0.0, 0.0
        s, ds, dds = _smooth(tau / T)
        return p0 * (1.0 - s) + p1 * s, (p1 - p0) * ds / T, (p1 - p0) * dds / (T * T)

    return f


# ----------------------------------------------------------------------------------
# The sequencer
# ----------------------------------------------------------------------------------
class MissionSequencer:
    """Runs a mission plan: ``reference(t_s, ...)`` -> :class:`Reference`.

    Construct with the plan and the :class:`StartState` measured at t = 0. Call
    :meth:`reference` with non-decreasing mission times; it advances through steps and
    phases (see the module docstring). :meth:`status` reports internals; :meth:`reset`
    restarts the mission (optionally from a new start state).
    """

    def __init__(self, plan: MissionPlan, start: StartState):
        self.plan = plan
        ground = plan.start == "ground"
        for i, step in enumerate(plan.steps):
            if isinstance(step, TakeoffStep):
                ground = True
            if isinstance(step, LandStep) and step.ground_z is None and not ground:
                raise ValueError(f"steps[{i}] (land): no takeoff precedes it and no ground_z is given")
        self.reset(start)

    # -- lifecycle ------------------------------------------------------------------
    def reset(self, start: StartState | None = None) -> None:
        """Restart at t = 0 from ``start`` (default: the previous start state)."""
        if start is not None:
            p = np.asarray(start.p_ned, dtype=float)
            tool = np.asarray(start.tool_frd, dtype=float)
            if p.shape != (3,) or tool.shape != (3,) or not (np.all(np.isfinite(p)) and np.all(np.isfinite(tool))):
                raise ValueError(f"start state must hold finite 3-vectors, got p_ned={start.p_ned!r}, tool_frd={start.tool_frd!r}")
            if not math.isfinite(float(start.yaw)):
                raise ValueError(f"start yaw must be finite, got {start.yaw!r}")
            self._start = start
        s = self._start
        self._veh = tuple(float(x) for x in s.p_ned)
        self._yaw = _wrap(float(s.yaw))
        self._frame = "frd"
        self._tool = tuple(float(x) for x in s.tool_frd)
        self._ground_z = self._veh[2]
        self._warnings: list[str] = []
        self._failures: list[SequencerFailure] = []
        self._t_last = 0.0
        self._contact_s = None
        self._index = -1
        self._step_t0 = 0.0
        self._wait_tol = None
        self._aborts: list[tuple[float, int, str]] = []
        self._after_abort = None  # what follows the aborted step: "continue" | "hold" | "land"
        self._landing = False  # the land an abort with on_abort: land started
        self._start_step(0, 0.0)

    def status(self) -> SequencerStatus:
        return SequencerStatus(
            step_index=self._ref_index(),
            step_type=self._ref_type(),
            phase=self._phase.name,
            step_start_s=self._step_t0,
            phase_start_s=self._phase_t0,
            contact_s=self._contact_s,
            done=self._index >= len(self.plan.steps),
            warnings=tuple(self._warnings),
            aborts=tuple(self._aborts),
            failures=tuple(self._failures),
        )

    @property
    def done(self) -> bool:
        return self._index >= len(self.plan.steps)

    # -- main entry -----------------------------------------------------------------
    def reference(self, t_s: float, *, in_contact: bool = False, vehicle_p_ned=None, path_rate: float = 1.0,
                  abort: tuple[int, str] | None = None) -> Reference:
        """References at mission time ``t_s`` (s, >= 0, non-decreasing between calls).

        ``in_contact``: the tool touches a surface (acted upon during ``ee_path`` approach);
        ``vehicle_p_ned`` (3,) measured CoM position, m (only steps with ``tolerance``).
        ``path_rate`` (0..1): how fast an ``ee_path``'s ``path`` phase advances since the last
        call (1: as planned; the controller lowers it when the yaw runs out, see
        ``FlightController.path_rate``): its clock runs at that rate and its velocity and
        acceleration references scale with it. ``abort``: ``(step, reason)``, the contact
        guard of the controller tripped while watching step ``step`` (its
        ``ContactTask.step``) for ``reason`` (``uam_fc.control.contact_guard.REASONS``): if
        that is the current step, the ``ee_path`` lets go (force to 0 in :data:`ABORT_RAMP_S`), retracts along the
        normal to its standoff, settles and skips the rest of its path; then the mission
        goes on as the step's ``on_abort`` says. Ignored outside an ``ee_path`` step and after
        the step's first abort.
        """
        t = float(t_s)
        if not math.isfinite(t) or t < 0.0:
            raise ValueError(f"t_s must be finite and >= 0, got {t_s!r}")
        if t < self._t_last:
            raise ValueError(f"t_s must not decrease: got {t} after {self._t_last}")
        dt = t - self._t_last
        self._t_last = t
        if abort is not None and abort[0] == self._index:
            self._abort(t, str(abort[1]))
        slowed = self._phase.name == "path" and path_rate < 1.0
        if slowed:
            path_rate = max(0.0, float(path_rate)) if math.isfinite(path_rate) else 0.0
            self._phase_t0 += (1.0 - path_rate) * dt  # the path's clock runs at path_rate
        while True:
            ph, t0 = self._phase, self._phase_t0
            tau = t - t0
            if ph.name == "approach":
                if in_contact:
                    self._on_contact(t, min(tau, ph.duration))
                    continue
                if tau >= ph.duration:
                    self._approach_failed(t0 + ph.duration)
                    continue
                break
            if ph.name in ("settle", "wait"):
                # waiting for the vehicle: after an ee_path's retract (settle: back at its
                # reference; without a measured position there is nothing to wait for) or at
                # the end of a step with a tolerance (wait)
                if ph.name == "settle":
                    tol, fail = self._ee["step"].release_tolerance, self._ee["step"].on_timeout != "continue"
                    arrived = vehicle_p_ned is None or _dist(vehicle_p_ned, self._veh) <= tol
                else:
                    arrived = vehicle_p_ned is not None and _dist(vehicle_p_ned, self._wait_target) <= self._wait_tol
                    fail = self._wait_fail
                if arrived:
                    self._end_step(t)
                    continue
                if tau >= ph.duration:
                    what = (f"vehicle not within {tol} m of its reference {ph.duration} s after the retract"
                            if ph.name == "settle" else
                            f"not within {self._wait_tol} m of {list(self._wait_target)} "
                            f"{ph.duration} s after its profile ended")
                    self._warnings.append(f"{self._label()}: {what}; continuing")
                    if fail:
                        self._failures.append(SequencerFailure("timeout", t0 + ph.duration, self._index,
                                                               f"{self._label()}: {what}"))
                    self._end_step(t0 + ph.duration)
                    continue
                break
            if ph.duration is not None and tau >= ph.duration:
                self._end_phase(t0 + ph.duration)
                continue
            break
        smp = ph.sample(tau)
        if slowed and ph.name == "path":
            smp = _slowed(smp, path_rate)
        return self._make_reference(t, smp)

    # -- helpers ---------------------------------------------------------------------
    def _label(self) -> str:
        return f"steps[{self._index}] ({self.plan.steps[self._index].type})"

    def _ref_index(self) -> int:
        return min(self._index, len(self.plan.steps) - 1)

    def _ref_type(self) -> str:
        if self._landing and self._index < len(self.plan.steps):
            return "land"
        return self.plan.steps[self._ref_index()].type

    def _make_reference(self, t: float, smp) -> Reference:
        vp, vv, va, yaw, yaw_rate, tp, tv, ta, force = smp
        ph = self._phase
        vehicle = PositionSetpoint(np.array(vp), np.array(vv), np.array(va), float(yaw))
        if ph.frame == "frd":
            arm, ee = ArmTarget(np.array(tp), np.array(tv), np.array(ta)), None
        else:
            arm, ee = None, EeReference(np.array(tp), np.array(tv), np.array(ta))
        contact = None if force is None else ContactSetpoint(ph.normal, float(force))
        done = self._index >= len(self.plan.steps)
        task = None
        if not done and not self._landing:
            step = self.plan.steps[self._index]
            if isinstance(step, EePathStep):
                task = ContactTask(self._index, float(step.force))
        return Reference(
            t_s=t,
            step_index=self._ref_index(),
            step_type=self._ref_type(),
            phase=ph.name,
            vehicle=vehicle,
            yaw_rate=float(yaw_rate),
            arm_frd=arm,
            ee=ee,
            contact=contact,
            ee_tracking=ee is not None,
            done=done,
            task=task,
        )

    def _set_phase(self, phase, t0: float) -> None:
        self._phase, self._phase_t0 = phase, t0

    def _rest_from_phase(self, tau) -> None:
        """Take the rest state (end of the current phase) as the new step-boundary state."""
        vp, _, _, yaw, _, tp, _, _, _ = self._phase.sample(tau)
        self._veh, self._yaw, self._tool, self._frame = vp, yaw, tp, self._phase.frame

    def _tool_frd(self) -> tuple:
        if self._frame == "frd":
            return self._tool
        return _rz(-self._yaw, _sub(self._tool, self._veh))

    def _tool_ned(self) -> tuple:
        if self._frame == "ned":
            return self._tool
        return _add(self._veh, _rz(self._yaw, self._tool))

    def _hold_phase(self, name, duration, force=None, normal=None):
        return _Blend(name, duration, self._veh, self._veh, self._yaw, self._yaw, self._frame, self._tool, self._tool,
                      force, force, normal)

    # -- step transitions -------------------------------------------------------------
    def _end_phase(self, t_end: float) -> None:
        """The current fixed-duration phase ended at ``t_end``: next phase or next step."""
        ph = self._phase
        nxt = self._pending.pop(0) if self._pending else None
        if nxt is None:
            self._rest_from_phase(ph.duration if ph.duration is not None else 0.0)
            if ph.name == "move" and self._wait_tol is not None:
                self._set_phase(self._hold_phase("wait", self._wait_timeout), t_end)
                return
            if ph.name == "retract":
                self._set_phase(self._hold_phase("settle", self._ee["step"].release_timeout), t_end)
                return
            self._end_step(t_end)
            return
        if callable(nxt):
            self._rest_from_phase(ph.duration)
            nxt = nxt()
        self._set_phase(nxt, t_end)

    def _end_step(self, t_end: float) -> None:
        after, self._after_abort = self._after_abort, None
        if self._landing:  # the abort's land is down: the mission ends
            self._landing = False
            self._start_step(len(self.plan.steps), t_end)
        elif after == "hold":
            self._set_phase(self._hold_phase("aborted", None), t_end)
        elif after == "land":
            self._landing = True
            step = LandStep(DEFAULTS["land.speed"], None, DEFAULTS["vehicle.accel"], None, None,
                            DEFAULTS["settle.timeout"])
            self._pending = []
            self._wait_tol = None
            self._start_vehicle_move(step, t_end)
        else:
            self._start_step(self._index + 1, t_end)

    def _abort(self, t: float, reason: str) -> None:
        """The contact guard tripped: let go where the tool is now, retract, settle, skip."""
        if self._index >= len(self.plan.steps) or self._landing or self._after_abort is not None:
            return
        step = self.plan.steps[self._index]
        ph = self._phase
        if not isinstance(step, EePathStep) or ph.name in ("retract", "settle", "aborted"):
            return
        smp = ph.sample(max(0.0, t - self._phase_t0))
        tool, force = smp[5], smp[8]
        self._veh, self._yaw, self._tool, self._frame = smp[0], smp[3], tool, "ned"
        u, v, w = (float(c) for c in step.plane.coords(tool))
        self._aborts.append((t, self._index, reason))
        self._warnings.append(f"{self._label()}: contact guard tripped ({reason}) at t = {t:.2f} s; "
                              "letting go, retracting and skipping the rest of the path")
        self._after_abort = step.on_abort
        e = self._ee
        let_go = _OnPlane("abort", ABORT_RAMP_S if force is not None else 0.0, step.plane, e["offset"], e["yaw"],
                          _const_uvw(u, v, w), force=None if force is None else (float(force), 0.0, ABORT_RAMP_S))
        self._set_phase(let_go, t)
        self._pending = [lambda: self._retract_phase((u, v), w)]

    def _start_step(self, i: int, t0: float) -> None:
        self._index, self._step_t0 = i, t0
        self._pending = []
        self._wait_tol = None
        self._contact_s = None
        steps = self.plan.steps
        if i >= len(steps):
            self._set_phase(self._hold_phase("done", None), t0)
            return
        step = steps[i]
        if isinstance(step, HoldStep):
            self._set_phase(self._hold_phase("hold", step.duration), t0)
        elif isinstance(step, (TakeoffStep, GotoStep, LandStep)):
            self._start_vehicle_move(step, t0)
        elif isinstance(step, ArmMoveStep):
            self._start_arm_move(step, t0)
        elif isinstance(step, EePathStep):
            self._start_ee_path(step, t0)
        else:  # pragma: no cover - the loader only produces the types above
            raise TypeError(f"unknown step {step!r}")

    def _start_vehicle_move(self, step, t0: float) -> None:
        tool = self._tool_frd()  # the arm rides with the vehicle while it flies
        self._frame, self._tool = "frd", tool
        p0, yaw0 = self._veh, self._yaw
        yaw1 = yaw0
        if isinstance(step, TakeoffStep):
            self._ground_z = p0[2]
            p1 = (p0[0], p0[1], p0[2] - step.altitude)
        elif isinstance(step, LandStep):
            p1 = (p0[0], p0[1], step.ground_z if step.ground_z is not None else self._ground_z)
        else:
            p1 = tuple(float(x) for x in step.position_ned)
            if step.yaw is not None:
                yaw1 = _wrap(step.yaw)
        if step.duration is not None:
            T = step.duration
        else:
            T = minjerk_duration(_dist(p0, p1), step.speed, step.accel)
            if yaw1 != yaw0:
                dyaw = _wrap(yaw1 - yaw0)
                T = max(T, minjerk_duration(dyaw, step.yaw_rate, YAW_ACCEL))
        self._set_phase(_Blend("move", T, p0, p1, yaw0, yaw1, "frd", tool, tool), t0)
        if step.tolerance is not None:
            self._wait_tol, self._wait_timeout, self._wait_target = step.tolerance, step.timeout, p1
            self._wait_fail = step.on_timeout != "continue"

    def _start_arm_move(self, step: ArmMoveStep, t0: float) -> None:
        if step.target_frd is not None:
            frame, p0, p1 = "frd", self._tool_frd(), tuple(float(x) for x in step.target_frd)
        else:
            frame, p0, p1 = "ned", self._tool_ned(), tuple(float(x) for x in step.target_ned)
        T = step.duration if step.duration is not None else minjerk_duration(_dist(p0, p1), step.speed, step.accel)
        self._set_phase(_Blend("move", T, self._veh, self._veh, self._yaw, self._yaw, frame, p0, p1), t0)

    def _start_ee_path(self, step: EePathStep, t0: float) -> None:
        P = step.plane
        yaw0 = self._yaw
        posture0 = self._tool_frd()
        posture1 = posture0 if step.posture_frd is None else tuple(float(x) for x in step.posture_frd)
        # The step's heading: given, or the one that puts the normal force in the arm's plane
        # (a level surface keeps yaw0 itself, so its references are those of a fixed heading).
        yaw = _wrap(float(step.yaw)) if step.yaw is not None else task_heading(P.normal_ned, posture1, yaw0)
        dyaw = _wrap(yaw - yaw0)
        if dyaw == 0.0:
            yaw = yaw0
        tool0 = self._tool_ned()
        if step.start_uv is not None:
            su, sv = float(step.start_uv[0]), float(step.start_uv[1])
        else:
            c = P.coords(tool0)
            su, sv = float(c[0]), float(c[1])
        tool1 = tuple(float(x) for x in P.to_ned(su, sv, step.standoff))
        offset = _rz(yaw, posture1)
        veh1 = _sub(tool1, offset)
        vs, va = step.transfer_speed, step.accel
        T = max(
            minjerk_duration(_dist(tool0, tool1), vs, va),
            minjerk_duration(_dist(self._veh, veh1), vs, va),
            minjerk_duration(_dist(posture0, posture1), vs, va),
        )
        self._ee = {"step": step, "u": su, "v": sv, "offset": offset, "yaw": yaw}
        if dyaw == 0.0:
            transfer = _Blend("transfer", T, self._veh, veh1, yaw, yaw, "ned", tool0, tool1)
        else:
            T = max(T, _turn_duration(posture0, posture1, dyaw, vs, va))
            transfer = _TurnBlend("transfer", T, self._veh, veh1, yaw0, yaw, tool0, tool1, posture0, posture1)
        self._set_phase(transfer, t0)
        self._pending = [self._approach_phase]

    def _approach_phase(self):
        e = self._ee
        step = e["step"]
        prof = RampProfile(step.standoff + step.search_depth, step.approach_speed, step.accel)
        w0 = step.standoff

        def w_of(tau):
            s, sd, sdd = prof.sample(tau)
            return w0 - s, -sd, -sdd

        return _OnPlane("approach", prof.duration, step.plane, e["offset"], e["yaw"], _w_profile(e["u"], e["v"], w_of))

    def _on_contact(self, t: float, tau: float) -> None:
        e = self._ee
        step = e["step"]
        self._contact_s = t
        (_, _, w), (_, _, dw), (_, _, ddw) = self._phase.profile(tau)
        T = max(_STOP_MIN, 1.5 * abs(dw) / step.accel)
        fn, w_stop = _quintic_stop(w, dw, ddw, T)
        e["w"] = w_stop
        u, v, P, off, yaw = e["u"], e["v"], step.plane, e["offset"], e["yaw"]
        F = step.force
        self._set_phase(_OnPlane("contact", T, P, off, yaw, _w_profile(u, v, fn), force=0.0), t)
        path = PlanePath(step.segments, (u, v), step.speed, step.accel)
        end_uv = path.sample(path.duration)[0]
        e["end_uv"] = end_uv

        def path_profile(tau):
            (pu, pv), (du, dv), (ddu, ddv) = path.sample(tau)
            return (pu, pv, w_stop), (du, dv, 0.0), (ddu, ddv, 0.0)

        self._pending = [
            _OnPlane("press", step.force_ramp, P, off, yaw, _const_uvw(u, v, w_stop), force=(0.0, F, step.force_ramp)),
            _OnPlane("dwell", step.settle, P, off, yaw, _const_uvw(u, v, w_stop), force=F),
            _OnPlane("path", path.duration, P, off, yaw, path_profile, force=F),
            _OnPlane("release", step.force_ramp, P, off, yaw, _const_uvw(end_uv[0], end_uv[1], w_stop),
                     force=(F, 0.0, step.force_ramp)),
            lambda: self._retract_phase(end_uv, w_stop),
        ]

    def _approach_failed(self, t_end: float) -> None:
        e = self._ee
        step = e["step"]
        what = f"{self._label()}: no contact within {step.search_depth} m past the commanded plane"
        self._warnings.append(f"{what}; skipping the path and retracting")
        self._failures.append(SequencerFailure("contact_not_found", t_end, self._index, what))
        w_end = -step.search_depth
        self._rest_from_phase(self._phase.duration)
        self._pending = []
        self._set_phase(self._retract_phase((e["u"], e["v"]), w_end), t_end)

    def _retract_phase(self, uv, w_end):
        e = self._ee
        step = e["step"]
        w1 = max(w_end + step.retract, step.standoff)
        T = minjerk_duration(w1 - w_end, step.transfer_speed, step.accel)
        return _OnPlane("retract", T, step.plane, e["offset"], e["yaw"], _w_profile(uv[0], uv[1], _minjerk_1d(w_end, w1, T)))


def _slowed(smp, rate: float):
    """A sample of the ``path`` phase traced at ``rate`` of its planned speed: velocities
    times ``rate``, accelerations times ``rate**2`` (the rate's own change left out)."""
    vp, vv, va, yaw, yaw_rate, tp, tv, ta, force = smp
    r2 = rate * rate
    return (vp, tuple(x * rate for x in vv), tuple(x * r2 for x in va), yaw, yaw_rate * rate,
            tp, tuple(x * rate for x in tv), tuple(x * r2 for x in ta), force)


def nominal_duration(plan: MissionPlan, start: StartState) -> float:
    """Nominal mission duration (s): a throw-away sequencer run to its end, reporting contact
    at once (event-driven phases can take longer in flight)."""
    seq = MissionSequencer(plan, start)
    t, dt = 0.0, 0.05
    while not seq.reference(t, in_contact=True).done and t < 3600.0:
        t += dt
    return t


def mission_time_limit(nominal_s: float) -> float:
    """Safety limit (s) after which a mission that has not finished counts as incomplete."""
    return 1.5 * nominal_s + 30.0


# ----------------------------------------------------------------------------------
# ee_path transfer with a heading change (helpers of _start_ee_path)
# ----------------------------------------------------------------------------------
def _turn_duration(posture0, posture1, dyaw: float, speed: float, accel: float) -> float:
    """Shortest transfer (s) that turns the vehicle by ``dyaw`` (rad) within the peak yaw rate
    of goto steps (``DEFAULTS["goto.yaw_rate"]``, :data:`YAW_ACCEL`), and swings the vehicle
    round the tool (an arc of ``|dyaw|`` x the horizontal lever) within the transfer's peak
    ``speed`` and ``accel``, as the straight parts are bounded by ``_start_ee_path``."""
    lever = max(math.hypot(posture0[0], posture0[1]), math.hypot(posture1[0], posture1[1]))
    turn = minjerk_duration(dyaw, DEFAULTS["goto.yaw_rate"], YAW_ACCEL)
    return max(turn, minjerk_duration(dyaw * lever, speed, accel))


class _TurnBlend:
    """The ``transfer`` of an ``ee_path`` that turns the vehicle from ``yaw0`` to ``yaw1``.

    One min-jerk ``s(tau)`` over ``duration`` drives the tool straight from ``tp0`` to ``tp1``
    (NED), the yaw ``yaw0 + dyaw s`` (the short way) and the posture (tool relative to the
    vehicle, FRD) straight from ``posture0`` to ``posture1``; the vehicle is the tool minus
    ``R_z(yaw) posture``. The arm's posture in the body thus moves along a straight line while
    the vehicle swings round the tool (a :class:`_Blend` of the two vehicle end points would
    swing the tool through the joint-1 axis under the shoulder on a half turn). Ends exact:
    ``vp0``/``yaw0`` at ``tau <= 0``, ``vp1``/``yaw1`` once ``s`` reaches 1.

    Derivatives with ``psi' = dyaw s'``, ``p' = dp s'`` and ``J (x, y, z) = (-y, x, 0)``:
    ``d/dt R_z p = R_z (psi' J p + p')``,
    ``d2/dt2 R_z p = R_z (psi'' J p + 2 psi' J p' - psi'^2 (p_x, p_y, 0) + p'')``.
    """

    __slots__ = ("name", "duration", "frame", "vp0", "vp1", "yaw0", "yaw1", "dyaw", "tp0", "tp1", "pp0", "dp",
                 "normal")

    def __init__(self, name, duration, vp0, vp1, yaw0, yaw1, tp0, tp1, posture0, posture1):
        self.name, self.duration, self.frame, self.normal = name, duration, "ned", None
        self.vp0, self.vp1, self.tp0, self.tp1 = tuple(vp0), tuple(vp1), tuple(tp0), tuple(tp1)
        self.yaw0, self.yaw1 = yaw0, yaw1
        self.dyaw = _wrap(yaw1 - yaw0)
        self.pp0 = tuple(float(x) for x in posture0)
        self.dp = _sub(tuple(float(x) for x in posture1), self.pp0)

    def sample(self, tau: float):
        T = self.duration
        if T <= 0.0 or tau >= T:
            return self.vp1, _ZERO, _ZERO, self.yaw1, 0.0, self.tp1, _ZERO, _ZERO, None
        if tau <= 0.0:
            return self.vp0, _ZERO, _ZERO, self.yaw0, 0.0, self.tp0, _ZERO, _ZERO, None
        s, ds, dds = _smooth(tau / T)
        ds, dds = ds / T, dds / (T * T)
        b0, b1, dp = self.tp0, self.tp1, self.dp
        dt = _sub(b1, b0)
        tp = (b0[0] + dt[0] * s, b0[1] + dt[1] * s, b0[2] + dt[2] * s)
        tv = (dt[0] * ds, dt[1] * ds, dt[2] * ds)
        ta = (dt[0] * dds, dt[1] * dds, dt[2] * dds)
        yaw = _wrap(self.yaw0 + self.dyaw * s)
        w, dw = self.dyaw * ds, self.dyaw * dds  # yaw rate, yaw acceleration
        p = (self.pp0[0] + dp[0] * s, self.pp0[1] + dp[1] * s, self.pp0[2] + dp[2] * s)
        pv = (dp[0] * ds, dp[1] * ds, dp[2] * ds)
        pa = (dp[0] * dds, dp[1] * dds, dp[2] * dds)
        # body-frame (level) rates of the offset R_z(yaw) p, then rotated into NED
        ov = (-w * p[1] + pv[0], w * p[0] + pv[1], pv[2])
        oa = (-dw * p[1] - 2.0 * w * pv[1] - w * w * p[0] + pa[0],
              dw * p[0] + 2.0 * w * pv[0] - w * w * p[1] + pa[1],
              pa[2])
        off, off_v, off_a = _rz(yaw, p), _rz(yaw, ov), _rz(yaw, oa)
        return _sub(tp, off), _sub(tv, off_v), _sub(ta, off_a), yaw, w, tp, tv, ta, None
