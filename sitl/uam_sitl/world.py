"""The world: one schema for a mission file's ``world:`` section, read by the plant only.

What the world does to the vehicle - initial state, contact planes, disturbance wrenches,
ground, wind, sensor rates and noise, and the vehicle the plant really flies (another vehicle
file, named model errors, payloads the controller is not told about) - as frozen dataclasses
that validate themselves
(:class:`WorldError` on a bad value), and the loader that parses a mission file's ``world:``
section into them once (:func:`load_world`, :func:`world_from_document`; a bad key raises
:class:`uam_fc.config.ConfigError` naming the file and the key path, e.g.
``config/missions/m.yaml: world.contact_planes[0].stiffness: must be > 0``). The format is
documented in ``config/missions/README.md``. A plant overlay (``load_world(mission,
plant_path)``, e.g. ``config/plants/model_errors.yaml``) replaces the mission's ``world:`` keys
one by one, at the top level of ``world:``.

The flight controller never reads this: ``uam_fc.mission`` skips ``world:``. The plant's
world is the truth and the controller's configuration its belief (docs/architecture.md).

Conversions at load: ``attitude_noise_deg`` to rad; the wind's air velocity (m/s) to a force
on the vehicle CoM with the linear drag :data:`WIND_DRAG`, and its gust correlation time to
the frequency of a sinusoidal gust (:class:`Wind`); a contact plane without ``size`` is
infinite and touches at any depth (its ``thickness`` is ignored).

Faults the world injects, as pure functions of simulated time (deterministic, resumable):
a contact plane's ``changes`` (:class:`PlaneChange`: its stiffness and its position along
its normal change in flight, ramped linearly) and the wrist force sensor's ``force_fault``
(:class:`ForceFault`: NaN, frozen or zero from a time on).

Frames and units: NED world, FRD body at the vehicle CoM, SI units, angles in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uam_fc.config import Reader, VehicleParams, load_vehicle, load_yaml
from uam_fc.mission import read_optional, read_plane

__all__ = [
    "WorldError",
    "PlaneChange",
    "ContactPlane",
    "Disturbance",
    "Wind",
    "Ground",
    "ForceFault",
    "FORCE_FAULT_MODES",
    "SensorConfig",
    "VehicleErrors",
    "Payload",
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
class PlaneChange:
    """A change of a contact plane in flight (``world.contact_planes[i].changes[j]``).

    From ``t_s`` (s, simulated time, >= 0) over ``ramp_s`` (s, >= 0; 0: a step) the plane's
    ``stiffness`` (N/m, > 0) goes linearly from its value at ``t_s`` to this one, and its
    ``offset_m`` (m) - the plane's displacement along its own ``normal_ned`` from its
    original position: positive out of the surface towards the tool (the tool penetrates
    deeper), negative the surface recedes - likewise. ``None``: this change leaves that
    value alone (an earlier change's ramp of it goes on). See :meth:`ContactPlane.state_at`.
    """

    t_s: float
    ramp_s: float = 0.0
    stiffness: float | None = None
    offset_m: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "t_s", _nonneg(self.t_s, "contact_plane.changes.t_s"))
        object.__setattr__(self, "ramp_s", _nonneg(self.ramp_s, "contact_plane.changes.ramp_s"))
        if self.stiffness is None and self.offset_m is None:
            raise WorldError("contact_plane.changes: give stiffness and/or offset")
        if self.stiffness is not None:
            object.__setattr__(self, "stiffness",
                               _nonneg(self.stiffness, "contact_plane.changes.stiffness", positive=True))
        if self.offset_m is not None:
            o = self.offset_m
            if isinstance(o, bool) or not isinstance(o, (int, float)) or not math.isfinite(o):
                raise WorldError(f"contact_plane.changes.offset_m: must be a finite number, got {o!r}")
            object.__setattr__(self, "offset_m", float(o))


def ramp_schedule(base: float, entries: tuple, t_s: float) -> tuple[float, float]:
    """``(value, rate)`` at ``t_s`` (s) of a quantity that starts at ``base`` and is changed by
    ``entries``, ``(t_i, ramp_i, target_i)`` in increasing ``t_i``: from ``t_i`` it goes
    linearly over ``ramp_i`` from its value at ``t_i`` to ``target_i`` (``ramp_i = 0``: at
    once). A change that starts while an earlier one still ramps takes over from the value
    reached. ``rate``: the time derivative (per s) there, 0 outside ramps. Pure: a function
    of time only."""
    v = base
    rate = 0.0
    n = len(entries)
    for i in range(n):
        t0, ramp, target = entries[i]
        if t_s < t0:
            break
        # the end of this entry's influence: the next entry's start, if it has started
        t1 = entries[i + 1][0] if i + 1 < n and entries[i + 1][0] <= t_s else t_s
        if ramp <= 0.0 or t1 - t0 >= ramp:
            v, rate = target, 0.0
        else:
            rate = (target - v) / ramp
            v += rate * (t1 - t0)
    return v, rate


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

    ``changes``: :class:`PlaneChange` entries in increasing ``t_s`` (default none): the
    plane's stiffness and its offset along ``normal_ned`` as functions of time
    (:meth:`state_at`); ``point_ned`` and ``stiffness`` are the values before the first.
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
    changes: tuple[PlaneChange, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "point_ned", finite_vec3(self.point_ned, "contact_plane.point_ned"))
        changes = tuple(self.changes)
        for j, c in enumerate(changes):
            if not isinstance(c, PlaneChange):
                raise WorldError(f"contact_plane.changes[{j}]: must be a PlaneChange, got {type(c).__name__}")
            if j and not c.t_s > changes[j - 1].t_s:
                raise WorldError(f"contact_plane.changes[{j}].t_s: must be > changes[{j - 1}].t_s "
                                 f"({changes[j - 1].t_s}), got {c.t_s}")
        object.__setattr__(self, "changes", changes)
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

    def schedules(self) -> tuple[tuple, tuple]:
        """``(stiffness entries, offset entries)`` of :func:`ramp_schedule`: ``(t_s, ramp_s,
        target)`` of the changes that give each value (the environment keeps them as floats)."""
        k = tuple((c.t_s, c.ramp_s, c.stiffness) for c in self.changes if c.stiffness is not None)
        o = tuple((c.t_s, c.ramp_s, c.offset_m) for c in self.changes if c.offset_m is not None)
        return k, o

    def state_at(self, t_s: float) -> tuple[float, float, float]:
        """``(stiffness N/m, offset m, offset rate m/s)`` at time ``t_s`` (s) after the changes;
        the offset is the surface's displacement along ``normal_ned`` from ``point_ned``."""
        k, o = self.schedules()
        offset, rate = ramp_schedule(0.0, o, t_s)
        return ramp_schedule(self.stiffness, k, t_s)[0], offset, rate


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


#: ``ForceFault.mode`` values: what the dead wrist force sensor reads.
FORCE_FAULT_MODES = ("nan", "freeze", "zero")


@dataclass(frozen=True, slots=True)
class ForceFault:
    """The wrist force sensor dies at ``t_s`` (s, simulated time, >= 0): every arm-state
    sample at or after ``t_s`` reads, for ``f_tip_frd``, ``"nan"`` (three NaN), ``"freeze"``
    (the last reading before ``t_s``, noise included; zeros if there was none) or ``"zero"``
    (exactly 0, noise-free). Joint angles and rates are unaffected."""

    t_s: float
    mode: str

    def __post_init__(self):
        object.__setattr__(self, "t_s", _nonneg(self.t_s, "sensors.force_fault.t_s"))
        if self.mode not in FORCE_FAULT_MODES:
            raise WorldError(f"sensors.force_fault.mode: must be one of {', '.join(FORCE_FAULT_MODES)}, "
                             f"got {self.mode!r}")


@dataclass(frozen=True, slots=True)
class SensorConfig:
    """Rates, delays, noise, biases and faults of the simulated sensors (``world.sensors``).

    The defaults are today's motion-capture-grade sensors (preset ``mocap``): no delay, no
    bias, no dropout, a wrist sensor that reads the environment's force only.

    Rates (Hz): ``odometry_rate_hz`` in [20, 250], at any rate (a sample at the first plant
    step at or after each multiple of its period: the mean rate is exact, single intervals
    are whole plant steps); ``imu_rate_hz`` and ``arm_rate_hz`` as the nearest integer
    divisor of the plant rate (250 Hz at 1 kHz: every 4th step).

    White noise (standard deviations, SI): ``position_noise`` (m), ``velocity_noise`` (m/s),
    ``attitude_noise`` (rad, per axis of a small body-frame rotation), ``gyro_noise`` (rad/s,
    gyro and odometry body rates), ``accel_noise`` (m/s^2), ``joint_angle_noise`` (rad),
    ``joint_rate_noise`` (rad/s), ``force_noise`` (N), ``torque_noise`` (N m).

    Delays (ms, >= 0) per stream: ``*_latency_ms`` constant plus ``*_jitter_ms`` uniform in
    [-jitter, +jitter], the sum clipped at 0 (a sample is never delivered before it is
    measured); samples keep their measurement time and are delivered in order, at most one
    per stream per plant step (:mod:`uam_sitl.sensor_delay`). ``force_latency_ms``: how much
    older the force (and torque) inside an arm sample is than its joint angles (the F/T
    sensor's own filter).

    Odometry dropouts: at each odometry sample outside a burst, a burst starts with
    probability ``odometry_dropout_prob`` (in [0, 1)); it lasts an exponential time of mean
    ``odometry_dropout_mean_s`` (s, > 0 when the probability is); samples measured in it are
    lost.

    IMU errors (per axis, drawn once per run from the seed): constant biases of std
    ``gyro_bias`` (rad/s), ``accel_bias`` (m/s^2) plus random walks ``gyro_bias_walk``
    (rad/s/sqrt(s)), ``accel_bias_walk`` (m/s^2/sqrt(s)); scale errors of std
    ``gyro_scale_error``, ``accel_scale_error`` (fractions: the reading is ``(1 + s)`` times
    the truth). The odometry body rate is the VIO's: no IMU bias on it.

    Wrist F/T sensor (frame 3 axes at ``vehicle.arm.wrist.sensor_position`` of the plant's
    vehicle): constant bias of std ``force_bias`` (N) and random walk ``force_drift``
    (N/sqrt(s)) per axis in the sensor frame; ``force_tool_load`` (default true, in
    every preset: any wrist sensor carries its tool): the reading carries the tool's weight
    and inertia, ``F_env + m_tool (g - a_tool_com)``, from the plant vehicle's ``arm.wrist``
    (a vehicle without it has a massless tool); false: the environment's force only; ``force_torque``: also the three torque channels (about the
    sensor origin, ``ArmState.tau_ft_frd``) with bias std ``torque_bias`` (N m).

    ``force_fault``: :class:`ForceFault` or ``None`` (the wrist force sensor works
    throughout). ``preset``: the preset the loader resolved (informative only: the values
    above are already the preset's with the file's overrides).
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
    force_fault: ForceFault | None = None
    odometry_latency_ms: float = 0.0
    odometry_jitter_ms: float = 0.0
    imu_latency_ms: float = 0.0
    imu_jitter_ms: float = 0.0
    arm_latency_ms: float = 0.0
    arm_jitter_ms: float = 0.0
    force_latency_ms: float = 0.0
    odometry_dropout_prob: float = 0.0
    odometry_dropout_mean_s: float = 0.0
    gyro_bias: float = 0.0  # rad/s
    gyro_bias_walk: float = 0.0  # rad/s/sqrt(s)
    accel_bias: float = 0.0  # m/s^2
    accel_bias_walk: float = 0.0  # m/s^2/sqrt(s)
    gyro_scale_error: float = 0.0
    accel_scale_error: float = 0.0
    force_bias: float = 0.0  # N
    force_drift: float = 0.0  # N/sqrt(s)
    force_tool_load: bool = True
    force_torque: bool = False
    torque_noise: float = 0.0  # N m
    torque_bias: float = 0.0  # N m
    preset: str = "mocap"

    def __post_init__(self):
        if self.force_fault is not None and not isinstance(self.force_fault, ForceFault):
            raise WorldError(f"sensors.force_fault: must be a ForceFault or None, got {type(self.force_fault).__name__}")
        for name in ("odometry_rate_hz", "imu_rate_hz", "arm_rate_hz"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise WorldError(f"sensors.{name}: must be > 0 Hz, got {v!r}")
        if not ODOMETRY_RATE_RANGE_HZ[0] <= self.odometry_rate_hz <= ODOMETRY_RATE_RANGE_HZ[1]:
            raise WorldError(f"sensors.odometry_rate_hz: must be in [{ODOMETRY_RATE_RANGE_HZ[0]:g}, "
                             f"{ODOMETRY_RATE_RANGE_HZ[1]:g}] Hz, got {self.odometry_rate_hz!r}")
        for name in _SENSOR_NONNEG:
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise WorldError(f"sensors.{name}: must be a finite number >= 0, got {v!r}")
        if not self.odometry_dropout_prob < 1.0:
            raise WorldError(f"sensors.odometry_dropout_prob: must be < 1, got {self.odometry_dropout_prob!r}")
        if self.odometry_dropout_prob > 0.0 and not self.odometry_dropout_mean_s > 0.0:
            raise WorldError("sensors.odometry_dropout_mean_s: must be > 0 s when odometry_dropout_prob > 0, "
                             f"got {self.odometry_dropout_mean_s!r}")
        for name in ("force_tool_load", "force_torque"):
            if not isinstance(getattr(self, name), bool):
                raise WorldError(f"sensors.{name}: must be true or false, got {getattr(self, name)!r}")
        if not isinstance(self.preset, str) or self.preset not in _preset_names():
            raise WorldError(f"sensors.preset: must be one of {', '.join(_preset_names())}, got {self.preset!r}")

    @property
    def has_delay(self) -> bool:
        """Any stream is delivered late or its force is older than its joints."""
        return any(getattr(self, n) for n in _SENSOR_DELAYS)


#: the odometry rate's range (Hz), both ends included
ODOMETRY_RATE_RANGE_HZ = (20.0, 250.0)
_SENSOR_DELAYS = (
    "odometry_latency_ms", "odometry_jitter_ms", "imu_latency_ms", "imu_jitter_ms", "arm_latency_ms",
    "arm_jitter_ms", "force_latency_ms",
)
_SENSOR_NONNEG = (
    "position_noise", "velocity_noise", "attitude_noise", "gyro_noise", "accel_noise",
    "joint_angle_noise", "joint_rate_noise", "force_noise", *_SENSOR_DELAYS, "odometry_dropout_prob",
    "odometry_dropout_mean_s", "gyro_bias", "gyro_bias_walk", "accel_bias", "accel_bias_walk",
    "gyro_scale_error", "accel_scale_error", "force_bias", "force_drift", "torque_noise", "torque_bias",
)


def _preset_names() -> tuple:
    from .sensor_presets import PRESET_NAMES

    return PRESET_NAMES


def _scale(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0.0):
        raise WorldError(f"{name}: must be a finite number > 0, got {value!r}")
    return float(value)


def _scales(value: Any, n: int, name: str) -> tuple:
    """``value`` as ``n`` scale factors (> 0, finite); a single number means all ``n``."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = (value,) * n
    try:
        values = tuple(np.asarray(value, dtype=float).reshape(-1).tolist())
    except (TypeError, ValueError):
        values = ()
    if len(values) != n:
        raise WorldError(f"{name}: must be {n} numbers > 0, got {value!r}")
    return tuple(_scale(v, f"{name}[{i}]") for i, v in enumerate(values))


@dataclass(frozen=True, slots=True)
class VehicleErrors:
    """Named perturbations of the vehicle the plant flies (``world.vehicle_errors``); the
    defaults change nothing. The controller keeps its own vehicle file: these are the
    differences between its belief and the truth.

    ``mass_scale``: body mass (the quadrotor without the arm). ``inertia_scale`` (3, FRD
    axes): body inertia ``S I S`` with ``S = diag(sqrt(s))``, so a diagonal inertia's entries
    scale by ``s``. ``com_offset_frd`` (m, FRD): the body's true CoM relative to the point the
    controller believes is its CoM; the plant's body frame sits at the true CoM, so the rotor
    positions and the arm mount move by ``-com_offset_frd`` in it. ``arm_mass_scale``: every
    link's mass (not its inertia about its CoM). ``arm_com_offset`` (3 x 3, m): added to each
    link's CoM, in that link's frame. ``thrust_scale`` (4): each rotor's thrust (and with it
    its drag torque, ``k_m`` times the thrust); a single number scales all four.
    ``motor_time_constant`` (s) or ``None``: replaces the motors' first-order lag.
    ``servo_kp_scale``: the servos' position gain ``kp``.
    """

    mass_scale: float = 1.0
    inertia_scale: tuple = (1.0, 1.0, 1.0)
    com_offset_frd: np.ndarray = field(default_factory=lambda: np.zeros(3))
    arm_mass_scale: float = 1.0
    arm_com_offset: tuple = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    thrust_scale: tuple = (1.0, 1.0, 1.0, 1.0)
    motor_time_constant: float | None = None
    servo_kp_scale: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "mass_scale", _scale(self.mass_scale, "vehicle_errors.mass_scale"))
        object.__setattr__(self, "inertia_scale", _scales(self.inertia_scale, 3, "vehicle_errors.inertia_scale"))
        object.__setattr__(self, "com_offset_frd", finite_vec3(self.com_offset_frd, "vehicle_errors.com_offset_frd"))
        object.__setattr__(self, "arm_mass_scale", _scale(self.arm_mass_scale, "vehicle_errors.arm_mass_scale"))
        offsets = tuple(self.arm_com_offset)
        if len(offsets) != 3:
            raise WorldError(f"vehicle_errors.arm_com_offset: must be 3 vectors (one per link), got {offsets!r}")
        object.__setattr__(self, "arm_com_offset", tuple(
            tuple(finite_vec3(v, f"vehicle_errors.arm_com_offset[{i}]").tolist()) for i, v in enumerate(offsets)))
        object.__setattr__(self, "thrust_scale", _scales(self.thrust_scale, 4, "vehicle_errors.thrust_scale"))
        if self.motor_time_constant is not None:
            tau = _scale(self.motor_time_constant, "vehicle_errors.motor_time_constant")
            object.__setattr__(self, "motor_time_constant", tau)
        object.__setattr__(self, "servo_kp_scale", _scale(self.servo_kp_scale, "vehicle_errors.servo_kp_scale"))

    @property
    def nominal(self) -> bool:
        """Nothing is changed (every field at its default)."""
        return (self.mass_scale == 1.0 and self.inertia_scale == (1.0, 1.0, 1.0)
                and not np.any(self.com_offset_frd) and self.arm_mass_scale == 1.0
                and not any(any(v) for v in self.arm_com_offset) and self.thrust_scale == (1.0, 1.0, 1.0, 1.0)
                and self.motor_time_constant is None and self.servo_kp_scale == 1.0)


