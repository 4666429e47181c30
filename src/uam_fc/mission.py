"""Mission files: YAML loaded once into frozen dataclasses, validated at load.

A mission file has two top-level sections (format reference: ``config/missions/README.md``):

* ``mission:`` what the flight controller is told: a name, optionally the vehicle file, whether
  the vehicle starts on the ground, and an ordered list of steps (``takeoff``, ``goto``,
  ``hold``, ``arm_move``, ``ee_path``, ``land``). The reference generator that turns the plan
  into setpoints over time is :mod:`uam_fc.trajectory`.
* ``world:`` what the world does to the vehicle: random seed, initial state, contact planes,
  disturbance wrenches, sensor rates and noise, wind. Only the plant reads it
  (``uam_sitl.world``); this loader skips it, so no controller code can see its values.

``load_mission(path) -> MissionFile(mission, source)``. Every error raises
:class:`uam_fc.config.ConfigError` whose message names the file, the step (index and type)
and the key, e.g.
``config/missions/m.yaml: mission.steps[3] (ee_path).segments[1].arc.angle: must be non-zero``.

Decisions (documented in the README as well):

* Plane normals (``ee_path.plane.normal``, ``world.contact_planes[i].normal``) may be given
  with any non-zero length and are normalized; a norm below 1e-6 is rejected.
* In-plane axes are deterministic: ``u`` = NED north projected onto the plane (NED east if the
  normal is within ~5.7 deg of north, i.e. ``|n_north| > 0.995``), or the projection of an
  explicit ``u_axis``; ``v = u x n``. For a horizontal surface facing up (``n = [0, 0, -1]``)
  ``(u, v) = (north, east)``; positive arc angles turn from ``u`` towards ``v`` (clockwise
  seen from the tool side, like a positive NED yaw on a floor).
* ``mission.start: ground`` (default) requires the first step to be ``takeoff``; after a
  ``land`` only a ``takeoff`` may follow; ``takeoff`` while airborne is rejected.
* Path coordinates: with an explicit ``start: [u, v]`` segment ends/centres may be absolute
  (``to``, ``center``: plane coordinates, origin at ``plane.point``) or relative (``by``,
  ``center_by``: offsets from the segment's start point). Without ``start`` the path begins
  at the end effector's position when the step starts (projected onto the plane), so only
  relative coordinates are allowed; the path's shape is thus always known at load and zero
  length lines / zero radius arcs are rejected here.
* No task is skipped in silence: a ``tolerance`` wait (takeoff, goto, land) or an ``ee_path``
  settle that times out is a ``timeout`` failure of the run
  (:class:`uam_fc.trajectory.SequencerFailure`) unless the step says ``on_timeout: continue``
  (then a warning only); an approach that finds no surface is always one (``contact_not_found``).
* Not checked here: whether the arm can reach a target or a plane, which needs the vehicle.
  Body-fixed ``arm_move`` targets are checked against the vehicle's arm once both are loaded
  (:func:`uam_fc.mission_check.check_mission_arm`); world-fixed ones are the controller's job.

All quantities are SI (m, s, rad, N), world NED, body FRD. Vectors are read-only numpy arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Union

import numpy as np

from .config import ConfigError, Reader, load_yaml

__all__ = [
    "ConfigError",
    "Plane",
    "LineSegment",
    "ArcSegment",
    "TakeoffStep",
    "GotoStep",
    "HoldStep",
    "ArmMoveStep",
    "EePathStep",
    "LandStep",
    "Step",
    "STEP_TYPES",
    "MissionPlan",
    "MissionFile",
    "load_mission",
    "mission_from_dict",
    "plane_axes",
    "read_optional",
    "read_plane",
    "DEFAULTS",
    "ON_ABORT",
    "ON_TIMEOUT",
]

# Defaults of optional keys (also listed in config/missions/README.md).
DEFAULTS = {
    "takeoff.speed": 0.5,  # m/s, peak vertical speed of the min-jerk profile
    "goto.speed": 0.5,  # m/s, peak speed
    "land.speed": 0.3,  # m/s, peak speed
    "vehicle.accel": 1.0,  # m/s^2, peak acceleration of takeoff/goto/land profiles
    "goto.yaw_rate": 0.5,  # rad/s, peak yaw rate
    "tracking_error_limit.position": 0.15,  # m, vehicle position error while flying
    "tracking_error_limit.ee": 0.03,  # m, tool error against a world-fixed reference outside pressing
    "settle.timeout": 10.0,  # s, wait for `tolerance` at most this long
    "settle.on_timeout": "fail",  # a tolerance wait or ee_path settle that times out fails the run, or "continue"
    "arm_move.speed": 0.1,  # m/s, peak tool speed
    "arm_move.accel": 0.5,  # m/s^2, peak tool acceleration
    "ee_path.approach_speed": 0.02,  # m/s
    "ee_path.standoff": 0.03,  # m above the commanded plane where the approach starts
    "ee_path.search_depth": 0.05,  # m below the commanded plane where the approach gives up
    "ee_path.accel": 0.25,  # m/s^2, peak tangential acceleration of path/approach ramps
    "ee_path.force_ramp": 1.0,  # s, force 0 -> force after contact (and back before lifting)
    "ee_path.settle": 0.5,  # s, pressing still before the path starts
    "ee_path.transfer_speed": 0.1,  # m/s, peak tool speed to the pre-contact point and retract
    "ee_path.release_tolerance": 0.01,  # m, vehicle within this of its reference before the tool leaves
    "ee_path.release_timeout": 3.0,  # s, wait for release_tolerance at most this long
    "ee_path.on_abort": "continue",  # what the mission does after the contact guard aborts the path
    "ee_path.friction": 0.3,  # Coulomb friction the planner assumes for the yaw-authority check
}

ON_ABORT = ("continue", "hold", "land")  # ee_path.on_abort choices
ON_TIMEOUT = ("fail", "continue")  # on_timeout choices (takeoff, goto, land, ee_path)

# Numerical thresholds of the validation.
_MIN_NORM = 1e-6  # normals / axes shorter than this are rejected (zero normal)
_MIN_LENGTH = 1e-6  # m, lines shorter / arcs with a smaller radius are rejected


# ----------------------------------------------------------------------------------
# Geometry helpers
# ----------------------------------------------------------------------------------
def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _cross(a, b) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def plane_axes(normal, u_hint=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit normal and deterministic in-plane axes ``(n, u, v)`` of a plane.

    ``normal`` (3,) any non-zero length (normalized here). ``u`` is ``u_hint`` (default NED
    north; NED east when ``|n_north| > 0.995``) projected onto the plane and normalized;
    ``v = u x n``, so ``(u, v, -n)`` is right-handed: for ``n = [0, 0, -1]`` (facing up)
    ``u`` = north, ``v`` = east. Raises ``ValueError`` on a zero normal or a hint parallel to it.
    """
    n = np.asarray(normal, dtype=float)
    norm = float(np.linalg.norm(n))
    if not norm >= _MIN_NORM:
        raise ValueError(f"normal must be non-zero, got {n.tolist()}")
    n = n / norm
    if u_hint is None:
        u_hint = (1.0, 0.0, 0.0) if abs(n[0]) <= 0.995 else (0.0, 1.0, 0.0)
    h = np.asarray(u_hint, dtype=float)
    hn = float(np.linalg.norm(h))
    if not hn >= _MIN_NORM:
        raise ValueError(f"u_axis must be non-zero, got {h.tolist()}")
    h = h / hn
    u = h - float(h @ n) * n
    un = float(np.linalg.norm(u))
    if un < 1e-3:
        raise ValueError(f"u_axis {h.tolist()} is (nearly) parallel to the normal {n.tolist()}")
    u = u / un + 0.0  # + 0.0 turns -0.0 into 0.0 (cosmetic, for printing)
    v = np.array(_cross(u, n)) + 0.0
    return _frozen(n + 0.0), _frozen(u), _frozen(v)


