"""The simulated sensors' configuration (``world.sensors``): :class:`SensorConfig` and the
wrist force sensor's fault, :class:`ForceFault`. The rules of each key are those its
declaration in :mod:`.sensor_table` gives."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .checks import WorldError, choice, number
from .sensor_table import DELAY_FIELDS, ODOMETRY_RATE_RANGE_HZ, SENSOR_TABLE, check_dropout

__all__ = ["SensorConfig", "ForceFault", "FORCE_FAULT_MODES", "ODOMETRY_RATE_RANGE_HZ"]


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
        object.__setattr__(self, "t_s", number(self.t_s, "sensors.force_fault", "t_s", ge=0.0))
        choice(self.mode, "sensors.force_fault", "mode", FORCE_FAULT_MODES)


@dataclass(frozen=True, slots=True)
class SensorConfig:
    """Rates, delays, noise, biases and faults of the simulated sensors (``world.sensors``).

    The defaults are today's motion-capture-grade sensors (preset ``mocap``): no delay, no
    bias, no dropout, a wrist sensor that reads the environment's force only.

    Rates (Hz): ``odometry_rate_hz`` in [20, 250], at any rate (a sample at the first plant
    step at or after each multiple of its period: the mean rate is exact, single intervals
    are whole plant steps); ``imu_rate_hz``, ``arm_rate_hz`` (joints) and ``wrist_rate_hz``
    (the wrist F/T sensor) as the nearest integer divisor of the plant rate (250 Hz at 1 kHz:
    every 4th step). The arm state stream goes at the faster of the last two
    (:attr:`arm_state_rate_hz`): every sample carries both the joints and the wrist reading
    (the cheapest way to give the force loop its sensor's rate: one message, one delivery line).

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
    (a vehicle without it has a massless tool); false: the environment's force only;
    ``force_torque``: also the three torque channels (about the
    sensor origin, ``ArmState.tau_ft_frd``) with bias std ``torque_bias`` (N m).

    ``force_fault``: :class:`ForceFault` or ``None`` (the wrist force sensor works
    throughout). ``preset``: the preset the loader resolved (informative only: the values
    above are already the preset's with the file's overrides).
    """

    odometry_rate_hz: float = 250.0
    imu_rate_hz: float = 500.0
    arm_rate_hz: float = 100.0
    wrist_rate_hz: float = 500.0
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
        # the values stay as given (no conversion): the rules only check them
        if self.force_fault is not None and not isinstance(self.force_fault, ForceFault):
            raise WorldError(
                f"sensors.force_fault: must be a ForceFault or None, got {type(self.force_fault).__name__}"
            )
        for k in _CHECKED:
            k.check(getattr(self, k.field))
        number(self.joint_rate_noise, "sensors", "joint_rate_noise", ge=0.0)  # not a file key
        check_dropout(self.odometry_dropout_prob, self.odometry_dropout_mean_s)

    @property
    def arm_state_rate_hz(self) -> float:
        """The arm state stream's rate (Hz): the faster of the joints' and the wrist sensor's."""
        return max(float(self.arm_rate_hz), float(self.wrist_rate_hz))

    @property
    def has_delay(self) -> bool:
        """Any stream is delivered late or its force is older than its joints."""
        return any(getattr(self, n) for n in DELAY_FIELDS)


#: the declarations whose rule a field's value must keep (the fault is a ForceFault, checked above)
_CHECKED = tuple(k for k in SENSOR_TABLE if k.kind != "fault")
