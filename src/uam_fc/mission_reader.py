"""The ``mission:`` section of a mission file, read and validated into a :class:`MissionPlan`.

Every error is a :class:`uam_fc.config.ConfigError` naming the file, the step (index and
type) and the key. The rules applied (what may follow what, path coordinates, defaults) are
described in :mod:`uam_fc.mission`, which reads the file and hands this module its
``mission:`` section.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .config import Reader
from .mission_geometry import MIN_NORM, ArcSegment, LineSegment, Plane, Segment, plane_axes, read_only
from .mission_steps import (
    DEFAULTS,
    ON_ABORT,
    ON_TIMEOUT,
    STEP_TYPES,
    ArmMoveStep,
    EePathStep,
    GotoStep,
    HoldStep,
    LandStep,
    MissionPlan,
    TakeoffStep,
    TrackingErrorLimit,
)

__all__ = ["read_plan", "read_optional", "read_plane"]

_MIN_LENGTH = 1e-6  # m, lines shorter / arcs with a smaller radius are rejected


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


def read_plan(m: Reader, default_name: str, base_dir) -> MissionPlan:
    """The plan in the ``mission:`` section ``m``: ``default_name`` names it unless it has a
    ``name``; ``base_dir`` resolves a relative ``vehicle`` (None: the working directory)."""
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
    limit = TrackingErrorLimit(
        lim.float("position", DEFAULTS["tracking_error_limit.position"], gt=0.0),
        lim.float("ee", DEFAULTS["tracking_error_limit.ee"], gt=0.0),
    )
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
    if not float(np.linalg.norm(normal)) >= MIN_NORM:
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
    plane = Plane(read_only(point), n, u, v)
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
    max_stiffness = r.float("max_stiffness", DEFAULTS["ee_path.max_stiffness"], gt=0.0)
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
            seg = LineSegment(read_only(cursor), read_only(end))
            if seg.length < _MIN_LENGTH:
                g.fail(f"line has zero length (ends where it starts, at {(cursor + origin).tolist()})")
        else:
            center = _point_key(g, "center", "center_by", cursor, origin, start_uv is not None)
            angle = g.float("angle")
            if angle == 0.0:
                g.fail("must be non-zero (rad; positive turns from u towards v)", "angle")
            seg = ArcSegment(read_only(cursor), read_only(center), angle)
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
        max_stiffness=max_stiffness,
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