@dataclass(frozen=True, slots=True)
class Plane:
    """A plane: ``point_ned`` (m) on it, unit ``normal_ned`` out of the surface towards the
    tool, in-plane unit axes ``u_ned``, ``v_ned`` (see :func:`plane_axes`).

    Plane coordinates ``(u, v, w)``: ``p_ned = point + u*u_ned + v*v_ned + w*normal_ned``;
    ``w > 0`` is above the surface (tool side).
    """

    point_ned: np.ndarray
    normal_ned: np.ndarray
    u_ned: np.ndarray
    v_ned: np.ndarray

    def to_ned(self, u: float, v: float, w: float = 0.0) -> np.ndarray:
        """NED point (3,) of plane coordinates ``(u, v, w)``, m."""
        return self.point_ned + u * self.u_ned + v * self.v_ned + w * self.normal_ned

    def coords(self, p_ned) -> np.ndarray:
        """Plane coordinates ``(u, v, w)`` (3,) of a NED point, m."""
        d = np.asarray(p_ned, dtype=float) - self.point_ned
        return np.array((d @ self.u_ned, d @ self.v_ned, d @ self.normal_ned))


@dataclass(frozen=True, slots=True)
class LineSegment:
    """Straight line in plane coordinates, relative to the path's start point (m)."""

    start_uv: np.ndarray  # (2,)
    end_uv: np.ndarray  # (2,)

    @property
    def length(self) -> float:
        return math.hypot(self.end_uv[0] - self.start_uv[0], self.end_uv[1] - self.start_uv[1])


