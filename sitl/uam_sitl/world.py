"""The world: one schema for a mission file's ``world:`` section, read by the plant only.

What the world does to the vehicle - initial state, contact planes, disturbance wrenches,
ground, wind, sensor rates and noise - as frozen dataclasses that validate themselves
(:class:`WorldError` on a bad value), and the loader that parses a mission file's ``world:``
section into them once (:func:`load_world`, :func:`world_from_document`; a bad key raises
:class:`uam_fc.config.ConfigError` naming the file and the key path, e.g.
``config/missions/m.yaml: world.contact_planes[0].stiffness: must be > 0``). The format is
documented in ``config/missions/README.md``.

The flight controller never reads this: ``uam_fc.mission`` skips ``world:``. The plant's
world is the truth and the controller's configuration its belief (DESIGN.md, Evaluation).

Conversions at load: ``attitude_noise_deg`` to rad; the wind's air velocity (m/s) to a force
on the vehicle CoM with the linear drag :data:`WIND_DRAG`, and its gust correlation time to
the frequency of a sinusoidal gust (:class:`Wind`); a contact plane without ``size`` is
infinite and touches at any depth (its ``thickness`` is ignored).

Frames and units: NED world, FRD body at the vehicle CoM, SI units, angles in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uam_fc.config import Reader, load_yaml
from uam_fc.mission import read_optional, read_plane

__all__ = [
    "WorldError",
    "ContactPlane",
    "Disturbance",
    "Wind",
    "Ground",
    "SensorConfig",
    "World",
    "WIND_DRAG",
    "load_world",
    "world_from_document",
]

# Linear drag of the vehicle in wind (N per m/s of air speed): the mission file gives the
# air velocity, the plant takes a force.
WIND_DRAG = 0.35


class WorldError(ValueError):
    """An invalid world value (a dataclass built with a bad field)."""


def finite_vec3(value: Any, name: str) -> np.ndarray:
    """``value`` as a read-only float (3,) array; :class:`WorldError` naming ``name`` if it
    is not 3 finite numbers."""
    a = np.array(value, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise WorldError(f"{name}: must be 3 finite numbers, got {value!r}")
    a.setflags(write=False)
    return a


def _nonneg(value: Any, name: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise WorldError(f"{name}: must be a finite number, got {value!r}")
    if value < 0.0 or (positive and value == 0.0):
        raise WorldError(f"{name}: must be {'>' if positive else '>='} 0, got {value}")
    return float(value)


# ----------------------------------------------------------------------------------
# Schema
# ----------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class ContactPlane:
    """A rigid plane the tool point can press on, modelled as a spring-damper.

    ``point_ned`` (m): any point of the surface. ``normal_ned``: normal pointing out of the
    surface toward the tool (normalised here). ``stiffness`` (N/m) and ``damping`` (N s/m)
    of the normal force; ``friction``: Coulomb coefficient; ``viscous_friction`` (N s/m);
    ``slip_velocity`` (m/s): below it Coulomb friction fades linearly (regularisation).
    ``size`` (m, full side lengths along the in-plane axes ``u_ned``, ``v_ned``, centred on
    ``point_ned``) or None for an infinite plane; the tool is in contact only for
    penetration depths in (0, ``thickness``] (m), so a table top does not catch a tool
    coming from below or beside it.
    """

    point_ned: np.ndarray
    normal_ned: np.ndarray
    stiffness: float = 2000.0
    damping: float = 20.0
    friction: float = 0.3
    viscous_friction: float = 0.0
    slip_velocity: float = 0.02
    size: tuple[float, float] | None = None
    thickness: float = math.inf
    u_ned: np.ndarray | None = None
    v_ned: np.ndarray | None = None

    def __post_init__(self):
        object.__setattr__(self, "point_ned", finite_vec3(self.point_ned, "contact_plane.point_ned"))
        n = np.array(self.normal_ned, dtype=float).reshape(-1)
        norm = float(np.linalg.norm(n)) if n.shape == (3,) else 0.0
        if not (norm > 0.0 and math.isfinite(norm)):
            raise WorldError(f"contact_plane.normal_ned: must be a non-zero 3-vector, got {self.normal_ned!r}")
        object.__setattr__(self, "normal_ned", finite_vec3(n / norm, "contact_plane.normal_ned"))
        object.__setattr__(self, "stiffness", _nonneg(self.stiffness, "contact_plane.stiffness", positive=True))
        object.__setattr__(self, "damping", _nonneg(self.damping, "contact_plane.damping"))
        object.__setattr__(self, "friction", _nonneg(self.friction, "contact_plane.friction"))
        object.__setattr__(self, "viscous_friction", _nonneg(self.viscous_friction, "contact_plane.viscous_friction"))
        object.__setattr__(self, "slip_velocity", _nonneg(self.slip_velocity, "contact_plane.slip_velocity", positive=True))
        if not (self.thickness > 0.0):
            raise WorldError(f"contact_plane.thickness: must be > 0, got {self.thickness!r}")
        if self.size is not None:
            if len(self.size) != 2 or not all(math.isfinite(float(v)) and float(v) > 0.0 for v in self.size):
                raise WorldError(f"contact_plane.size: must be two positive lengths, got {self.size!r}")
            n = self.normal_ned
            u = np.array((1.0, 0.0, 0.0)) if self.u_ned is None else np.asarray(self.u_ned, dtype=float)
            u = u - float(u @ n) * n
            if float(np.linalg.norm(u)) < 1e-6:
                u = np.array((0.0, 1.0, 0.0)) - n[1] * n
            u = u / float(np.linalg.norm(u))
            v = np.array((u[1] * n[2] - u[2] * n[1], u[2] * n[0] - u[0] * n[2], u[0] * n[1] - u[1] * n[0]))
            object.__setattr__(self, "u_ned", u)
            object.__setattr__(self, "v_ned", v)
            object.__setattr__(self, "size", (float(self.size[0]), float(self.size[1])))


@dataclass(frozen=True, slots=True)
class Disturbance:
    """A wrench the environment applies over ``[t_start, t_end)`` (s, simulated time;
    ``t_end=None``: until the end): ``force_ned`` N, ``torque_ned`` N m, NED, at ``at`` =
    ``"end_effector"`` (the tool point) or ``"vehicle"`` (the vehicle CoM, torque about it)."""

    t_start: float
    t_end: float | None = None
    force_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    torque_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    at: str = "end_effector"

    def __post_init__(self):
        if self.at not in ("end_effector", "vehicle"):
            raise WorldError(f"disturbance.at: must be end_effector or vehicle, got {self.at!r}")
        object.__setattr__(self, "t_start", _nonneg(self.t_start, "disturbance.t_start"))
        if self.t_end is not None:
            t_end = _nonneg(self.t_end, "disturbance.t_end")
            if t_end <= self.t_start:
                raise WorldError(f"disturbance.t_end: must be > t_start ({self.t_start}), got {t_end}")
            object.__setattr__(self, "t_end", t_end)
        object.__setattr__(self, "force_ned", finite_vec3(self.force_ned, "disturbance.force_ned"))
        object.__setattr__(self, "torque_ned", finite_vec3(self.torque_ned, "disturbance.torque_ned"))

    def active(self, t_s: float) -> bool:
        return self.t_start <= t_s and (self.t_end is None or t_s < self.t_end)


@dataclass(frozen=True, slots=True)
class Wind:
    """Force on the vehicle CoM (NED, N): ``force_ned + gust_ned sin(2 pi gust_frequency_hz t)``."""

    force_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    gust_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    gust_frequency_hz: float = 0.2

    def __post_init__(self):
        object.__setattr__(self, "force_ned", finite_vec3(self.force_ned, "wind.force_ned"))
        object.__setattr__(self, "gust_ned", finite_vec3(self.gust_ned, "wind.gust_ned"))
        object.__setattr__(self, "gust_frequency_hz", _nonneg(self.gust_frequency_hz, "wind.gust_frequency_hz"))

    def force(self, t_s: float) -> tuple[float, float, float]:
        s = math.sin(2.0 * math.pi * self.gust_frequency_hz * t_s)
        f, g = self.force_ned, self.gust_ned
        return (float(f[0] + g[0] * s), float(f[1] + g[1] * s), float(f[2] + g[2] * s))


@dataclass(frozen=True, slots=True)
class Ground:
    """Horizontal ground at ``z_ned`` (m, NED) touched by the vehicle's feet.

    ``feet_frd`` ((n, 3) m, relative to the vehicle CoM; ``None``: the rotor hubs at FRD
    z = 0, so the CoM rests at about ``z_ned``). Per foot: ``stiffness`` N/m, ``damping``
    N s/m, Coulomb ``friction`` regularised below ``slip_velocity`` m/s.
    """

    z_ned: float = 0.0
    feet_frd: np.ndarray | None = None
    stiffness: float = 2.0e4
    damping: float = 150.0
    friction: float = 0.8
    slip_velocity: float = 0.02

    def __post_init__(self):
        if isinstance(self.z_ned, bool) or not isinstance(self.z_ned, (int, float)) or not math.isfinite(self.z_ned):
            raise WorldError(f"ground.z_ned: must be a finite number, got {self.z_ned!r}")
        object.__setattr__(self, "z_ned", float(self.z_ned))
        if self.feet_frd is not None:
            feet = np.array(self.feet_frd, dtype=float)
            if feet.ndim != 2 or feet.shape[1] != 3 or feet.shape[0] < 1 or not np.all(np.isfinite(feet)):
                raise WorldError(f"ground.feet_frd: must be a list of 3-vectors, got {self.feet_frd!r}")
            feet.setflags(write=False)
            object.__setattr__(self, "feet_frd", feet)
        object.__setattr__(self, "stiffness", _nonneg(self.stiffness, "ground.stiffness", positive=True))
        object.__setattr__(self, "damping", _nonneg(self.damping, "ground.damping"))
        object.__setattr__(self, "friction", _nonneg(self.friction, "ground.friction"))
        object.__setattr__(self, "slip_velocity", _nonneg(self.slip_velocity, "ground.slip_velocity", positive=True))


@dataclass(frozen=True, slots=True)
class SensorConfig:
    """Rates (Hz) and noise standard deviations (SI) of the simulated sensors.

    A rate is realised as the nearest integer divisor of the plant rate (250 Hz at 1 kHz:
    every 4th step). Noise 0 gives the exact truth.
    """

    odometry_rate_hz: float = 250.0
    imu_rate_hz: float = 500.0
    arm_rate_hz: float = 100.0
    position_noise: float = 1.0e-3  # m
    velocity_noise: float = 5.0e-3  # m/s
    attitude_noise: float = math.radians(0.1)  # rad, per axis of the small rotation
    gyro_noise: float = 0.005  # rad/s (gyro and odometry body rates)
    accel_noise: float = 0.05  # m/s^2
    joint_angle_noise: float = 1.0e-3  # rad
    joint_rate_noise: float = 1.0e-2  # rad/s
    force_noise: float = 0.05  # N, wrist force sensor

    def __post_init__(self):
        for name in ("odometry_rate_hz", "imu_rate_hz", "arm_rate_hz"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise WorldError(f"sensors.{name}: must be > 0 Hz, got {v!r}")
        for name in (
            "position_noise", "velocity_noise", "attitude_noise", "gyro_noise", "accel_noise",
            "joint_angle_noise", "joint_rate_noise", "force_noise",
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise WorldError(f"sensors.{name}: must be >= 0, got {v!r}")


@dataclass(frozen=True, slots=True)
class World:
    """Everything the world does to the vehicle; only the plant reads it.

    ``seed``: sensor noise seed. ``contact_planes``, ``disturbances``: see
    :class:`ContactPlane`, :class:`Disturbance`. ``sensors``: :class:`SensorConfig`.
    ``wind``: :class:`Wind` or ``None``. ``ground``: :class:`Ground` or ``None`` (free
    space). Initial state: vehicle CoM at ``initial_p_ned`` (m), level with heading
    ``initial_yaw`` (rad), at rest, joint angles ``initial_q_arm`` (rad).
    """

    contact_planes: tuple[ContactPlane, ...] = ()
    disturbances: tuple[Disturbance, ...] = ()
    sensors: SensorConfig = field(default_factory=SensorConfig)
    wind: Wind | None = None
    ground: Ground | None = field(default_factory=Ground)
    initial_p_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    initial_yaw: float = 0.0
    initial_q_arm: np.ndarray = field(default_factory=lambda: np.zeros(3))
    seed: int = 0

    def __post_init__(self):
        planes = tuple(self.contact_planes)
        for k, p in enumerate(planes):
            if not isinstance(p, ContactPlane):
                raise WorldError(f"world.contact_planes[{k}]: must be a ContactPlane, got {type(p).__name__}")
        dists = tuple(self.disturbances)
        for k, d in enumerate(dists):
            if not isinstance(d, Disturbance):
                raise WorldError(f"world.disturbances[{k}]: must be a Disturbance, got {type(d).__name__}")
        if not isinstance(self.sensors, SensorConfig):
            raise WorldError(f"world.sensors: must be a SensorConfig, got {type(self.sensors).__name__}")
        if self.wind is not None and not isinstance(self.wind, Wind):
            raise WorldError(f"world.wind: must be a Wind or None, got {type(self.wind).__name__}")
        if self.ground is not None and not isinstance(self.ground, Ground):
            raise WorldError(f"world.ground: must be a Ground or None, got {type(self.ground).__name__}")
        object.__setattr__(self, "contact_planes", planes)
        object.__setattr__(self, "disturbances", dists)
        object.__setattr__(self, "initial_p_ned", finite_vec3(self.initial_p_ned, "world.initial_p_ned"))
        object.__setattr__(self, "initial_q_arm", finite_vec3(self.initial_q_arm, "world.initial_q_arm"))
        if not isinstance(self.initial_yaw, (int, float)) or not math.isfinite(self.initial_yaw):
            raise WorldError(f"world.initial_yaw: must be a finite number, got {self.initial_yaw!r}")
        object.__setattr__(self, "initial_yaw", float(self.initial_yaw))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise WorldError(f"world.seed: must be an integer >= 0, got {self.seed!r}")


# ----------------------------------------------------------------------------------
# Loading
# ----------------------------------------------------------------------------------
def load_world(path: str | Path) -> World:
    """The ``world:`` section of the mission file at ``path`` (absent: the default world)."""
    path = Path(path)
    return world_from_document(load_yaml(path), str(path))


def world_from_document(data: Any, source: str = "<dict>") -> World:
    """Validate the ``world:`` section of a parsed mission document (its other sections are
    the mission loader's). ``source`` names the document in error messages."""
    w = Reader(data, source).section("world", {})
    seed = w.int("seed", 0, ge=0)
    ir = w.section("initial", {})
    initial_p_ned = ir.vector("p_ned", 3, (0.0, 0.0, 0.0))
    initial_yaw = ir.float("yaw", 0.0)
    initial_q_arm = ir.vector("q_arm", 3, (0.0, 0.0, 0.0))
    ir.done()
    planes = [_read_contact_plane(cr) for cr in (w.sections("contact_planes") if w.has("contact_planes") else [])]
    disturbances = [_read_disturbance(dr) for dr in (w.sections("disturbances") if w.has("disturbances") else [])]
    sensors = _read_sensors(w.section("sensors", {}))
    wind = _read_wind(w.section("wind", {}))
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
    )


