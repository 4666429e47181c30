"""The loader: a mission file's ``world:`` section, with a plant overlay's keys replacing its
own, parsed once into the schema (:func:`load_world`, :func:`world_from_document`).

The loader reads the file: its structure (mappings, lists, unknown keys), each value's type
(a number, finite; true or false; a string; a list of n numbers), the keys that only the
file has (a vehicle file, the wind's air velocity and gusts) and the unit conversions. The
rules of the values themselves (bounds, choices, rules between keys) are the schema's: a
dataclass that rejects a value raises a :class:`~.checks.WorldError` naming its field, and
the loader reports it as a :class:`uam_fc.config.ConfigError` naming the file and the key
path, e.g. ``config/missions/m.yaml: world.contact_planes[0].stiffness: must be > 0.0, got
0.0`` (:func:`_built`). The sensor keys come from their table (:mod:`.sensor_table`).

Conversions at load: ``attitude_noise_deg`` to rad; the wind's air velocity (m/s) to a force
on the vehicle CoM with the linear drag :data:`WIND_DRAG`, and its gust correlation time to
the frequency of a sinusoidal gust; a contact plane without ``size`` is infinite and touches
at any depth (its ``thickness`` is checked and ignored).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from uam_fc.config import Reader, VehicleParams, load_vehicle, load_yaml
from uam_fc.mission import read_optional, read_plane

from ..sensor_presets import PRESETS
from .checks import WorldError
from .schema import ContactPlane, Disturbance, Payload, PlaneChange, VehicleErrors, Wind, World, check_thickness
from .sensor_config import ForceFault, SensorConfig
from .sensor_table import SENSOR_TABLE

__all__ = ["load_world", "world_from_document", "WIND_DRAG"]

# Linear drag of the vehicle in wind (N per m/s of air speed): the mission file gives the
# air velocity, the plant takes a force.
WIND_DRAG = 0.35
#: the schema's field names that are not the file's keys
_PLANE_KEYS = {"point_ned": "point", "normal_ned": "normal"}
_CHANGE_KEYS = {"offset_m": "offset"}


def _built(reader: Reader, make: Callable[[], Any], keys: dict | None = None, file_values: dict | None = None):
    """``make()``, a dataclass built from values ``reader`` has read; a rule of the schema it
    breaks is a :class:`~uam_fc.config.ConfigError` at the file's key. ``keys``: field (or
    element) to key, where they differ; ``file_values``: field to the value as the file gives
    it, where the loader converted its unit (the message quotes the file's)."""
    try:
        return make()
    except WorldError as exc:
        if exc.rule is None:
            raise
        broken = exc
    field = broken.field
    key = field if keys is None else keys.get(field, field)
    if file_values is not None and field in file_values:
        reader.fail(broken.reason(file_values[field]), key)
    reader.fail(broken.reason(), key)


def load_world(path: str | Path | None, plant_path: str | Path | None = None) -> World:
    """The ``world:`` section of the mission file at ``path`` (absent, or ``path=None``: the
    default world), with the plant overlay at ``plant_path`` (if given) replacing its keys.

    The overlay is a YAML file with one top-level mapping ``world:``; each of its keys
    replaces the mission's key of the same name whole (``sensors:`` replaces all sensor
    settings; keys it does not give stay the mission's). Errors name the file a key came
    from. ``world.vehicle`` is resolved relative to that file and loaded here.
    """
    data, source = ({}, "<none>") if path is None else (load_yaml(path), str(path))
    overlay = None if plant_path is None else (load_yaml(plant_path), str(plant_path))
    return world_from_document(data, source, overlay=overlay)


class _WorldReader:
    """The ``world:`` mapping of a mission document with an overlay's keys replacing its
    own (top level only): each read goes to the :class:`Reader` of the file that gives the
    key, so an error names that file."""

    def __init__(self, mission: Reader, overlay: Reader | None, overlay_keys=()):
        self.mission, self.overlay = mission, overlay
        for key in overlay_keys:
            mission.raw(key, None)  # replaced whole: the overlay's value is the one read

    def reader(self, key: str) -> Reader:
        if self.overlay is not None and self.overlay.has(key):
            return self.overlay
        return self.mission

    def has(self, key: str) -> bool:
        return self.reader(key).has(key)

    def section(self, key: str, *args) -> Reader:
        return self.reader(key).section(key, *args)

    def sections(self, key: str) -> list:
        return self.reader(key).sections(key) if self.has(key) else []

    def done(self) -> None:
        self.mission.done()
        if self.overlay is not None:
            self.overlay.done()


def world_from_document(data: Any, source: str = "<dict>", overlay: tuple[Any, str] | None = None) -> World:
    """Validate the ``world:`` section of a parsed mission document (its other sections are
    the mission loader's). ``source`` names the document in error messages. ``overlay``:
    ``(document, source)`` of a plant overlay (see :func:`load_world`). A relative
    ``world.vehicle`` is resolved against the directory of the ``source`` that gives it."""
    mission = Reader(data, source).section("world", {})
    over, over_keys = None, ()
    if overlay is not None:
        odata, osource = overlay
        otop = Reader(odata, osource)
        has_world = otop.has("world")
        raw = otop.raw("world", None)
        otop.done()  # a key beside world: (a mission:, a world key one level too high) first
        if not has_world:
            otop.fail("missing key", "world")
        over = Reader(raw, osource, "world")
        over_keys = tuple(raw)
    w = _WorldReader(mission, over, over_keys)
    seed_reader = w.reader("seed")  # the file that gives the seed: the one World's rule names
    seed = seed_reader.int("seed", 0)
    ir = w.section("initial", {})
    initial_p_ned = ir.vector("p_ned", 3, (0.0, 0.0, 0.0))
    initial_yaw = ir.float("yaw", 0.0)
    initial_q_arm = ir.vector("q_arm", 3, (0.0, 0.0, 0.0))
    ir.done()
    planes = [_read_contact_plane(cr) for cr in w.sections("contact_planes")]
    disturbances = [_read_disturbance(dr) for dr in w.sections("disturbances")]
    sensors = _read_sensors(w.section("sensors", {}))
    wind = _read_wind(w.section("wind", {}))
    vehicle = _read_vehicle(w.reader("vehicle")) if w.has("vehicle") else None
    vehicle_errors = _read_vehicle_errors(w.section("vehicle_errors", {}))
    payloads = [_read_payload(pr) for pr in w.sections("payloads")]
    w.done()
    # World's own fields from the file have their type already: the seed's bound is the rule left
    return _built(
        seed_reader,
        lambda: World(
            contact_planes=tuple(planes),
            disturbances=tuple(disturbances),
            sensors=sensors,
            wind=wind,
            initial_p_ned=initial_p_ned,
            initial_yaw=initial_yaw,
            initial_q_arm=initial_q_arm,
            seed=seed,
            vehicle=vehicle,
            vehicle_errors=vehicle_errors,
            payloads=tuple(payloads),
        ),
    )


def _read_vehicle(w: Reader) -> VehicleParams:
    """``world.vehicle``: a vehicle file, relative to the file ``w`` reads, loaded now."""
    path = Path(w.str("vehicle"))
    if not path.is_absolute():
        path = Path(w.source).parent / path
    path = path.resolve()
    if not path.is_file():
        w.fail(f"vehicle file not found: {path}", "vehicle")
    return load_vehicle(path)


def _read_vehicle_errors(er: Reader) -> VehicleErrors:
    """``world.vehicle_errors`` (every key optional; see :class:`VehicleErrors`)."""
    mass_scale = er.float("mass_scale", 1.0)
    inertia_scale = er.vector("inertia_scale", 3, (1.0, 1.0, 1.0))
    com_offset = er.vector("com_offset_frd", 3, (0.0, 0.0, 0.0))
    arm_mass_scale = er.float("arm_mass_scale", 1.0)
    arm_com_offset = ((0.0, 0.0, 0.0),) * 3
    if er.has("arm_com_offset"):
        value = er.raw("arm_com_offset")
        if not isinstance(value, list) or len(value) != 3:
            er.fail(f"must be a list of 3 vectors (one per link, m), got {value!r}", "arm_com_offset")
        arm_com_offset = tuple(
            tuple(Reader({f"arm_com_offset[{i}]": v}, er.source, er.path).vector(f"arm_com_offset[{i}]", 3).tolist())
            for i, v in enumerate(value)
        )
    thrust_scale = (1.0,) * 4
    keys = None
    if er.has("thrust_scale"):
        value = er.raw("thrust_scale")
        one = Reader({"thrust_scale": value}, er.source, er.path)
        if isinstance(value, list):
            thrust_scale = tuple(one.vector("thrust_scale", 4).tolist())
        else:
            thrust_scale = (one.float("thrust_scale"),) * 4
            keys = {f"thrust_scale[{i}]": "thrust_scale" for i in range(4)}  # one number for the four
    # > 0 is the schema's rule; at most 1 s a file's (a lag the servo loop still follows)
    motor_time_constant = read_optional(er, "motor_time_constant", "float", le=1.0)
    servo_kp_scale = er.float("servo_kp_scale", 1.0)
    errors = _built(
        er,
        lambda: VehicleErrors(
            mass_scale=mass_scale,
            inertia_scale=tuple(inertia_scale.tolist()),
            com_offset_frd=com_offset,
            arm_mass_scale=arm_mass_scale,
            arm_com_offset=arm_com_offset,
            thrust_scale=thrust_scale,
            motor_time_constant=motor_time_constant,
            servo_kp_scale=servo_kp_scale,
        ),
        keys,
    )
    er.done()
    return errors


def _read_payload(pr: Reader) -> Payload:
    t_grasp = pr.float("t_grasp", 0.0)
    t_release = read_optional(pr, "t_release", "float")
    mass = pr.float("mass")
    com = pr.vector("com", 3, (0.0, 0.0, 0.0))
    inertia = pr.vector("inertia", 3, (0.0, 0.0, 0.0))
    payload = _built(pr, lambda: Payload(mass=mass, t_grasp=t_grasp, t_release=t_release, com=com, inertia=inertia))
    pr.done()
    return payload


def _read_contact_plane(cr: Reader) -> ContactPlane:
    point, n, u, _v = read_plane(cr)
    sz = read_optional(cr, "size", "vector", 2)
    size = None if sz is None else (float(sz[0]), float(sz[1]))
    stiffness = cr.float("stiffness")
    damping = cr.float("damping")
    friction = cr.float("friction")
    thickness = cr.float("thickness", 0.1)
    if size is None:  # the plane is infinite and ignores it: checked here all the same
        _built(cr, lambda: check_thickness(thickness))
    changes = []
    for chr_ in cr.sections("changes") if cr.has("changes") else []:
        t_s = chr_.float("t_s")
        ramp_s = chr_.float("ramp_s", 0.0)
        k = read_optional(chr_, "stiffness", "float")
        offset = read_optional(chr_, "offset", "float")
        changes.append(
            _built(chr_, partial(PlaneChange, t_s=t_s, ramp_s=ramp_s, stiffness=k, offset_m=offset), _CHANGE_KEYS)
        )
        chr_.done()
    plane = _built(
        cr,
        lambda: ContactPlane(
            point_ned=point,
            normal_ned=n,
            u_ned=u,
            size=size,
            stiffness=stiffness,
            damping=damping,
            friction=friction,
            thickness=thickness if size is not None else math.inf,
            changes=tuple(changes),
        ),
        _PLANE_KEYS,
    )
    cr.done()
    return plane


def _read_disturbance(dr: Reader) -> Disturbance:
    t_start = dr.float("t_start")
    t_end = read_optional(dr, "t_end", "float")
    if not (dr.has("force_ned") or dr.has("torque_ned")):
        dr.fail("give force_ned and/or torque_ned")
    force_ned = dr.vector("force_ned", 3, (0.0, 0.0, 0.0))
    torque_ned = dr.vector("torque_ned", 3, (0.0, 0.0, 0.0))
    at = dr.str("at", "end_effector")
    d = _built(dr, lambda: Disturbance(t_start=t_start, t_end=t_end, force_ned=force_ned, torque_ned=torque_ned, at=at))
    dr.done()
    return d


def _read_sensors(sr: Reader) -> SensorConfig:
    """``world.sensors`` (every key optional; the keys are :data:`~.sensor_table.SENSOR_TABLE`,
    see ``docs/sensors.md``).

    ``preset`` (:data:`uam_sitl.sensor_presets.PRESETS`, default ``mocap``) gives each key's
    default; a key given in the file overrides it; a key neither gives keeps the
    :class:`SensorConfig` default. A key with an older name (``odometry_rate``) is read under
    either, not both. A key in degrees is converted to the field's radians (a default of the
    dataclass is its field's own, not converted). ``force_fault: {t_s, mode}``
    (:class:`ForceFault`, optional)."""
    d = SensorConfig()
    preset = sr.str("preset", "mocap")
    p = PRESETS.get(preset, {})  # an unknown name is SensorConfig's to reject
    values, keys, file_values = {"preset": preset}, {}, {}
    for k in SENSOR_TABLE:
        if k.kind not in ("number", "flag"):
            continue
        key = k.key
        if k.alias is not None and sr.has(k.alias):
            if sr.has(k.key):
                sr.fail(f"give {k.key} or {k.alias} (the older name), not both", k.alias)
            key = k.alias
        keys[k.field] = key
        if k.kind == "flag":
            values[k.field] = sr.bool(key, p.get(k.key, getattr(d, k.field)))
        elif k.deg and not (sr.has(key) or k.key in p):
            values[k.field] = getattr(d, k.field)
        else:
            value = sr.float(key, p.get(k.key, getattr(d, k.field)))
            values[k.field], file_values[k.field] = k.to_field(value), value
    force_fault = _read_force_fault(sr)
    sensors = _built(sr, lambda: SensorConfig(force_fault=force_fault, **values), keys, file_values)
    sr.done()
    return sensors


def _read_force_fault(sr: Reader) -> ForceFault | None:
    """``world.sensors.force_fault`` (absent or null: None): ``t_s`` (s) and ``mode``
    (:class:`ForceFault`)."""
    value = sr.raw("force_fault", None)
    if value is None:
        return None
    fr = Reader(value, sr.source, sr.key_path("force_fault"))
    t_s = fr.float("t_s")
    mode = fr.str("mode")
    fault = _built(fr, lambda: ForceFault(t_s=t_s, mode=mode))
    fr.done()
    return fault


def _read_wind(wr: Reader) -> Wind | None:
    """The file's air velocity ``mean_ned`` (m/s) with gusts of standard deviation
    ``gust_std`` (m/s) and correlation time ``gust_time_constant`` (s) as the plant's force:
    drag :data:`WIND_DRAG` times the air velocity, the gust a sinusoid along NED north of
    amplitude ``sqrt(2) gust_std`` (the same standard deviation) at ``1 / (2 pi tau)`` Hz.
    ``None`` when there is no wind."""
    mean_ned = wr.vector("mean_ned", 3, (0.0, 0.0, 0.0))
    gust_std = wr.float("gust_std", 0.0, ge=0.0)
    gust_time_constant = wr.float("gust_time_constant", 1.0, gt=0.0)
    wr.done()
    if not (np.any(mean_ned != 0.0) or gust_std > 0.0):
        return None
    gust = np.array((gust_std * math.sqrt(2.0), 0.0, 0.0)) * WIND_DRAG
    freq = 1.0 / (2.0 * math.pi * gust_time_constant)
    return Wind(force_ned=np.asarray(mean_ned) * WIND_DRAG, gust_ned=gust, gust_frequency_hz=freq)