@dataclass(frozen=True, slots=True)
class ArcSegment:
    """Circular arc in plane coordinates relative to the path's start point (m).

    Starts at ``start_uv``, turns about ``center_uv`` by ``angle`` (rad, non-zero; positive
    from ``u`` towards ``v``; |angle| may exceed 2 pi).
    """

    start_uv: np.ndarray  # (2,)
    center_uv: np.ndarray  # (2,)
    angle: float

    @property
    def radius(self) -> float:
        return math.hypot(self.start_uv[0] - self.center_uv[0], self.start_uv[1] - self.center_uv[1])

    @property
    def start_angle(self) -> float:
        """Polar angle of the start point about the centre, rad (from ``u`` towards ``v``)."""
        return math.atan2(self.start_uv[1] - self.center_uv[1], self.start_uv[0] - self.center_uv[0])

    @property
    def length(self) -> float:
        return self.radius * abs(self.angle)

    @property
    def end_uv(self) -> np.ndarray:
        phi = self.start_angle + self.angle
        r = self.radius
        return _frozen((self.center_uv[0] + r * math.cos(phi), self.center_uv[1] + r * math.sin(phi)))


Segment = Union[LineSegment, ArcSegment]


# ----------------------------------------------------------------------------------
# Steps
# ----------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class TakeoffStep:
    """Climb ``altitude`` (m, > 0) above the position the vehicle is at (NED z decreases by it),
    keeping north, east and yaw. Min-jerk profile: ``duration`` (s) if given, else from the peak
    ``speed`` (m/s) and peak ``accel`` (m/s^2). ``tolerance`` (m) or None, ``timeout``,
    ``on_timeout``: see GotoStep."""

    type: ClassVar[str] = "takeoff"
    altitude: float
    speed: float | None
    duration: float | None
    accel: float
    tolerance: float | None
    timeout: float
    on_timeout: str = DEFAULTS["settle.on_timeout"]


@dataclass(frozen=True, slots=True)
class GotoStep:
    """Fly the vehicle CoM to ``position_ned`` (m) and ``yaw`` (rad; None keeps the current one)
    along a straight min-jerk profile: ``duration`` (s) if given, else the longest of the
    durations that keep the peak speed <= ``speed`` (m/s), the peak acceleration <= ``accel``
    (m/s^2) and the peak yaw rate <= ``yaw_rate`` (rad/s).

    ``tolerance`` (m) None: the step ends when the profile ends (time-based, the default).
    Otherwise the final setpoint is held until the vehicle is within ``tolerance`` of it, for
    at most ``timeout`` s; then the mission continues with a warning and, unless
    ``on_timeout`` is ``continue`` (default ``fail``), a ``timeout`` failure
    (:class:`uam_fc.trajectory.SequencerFailure`): a target not reached is never silent."""

    type: ClassVar[str] = "goto"
    position_ned: np.ndarray
    yaw: float | None
    speed: float | None
    duration: float | None
    accel: float
    yaw_rate: float
    tolerance: float | None
    timeout: float
    on_timeout: str = DEFAULTS["settle.on_timeout"]


@dataclass(frozen=True, slots=True)
class HoldStep:
    """Hold every reference (vehicle, arm, force) for ``duration`` s (>= 0)."""

    type: ClassVar[str] = "hold"
    duration: float