_TRIANGLE = "no rigid body has these principal moments (each must be <= the sum of the other two)"


def _principal_moments_ok(a: float, b: float, c: float) -> bool:
    """The triangle inequality of principal moments (1e-9 relative slack, as the vehicle file's)."""
    tol = 1e-9 * max(a, b, c)
    return a + b >= c - tol and b + c >= a - tol and a + c >= b - tol


@dataclass(frozen=True, slots=True)
class Payload:
    """A payload rigidly attached to link 3 while held, ``t_grasp <= t < t_release`` (s,
    simulated time; ``t_release=None``: kept to the end). The controller is not told.

    ``mass`` (kg, > 0); ``com`` (m): its CoM in arm frame 3, relative to the tool point;
    ``inertia`` (kg m^2, >= 0): ``[Ixx, Iyy, Izz]`` about its CoM along frame 3's axes
    (zeros: a point mass).
    """

    mass: float
    t_grasp: float = 0.0
    t_release: float | None = None
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self):
        object.__setattr__(self, "mass", _scale(self.mass, "payload.mass"))
        object.__setattr__(self, "t_grasp", _nonneg(self.t_grasp, "payload.t_grasp"))
        if self.t_release is not None:
            t_release = _nonneg(self.t_release, "payload.t_release")
            if not t_release > self.t_grasp:
                raise WorldError(f"payload.t_release: must be > t_grasp ({self.t_grasp}) or None, got {t_release}")
            object.__setattr__(self, "t_release", t_release)
        object.__setattr__(self, "com", finite_vec3(self.com, "payload.com"))
        inertia = finite_vec3(self.inertia, "payload.inertia")
        a, b, c = inertia.tolist()
        if min(a, b, c) < 0.0:
            raise WorldError(f"payload.inertia: must be >= 0, got {inertia.tolist()}")
        if not _principal_moments_ok(a, b, c):
            raise WorldError(f"payload.inertia: {_TRIANGLE}, got {inertia.tolist()}")
        object.__setattr__(self, "inertia", inertia)

    def held(self, t_s: float) -> bool:
        """Attached at time ``t_s``."""
        return self.t_grasp <= t_s and (self.t_release is None or t_s < self.t_release)


