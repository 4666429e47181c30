"""The loader: a mission file's ``world:`` section, with a plant overlay's keys replacing its
own, parsed once into the schema (:func:`load_world`, :func:`world_from_document`).

A bad key raises :class:`uam_fc.config.ConfigError` naming the file and the key path, e.g.
``config/missions/m.yaml: world.contact_planes[0].stiffness: must be > 0``. Conversions at
load: ``attitude_noise_deg`` to rad; the wind's air velocity (m/s) to a force on the vehicle
CoM with the linear drag :data:`WIND_DRAG`, and its gust correlation time to the frequency of
a sinusoidal gust; a contact plane without ``size`` is infinite and touches at any depth (its
``thickness`` is ignored).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from uam_fc.config import Reader, VehicleParams, load_vehicle, load_yaml
from uam_fc.mission import read_optional, read_plane

from .schema import ContactPlane, Disturbance, Payload, PlaneChange, VehicleErrors, Wind, World, _principal_moments_ok, _TRIANGLE
from .sensor_config import FORCE_FAULT_MODES, ODOMETRY_RATE_RANGE_HZ, ForceFault, SensorConfig, _SENSOR_DELAYS

__all__ = ["load_world", "world_from_document", "WIND_DRAG"]

# Linear drag of the vehicle in wind (N per m/s of air speed): the mission file gives the
# air velocity, the plant takes a force.
WIND_DRAG = 0.35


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

    def int(self, key: str, *args, **kw):
        return self.reader(key).int(key, *args, **kw)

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
    seed = w.int("seed", 0, ge=0)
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
    return World(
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
    mass_scale = er.float("mass_scale", 1.0, gt=0.0)
    inertia_scale = er.vector("inertia_scale", 3, (1.0, 1.0, 1.0), gt=0.0)
    com_offset = er.vector("com_offset_frd", 3, (0.0, 0.0, 0.0))
    arm_mass_scale = er.float("arm_mass_scale", 1.0, gt=0.0)
    arm_com_offset = ((0.0, 0.0, 0.0),) * 3
    if er.has("arm_com_offset"):
        value = er.raw("arm_com_offset")
        if not isinstance(value, list) or len(value) != 3:
            er.fail(f"must be a list of 3 vectors (one per link, m), got {value!r}", "arm_com_offset")
        arm_com_offset = tuple(
            tuple(Reader({f"arm_com_offset[{i}]": v}, er.source, er.path).vector(f"arm_com_offset[{i}]", 3).tolist())
            for i, v in enumerate(value))
    thrust_scale = (1.0,) * 4
    if er.has("thrust_scale"):
        value = er.raw("thrust_scale")
        one = Reader({"thrust_scale": value}, er.source, er.path)
        if isinstance(value, list):
            thrust_scale = tuple(one.vector("thrust_scale", 4, gt=0.0).tolist())
        else:
            thrust_scale = (one.float("thrust_scale", gt=0.0),) * 4
    motor_time_constant = read_optional(er, "motor_time_constant", "float", gt=0.0, le=1.0)
    servo_kp_scale = er.float("servo_kp_scale", 1.0, gt=0.0)
    er.done()
    return VehicleErrors(
        mass_scale=mass_scale, inertia_scale=tuple(inertia_scale.tolist()), com_offset_frd=com_offset,
        arm_mass_scale=arm_mass_scale, arm_com_offset=arm_com_offset, thrust_scale=thrust_scale,
        motor_time_constant=motor_time_constant, servo_kp_scale=servo_kp_scale,
    )


def _read_payload(pr: Reader) -> Payload:
    t_grasp = pr.float("t_grasp", 0.0, ge=0.0)
    t_release = read_optional(pr, "t_release", "float")
    if t_release is not None and not t_release > t_grasp:
        pr.fail(f"must be > t_grasp ({t_grasp}) or null, got {t_release}", "t_release")
    mass = pr.float("mass", gt=0.0)
    com = pr.vector("com", 3, (0.0, 0.0, 0.0))
    inertia = pr.vector("inertia", 3, (0.0, 0.0, 0.0), ge=0.0)
    if not _principal_moments_ok(*inertia.tolist()):
        pr.fail(f"{_TRIANGLE}, got {inertia.tolist()}", "inertia")
    pr.done()
    return Payload(mass=mass, t_grasp=t_grasp, t_release=t_release, com=com, inertia=inertia)


def _read_contact_plane(cr: Reader) -> ContactPlane:
    point, n, u, _v = read_plane(cr)
    sz = read_optional(cr, "size", "vector", 2, gt=0.0)
    size = None if sz is None else (float(sz[0]), float(sz[1]))
    stiffness = cr.float("stiffness", gt=0.0)
    damping = cr.float("damping", ge=0.0)
    friction = cr.float("friction", ge=0.0)
    thickness = cr.float("thickness", 0.1, gt=0.0)  # validated even where it does not apply
    changes = []
    for j, chr_ in enumerate(cr.sections("changes") if cr.has("changes") else []):
        t_s = chr_.float("t_s", ge=0.0)
        if j and not t_s > changes[-1].t_s:
            chr_.fail(f"must be > changes[{j - 1}].t_s ({changes[-1].t_s}): changes in increasing time", "t_s")
        ramp_s = chr_.float("ramp_s", 0.0, ge=0.0)
        k = read_optional(chr_, "stiffness", "float", gt=0.0)
        offset = read_optional(chr_, "offset", "float")
        if k is None and offset is None:
            chr_.fail("give stiffness and/or offset")
        chr_.done()
        changes.append(PlaneChange(t_s=t_s, ramp_s=ramp_s, stiffness=k, offset_m=offset))
    cr.done()
    return ContactPlane(point_ned=point, normal_ned=n, u_ned=u, size=size, stiffness=stiffness, damping=damping,
                        friction=friction, thickness=thickness if size is not None else math.inf,
                        changes=tuple(changes))


def _read_disturbance(dr: Reader) -> Disturbance:
    t_start = dr.float("t_start", ge=0.0)
    t_end = read_optional(dr, "t_end", "float")
    if t_end is not None and not t_end > t_start:
        dr.fail(f"must be > t_start ({t_start}) or null, got {t_end}", "t_end")
    if not (dr.has("force_ned") or dr.has("torque_ned")):
        dr.fail("give force_ned and/or torque_ned")
    d = Disturbance(
        t_start=t_start,
        t_end=t_end,
        force_ned=dr.vector("force_ned", 3, (0.0, 0.0, 0.0)),
        torque_ned=dr.vector("torque_ned", 3, (0.0, 0.0, 0.0)),
        at=dr.str("at", "end_effector", choices=("end_effector", "vehicle")),
    )
    dr.done()
    return d


def _read_sensors(sr: Reader) -> SensorConfig:
    """``world.sensors`` (every key optional; see :class:`SensorConfig` and ``docs/sensors.md``).

    ``preset`` (:data:`uam_sitl.sensor_presets.PRESETS`, default ``mocap``) gives each key's
    default; a key given in the file overrides it. File keys and their fields:
    ``odometry_rate_hz`` (or the older ``odometry_rate``, not both), ``gyro_rate`` (the IMU's),
    ``arm_rate`` (Hz); ``position_noise``, ``velocity_noise``, ``attitude_noise_deg`` (deg in
    the file, rad in the field), ``gyro_noise``, ``accel_noise``, ``joint_noise`` (joint
    angles), ``force_noise``, ``torque_noise``; the delay, dropout, bias and F/T keys under
    their field names; ``force_fault: {t_s, mode}`` (:class:`ForceFault`, optional)."""
    from ..sensor_presets import PRESET_NAMES, PRESETS

    d = SensorConfig()
    preset = sr.str("preset", "mocap", choices=PRESET_NAMES)
    p = PRESETS[preset]

    def num(key, default, **rng):
        return sr.float(key, p.get(key, default), **rng)

    if sr.has("odometry_rate") and sr.has("odometry_rate_hz"):
        sr.fail("give odometry_rate_hz or odometry_rate (the older name), not both", "odometry_rate")
    lo, hi = ODOMETRY_RATE_RANGE_HZ
    odo_key = "odometry_rate" if sr.has("odometry_rate") else "odometry_rate_hz"
    odometry_rate = sr.float(odo_key, p.get("odometry_rate_hz", d.odometry_rate_hz), ge=lo, le=hi)
    attitude_noise = (math.radians(num("attitude_noise_deg", None, ge=0.0))
                      if sr.has("attitude_noise_deg") or "attitude_noise_deg" in p else d.attitude_noise)
    kw = {}
    for key in _SENSOR_DELAYS + ("odometry_dropout_mean_s", "gyro_bias", "gyro_bias_walk", "accel_bias",
                                  "accel_bias_walk", "gyro_scale_error", "accel_scale_error", "force_bias",
                                  "force_drift", "torque_bias"):
        kw[key] = num(key, getattr(d, key), ge=0.0)
    kw["odometry_dropout_prob"] = num("odometry_dropout_prob", d.odometry_dropout_prob, ge=0.0, lt=1.0)
    if kw["odometry_dropout_prob"] > 0.0 and not kw["odometry_dropout_mean_s"] > 0.0:
        sr.fail("must be > 0 s when odometry_dropout_prob > 0", "odometry_dropout_mean_s")
    sensors = SensorConfig(
        odometry_rate_hz=odometry_rate,
        position_noise=num("position_noise", d.position_noise, ge=0.0),
        velocity_noise=num("velocity_noise", d.velocity_noise, ge=0.0),
        attitude_noise=attitude_noise,
        imu_rate_hz=num("gyro_rate", d.imu_rate_hz, gt=0.0),
        gyro_noise=num("gyro_noise", d.gyro_noise, ge=0.0),
        accel_noise=num("accel_noise", d.accel_noise, ge=0.0),
        arm_rate_hz=num("arm_rate", d.arm_rate_hz, gt=0.0),
        joint_angle_noise=num("joint_noise", d.joint_angle_noise, ge=0.0),
        force_noise=num("force_noise", d.force_noise, ge=0.0),
        torque_noise=num("torque_noise", d.torque_noise, ge=0.0),
        force_tool_load=sr.bool("force_tool_load", p.get("force_tool_load", d.force_tool_load)),
        force_torque=sr.bool("force_torque", p.get("force_torque", d.force_torque)),
        force_fault=_read_force_fault(sr),
        preset=preset,
        **kw,
    )
    sr.done()
    return sensors


def _read_force_fault(sr: Reader) -> ForceFault | None:
    """``world.sensors.force_fault`` (absent or null: None): ``t_s`` (s, >= 0) and ``mode``
    (:data:`FORCE_FAULT_MODES`)."""
    value = sr.raw("force_fault", None)
    if value is None:
        return None
    fr = Reader(value, sr.source, sr.key_path("force_fault"))
    t_s = fr.float("t_s", ge=0.0)
    mode = fr.str("mode", choices=FORCE_FAULT_MODES)
    fr.done()
    return ForceFault(t_s=t_s, mode=mode)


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