@dataclass(frozen=True, slots=True)
class ArmMoveStep:
    """Move the tool point to ``target_frd`` (m, FRD relative to the vehicle CoM: the target
    moves with the vehicle) or ``target_ned`` (m, absolute: the arm holds it in the world);
    exactly one is set. The vehicle holds its reference. Straight min-jerk profile in the
    target's frame: ``duration`` (s) if given, else from peak ``speed`` (m/s) and ``accel``."""

    type: ClassVar[str] = "arm_move"
    target_frd: np.ndarray | None
    target_ned: np.ndarray | None
    speed: float | None
    duration: float | None
    accel: float


@dataclass(frozen=True, slots=True)
class EePathStep:
    """Trace a chain of lines and arcs on ``plane`` with the end effector while pressing on it.

    Phases (see :mod:`uam_fc.trajectory`): transfer to ``standoff`` (m) above the start point,
    approach along -normal at ``approach_speed`` (m/s) until contact is reported (giving up
    ``search_depth`` m below the commanded plane), ramp the normal force to ``force`` (N, >= 0)
    over ``force_ramp`` s, press still for ``settle`` s, follow ``segments`` at ``speed`` (m/s,
    ramps with peak tangential acceleration ``accel`` m/s^2; the reference stops smoothly at
    each corner), ramp the force back to 0, retract by ``retract`` m (and at least to
    ``standoff`` above the commanded plane) along the normal. ``transfer_speed`` (m/s) is the
    peak tool speed of transfer and retract. Then the tool holds still at the retract point
    (phase ``settle``) until the vehicle is within ``release_tolerance`` (m) of its reference
    (at most ``release_timeout`` s, then a warning and, unless ``on_timeout`` is ``continue``,
    a ``timeout`` failure as for GotoStep): a vehicle that sank when the contact let
    go (an estimate that lags the release) would otherwise lower the tool, now body-fixed for
    the next step, back onto the surface. ``start_uv`` (2,) plane coordinates of the path
    start, or None: where the tool is when the step starts (projected onto the plane).
    ``posture_frd`` (3,) the tool position relative to the vehicle CoM (FRD) the vehicle keeps
    during the step (the vehicle reference is the tool reference minus it), or None: the arm
    target when the step starts. Segment coordinates are relative to the path start.

    ``yaw`` (rad) the vehicle heading during the step, or None: chosen by
    :func:`uam_fc.contact_plan.task_heading` (the normal force in the arm's plane); the
    transfer turns the vehicle to it. ``on_abort`` (``continue``, ``hold`` or ``land``): what
    the mission does after the contact guard aborts this path. ``friction`` (>= 0) the Coulomb
    coefficient the planner assumes for the yaw-authority check
    (:func:`uam_fc.mission_check.check_contact_yaw`); the controller never reads the world's.
    """

    type: ClassVar[str] = "ee_path"
    plane: Plane
    start_uv: np.ndarray | None
    segments: tuple[Segment, ...]
    speed: float
    force: float
    approach_speed: float
    standoff: float
    search_depth: float
    accel: float
    force_ramp: float
    settle: float
    retract: float
    transfer_speed: float
    posture_frd: np.ndarray | None
    release_tolerance: float = DEFAULTS["ee_path.release_tolerance"]
    release_timeout: float = DEFAULTS["ee_path.release_timeout"]
    yaw: float | None = None
    on_abort: str = DEFAULTS["ee_path.on_abort"]
    friction: float = DEFAULTS["ee_path.friction"]
    on_timeout: str = DEFAULTS["settle.on_timeout"]

    @property
    def length(self) -> float:
        """Total path length, m."""
        return float(sum(s.length for s in self.segments))


@dataclass(frozen=True, slots=True)
class LandStep:
    """Descend vertically to ``ground_z`` (NED z of the ground, m) or, when None, to the z the
    last takeoff started from. Min-jerk like TakeoffStep; ``tolerance``/``timeout``/``on_timeout``
    as GotoStep."""

    type: ClassVar[str] = "land"
    speed: float | None
    duration: float | None
    accel: float
    ground_z: float | None
    tolerance: float | None
    timeout: float
    on_timeout: str = DEFAULTS["settle.on_timeout"]


Step = Union[TakeoffStep, GotoStep, HoldStep, ArmMoveStep, EePathStep, LandStep]
STEP_TYPES = ("takeoff", "goto", "hold", "arm_move", "ee_path", "land")