@dataclass(frozen=True, slots=True)
class World:
    """Everything the world does to the vehicle; only the plant reads it.

    ``seed``: sensor noise seed. ``contact_planes``, ``disturbances``: see
    :class:`ContactPlane`, :class:`Disturbance`. ``sensors``: :class:`SensorConfig`.
    ``wind``: :class:`Wind` or ``None``. ``ground``: :class:`Ground` or ``None`` (free
    space). Initial state: vehicle CoM at ``initial_p_ned`` (m), level with heading
    ``initial_yaw`` (rad), at rest, joint angles ``initial_q_arm`` (rad).

    The vehicle the plant flies (:func:`uam_sitl.vehicle_truth.plant_vehicle`): ``vehicle``
    (:class:`~uam_fc.config.VehicleParams`) or ``None`` for the mission's own, perturbed by
    ``vehicle_errors`` (:class:`VehicleErrors`), with the ``payloads``
    (:class:`Payload`) attached to link 3 while held.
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
    vehicle: VehicleParams | None = None
    vehicle_errors: VehicleErrors = field(default_factory=VehicleErrors)
    payloads: tuple[Payload, ...] = ()

    def __post_init__(self):
        if self.vehicle is not None and not isinstance(self.vehicle, VehicleParams):
            raise WorldError(f"world.vehicle: must be a VehicleParams or None, got {type(self.vehicle).__name__}")
        if not isinstance(self.vehicle_errors, VehicleErrors):
            raise WorldError(f"world.vehicle_errors: must be a VehicleErrors, got {type(self.vehicle_errors).__name__}")
        payloads = tuple(self.payloads)
        for k, p in enumerate(payloads):
            if not isinstance(p, Payload):
                raise WorldError(f"world.payloads[{k}]: must be a Payload, got {type(p).__name__}")
        object.__setattr__(self, "payloads", payloads)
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
    from .sensor_presets import PRESET_NAMES, PRESETS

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