def _read_contact_plane(cr: Reader) -> ContactPlane:
    point, n, u, _v = read_plane(cr)
    sz = read_optional(cr, "size", "vector", 2, gt=0.0)
    size = None if sz is None else (float(sz[0]), float(sz[1]))
    stiffness = cr.float("stiffness", gt=0.0)
    damping = cr.float("damping", ge=0.0)
    friction = cr.float("friction", ge=0.0)
    thickness = cr.float("thickness", 0.1, gt=0.0)  # validated even where it does not apply
    cr.done()
    return ContactPlane(point_ned=point, normal_ned=n, u_ned=u, size=size, stiffness=stiffness, damping=damping,
                        friction=friction, thickness=thickness if size is not None else math.inf)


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
    """File keys (defaults: :class:`SensorConfig`'s): ``odometry_rate``, ``gyro_rate`` (the
    IMU's), ``arm_rate`` (Hz); ``position_noise``, ``velocity_noise``, ``attitude_noise_deg``,
    ``gyro_noise``, ``accel_noise``, ``joint_noise`` (joint angles), ``force_noise``."""
    d = SensorConfig()
    # keyword arguments are evaluated in order: the keys are read as listed
    sensors = SensorConfig(
        odometry_rate_hz=sr.float("odometry_rate", d.odometry_rate_hz, gt=0.0),
        position_noise=sr.float("position_noise", d.position_noise, ge=0.0),
        velocity_noise=sr.float("velocity_noise", d.velocity_noise, ge=0.0),
        attitude_noise=(math.radians(sr.float("attitude_noise_deg", ge=0.0)) if sr.has("attitude_noise_deg")
                        else d.attitude_noise),
        imu_rate_hz=sr.float("gyro_rate", d.imu_rate_hz, gt=0.0),
        gyro_noise=sr.float("gyro_noise", d.gyro_noise, ge=0.0),
        accel_noise=sr.float("accel_noise", d.accel_noise, ge=0.0),
        arm_rate_hz=sr.float("arm_rate", d.arm_rate_hz, gt=0.0),
        joint_angle_noise=sr.float("joint_noise", d.joint_angle_noise, ge=0.0),
        force_noise=sr.float("force_noise", d.force_noise, ge=0.0),
    )
    sr.done()
    return sensors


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