@dataclass(frozen=True, slots=True)
class TrackingErrorLimit:
    """``mission.tracking_error_limit``: how far from its references a run may be before it
    fails (``tracking_error``; judged on the plant's truth by the SITL metrics, not by the
    controller): ``position_m`` for the vehicle while flying, ``ee_m`` for the tool's
    world-fixed reference outside pressing."""

    position_m: float = DEFAULTS["tracking_error_limit.position"]
    ee_m: float = DEFAULTS["tracking_error_limit.ee"]


@dataclass(frozen=True, slots=True)
class MissionPlan:
    """What the controller is told. ``start`` is ``"ground"`` or ``"air"``; ``vehicle_path``
    the resolved vehicle file or None (use the default); ``tracking_error_limit`` what the
    evaluation calls a tracking failure."""

    name: str
    description: str
    start: str
    vehicle_path: Path | None
    steps: tuple[Step, ...]
    tracking_error_limit: TrackingErrorLimit = TrackingErrorLimit()


@dataclass(frozen=True, slots=True)
class MissionFile:
    """A loaded mission file; ``source`` names it (the path as given)."""

    mission: MissionPlan
    source: str = "<dict>"


# ----------------------------------------------------------------------------------
# Loading
# ----------------------------------------------------------------------------------
def load_mission(path: str | Path) -> MissionFile:
    """Load and validate a mission file; ``mission.vehicle`` is resolved relative to it."""
    path = Path(path)
    return mission_from_dict(load_yaml(path), str(path), base_dir=path.parent)


def mission_from_dict(data: Any, source: str = "<dict>", base_dir: str | Path | None = None) -> MissionFile:
    """Validate a parsed mission document. ``source`` names it in error messages; ``base_dir``
    resolves a relative ``mission.vehicle`` (default: the working directory)."""
    top = Reader(data, source)
    plan = _read_plan(top.section("mission"), Path(source).stem if source != "<dict>" else "mission", base_dir)
    top.raw("world", None)  # the plant's (uam_sitl.world), never the controller's
    top.done()
    return MissionFile(plan, source)


def _timing(r: Reader, speed_default: float, accel_default: float):
    """``duration`` xor ``speed`` (speed defaulted when neither is given), and ``accel``."""
    if r.has("duration") and r.has("speed"):
        r.fail("give either duration or speed, not both", "duration")
    if r.has("duration"):
        duration, speed = r.float("duration", gt=0.0), None
    else:
        duration, speed = None, r.float("speed", speed_default, gt=0.0)
    accel = r.float("accel", accel_default, gt=0.0)
    return speed, duration, accel


def _settle(r: Reader):
    """``tolerance`` (None: time-based), ``timeout`` and ``on_timeout`` of a vehicle step."""
    tolerance = read_optional(r, "tolerance", "float", gt=0.0)
    timeout = r.float("timeout", DEFAULTS["settle.timeout"], ge=0.0)
    return tolerance, timeout, r.str("on_timeout", DEFAULTS["settle.on_timeout"], choices=ON_TIMEOUT)


def read_optional(r: Reader, key: str, kind: str, *args, **limits):
    """Key that may be absent or null (both give None), else validated by ``Reader.<kind>``."""
    value = r.raw(key, None)
    if value is None:
        return None
    return getattr(Reader({key: value}, r.source, r.path), kind)(key, *args, **limits)


def _optional_float(r: Reader, key: str, **limits):
    return read_optional(r, key, "float", **limits)


def _read_plan(m: Reader, default_name: str, base_dir) -> MissionPlan:
    name = m.str("name", default_name)
    description = m.str("description", "")
    start = m.str("start", "ground", choices=("ground", "air"))
    vehicle_path = None
    if m.has("vehicle"):
        rel = m.str("vehicle")
        vehicle_path = Path(rel)
        if not vehicle_path.is_absolute():
            vehicle_path = Path(base_dir if base_dir is not None else ".") / vehicle_path
        vehicle_path = vehicle_path.resolve()
        if not vehicle_path.is_file():
            m.fail(f"vehicle file not found: {vehicle_path}", "vehicle")
    raw_steps = m.raw("steps")
    if not isinstance(raw_steps, list):
        m.fail(f"must be a list, got {type(raw_steps).__name__}", "steps")
    if not raw_steps:
        m.fail("must have at least one step", "steps")
    steps = []
    airborne = start == "air"
    last_takeoff = False  # has a takeoff happened (so land knows the ground)
    for i, raw in enumerate(raw_steps):
        base = m.key_path("steps") + f"[{i}]"
        kind = Reader(raw, m.source, base).str("type", choices=STEP_TYPES)
        r = Reader({k: v for k, v in raw.items() if k != "type"}, m.source, f"{base} ({kind})")
        if kind == "takeoff":
            if airborne:
                r.fail("the vehicle is already airborne here; takeoff only from the ground")
        elif not airborne:
            where = "after a land step" if i > 0 else "at the start (mission.start: ground)"
            r.fail(f"the vehicle is on the ground {where}: this step must be takeoff")
        step = _STEP_READERS[kind](r)
        if kind == "land" and step.ground_z is None and not last_takeoff:
            r.fail("no takeoff precedes this land step (mission.start: air): give ground_z")
        r.done()
        steps.append(step)
        if kind == "takeoff":
            airborne, last_takeoff = True, True
        elif kind == "land":
            airborne = False
    lim = m.section("tracking_error_limit", {})
    limit = TrackingErrorLimit(lim.float("position", DEFAULTS["tracking_error_limit.position"], gt=0.0),
                               lim.float("ee", DEFAULTS["tracking_error_limit.ee"], gt=0.0))
    lim.done()
    m.done()
    return MissionPlan(name, description, start, vehicle_path, tuple(steps), limit)


def _read_takeoff(r: Reader) -> TakeoffStep:
    altitude = r.float("altitude", gt=0.0)
    speed, duration, accel = _timing(r, DEFAULTS["takeoff.speed"], DEFAULTS["vehicle.accel"])
    return TakeoffStep(altitude, speed, duration, accel, *_settle(r))


def _read_goto(r: Reader) -> GotoStep:
    position = r.vector("position", 3)
    yaw = _optional_float(r, "yaw")
    speed, duration, accel = _timing(r, DEFAULTS["goto.speed"], DEFAULTS["vehicle.accel"])
    yaw_rate = r.float("yaw_rate", DEFAULTS["goto.yaw_rate"], gt=0.0)
    return GotoStep(position, yaw, speed, duration, accel, yaw_rate, *_settle(r))


def _read_hold(r: Reader) -> HoldStep:
    return HoldStep(r.float("duration", ge=0.0))


def _read_arm_move(r: Reader) -> ArmMoveStep:
    if r.has("target_frd") == r.has("target_ned"):
        r.fail("give exactly one of target_frd (relative to the vehicle) or target_ned (absolute)")
    target_frd = r.vector("target_frd", 3) if r.has("target_frd") else None
    target_ned = r.vector("target_ned", 3) if r.has("target_ned") else None
    speed, duration, accel = _timing(r, DEFAULTS["arm_move.speed"], DEFAULTS["arm_move.accel"])
    return ArmMoveStep(target_frd, target_ned, speed, duration, accel)


def _read_land(r: Reader) -> LandStep:
    speed, duration, accel = _timing(r, DEFAULTS["land.speed"], DEFAULTS["vehicle.accel"])
    ground_z = _optional_float(r, "ground_z")
    return LandStep(speed, duration, accel, ground_z, *_settle(r))


def read_plane(r: Reader, key: str = "plane", u_key: str = "u_axis"):
    """A plane's ``point`` (m, NED) and its axes ``(n, u, v)`` (:func:`plane_axes`) from the
    keys ``point``, ``normal`` and the optional ``u_key`` of ``r``."""
    point = r.vector("point", 3)
    normal = r.vector("normal", 3)
    if not float(np.linalg.norm(normal)) >= _MIN_NORM:
        r.fail(f"must be a non-zero vector (it is normalized), got {normal.tolist()}", "normal")
    u_hint = r.vector(u_key, 3) if r.has(u_key) else None
    try:
        n, u, v = plane_axes(normal, u_hint)
    except ValueError as exc:
        r.fail(str(exc), u_key)
    return point, n, u, v


def _read_uv(r: Reader, key: str) -> np.ndarray:
    return r.vector(key, 2)


def _read_ee_path(r: Reader) -> EePathStep:
    pr = r.section("plane")
    point, n, u, v = read_plane(pr)
    pr.done()
    plane = Plane(_frozen(point), n, u, v)
    start_uv = _read_uv(r, "start") if r.has("start") else None
    speed = r.float("speed", gt=0.0)
    force = r.float("force", ge=0.0)
    approach_speed = r.float("approach_speed", DEFAULTS["ee_path.approach_speed"], gt=0.0)
    standoff = r.float("standoff", DEFAULTS["ee_path.standoff"], ge=0.0)
    search_depth = r.float("search_depth", DEFAULTS["ee_path.search_depth"], gt=0.0)
    accel = r.float("accel", DEFAULTS["ee_path.accel"], gt=0.0)
    force_ramp = r.float("force_ramp", DEFAULTS["ee_path.force_ramp"], ge=0.0)
    settle = r.float("settle", DEFAULTS["ee_path.settle"], ge=0.0)
    retract = r.float("retract", standoff, ge=0.0)
    transfer_speed = r.float("transfer_speed", DEFAULTS["ee_path.transfer_speed"], gt=0.0)
    posture_frd = r.vector("posture_frd", 3) if r.has("posture_frd") else None
    release_tolerance = r.float("release_tolerance", DEFAULTS["ee_path.release_tolerance"], gt=0.0)
    release_timeout = r.float("release_timeout", DEFAULTS["ee_path.release_timeout"], ge=0.0)
    yaw = _optional_float(r, "yaw")
    on_abort = r.str("on_abort", DEFAULTS["ee_path.on_abort"], choices=ON_ABORT)
    friction = r.float("friction", DEFAULTS["ee_path.friction"], ge=0.0)
    on_timeout = r.str("on_timeout", DEFAULTS["settle.on_timeout"], choices=ON_TIMEOUT)

    segs = r.sections("segments")
    if not segs:
        r.fail("must have at least one segment", "segments")
    origin = start_uv if start_uv is not None else np.zeros(2)
    cursor = np.zeros(2)  # relative to the path start
    segments: list[Segment] = []
    for sr in segs:
        kinds = [k for k in ("line", "arc") if sr.has(k)]
        if len(kinds) != 1:
            sr.fail("must have exactly one key: line or arc")
        kind = kinds[0]
        g = sr.section(kind)
        sr.done()
        if kind == "line":
            end = _point_key(g, "to", "by", cursor, origin, start_uv is not None)
            seg = LineSegment(_frozen(cursor), _frozen(end))
            if seg.length < _MIN_LENGTH:
                g.fail(f"line has zero length (ends where it starts, at {(cursor + origin).tolist()})")
        else:
            center = _point_key(g, "center", "center_by", cursor, origin, start_uv is not None)
            angle = g.float("angle")
            if angle == 0.0:
                g.fail("must be non-zero (rad; positive turns from u towards v)", "angle")
            seg = ArcSegment(_frozen(cursor), _frozen(center), angle)
            if seg.radius < _MIN_LENGTH:
                g.fail(f"arc has zero radius (centre at its start point {(cursor + origin).tolist()})")
        g.done()
        segments.append(seg)
        cursor = np.array(seg.end_uv, dtype=float)
    return EePathStep(
        plane=plane,
        start_uv=start_uv,
        segments=tuple(segments),
        speed=speed,
        force=force,
        approach_speed=approach_speed,
        standoff=standoff,
        search_depth=search_depth,
        accel=accel,
        force_ramp=force_ramp,
        settle=settle,
        retract=retract,
        transfer_speed=transfer_speed,
        posture_frd=posture_frd,
        release_tolerance=release_tolerance,
        release_timeout=release_timeout,
        yaw=yaw,
        on_abort=on_abort,
        friction=friction,
        on_timeout=on_timeout,
    )


def _point_key(g: Reader, abs_key: str, rel_key: str, cursor, origin, has_start: bool) -> np.ndarray:
    """A 2-D point given absolutely (plane coordinates) or relative to the segment start;
    returned relative to the path start."""
    if g.has(abs_key) == g.has(rel_key):
        g.fail(f"give exactly one of {abs_key} (plane coordinates) or {rel_key} (relative to the segment start)")
    if g.has(abs_key):
        if not has_start:
            g.fail(f"absolute coordinates need an explicit start: [u, v] in the step; use {rel_key}", abs_key)
        return np.asarray(_read_uv(g, abs_key)) - origin
    return cursor + np.asarray(_read_uv(g, rel_key))


_STEP_READERS = {
    "takeoff": _read_takeoff,
    "goto": _read_goto,
    "hold": _read_hold,
    "arm_move": _read_arm_move,
    "ee_path": _read_ee_path,
    "land": _read_land,
}
