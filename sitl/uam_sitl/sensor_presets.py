"""Sensor presets of the plant: ``world.sensors.preset``, as data.

Each preset is a mapping of ``world.sensors`` file keys (file units: Hz, m, deg, ms, N...) to
values. The loader (:func:`uam_sitl.world.loader._read_sensors`) takes a key's value from the file
if the file gives it, else from the preset, else the :class:`~uam_sitl.world.SensorConfig`
default. So a key given beside ``preset`` overrides the preset's value, and a key no preset
names keeps today's default. Only the plant reads these (the controller's noise settings are
its own configuration).

Where the figures come from:

* ``mocap``: empty - every key at its default: today's motion capture (250 Hz, 1 mm / 0.1 deg,
  no delay, no bias, no dropout) and a wrist sensor without bias that reads the contact force
  and its tool's weight and inertia (``force_tool_load`` is true by default: any wrist sensor
  carries its tool).
* ``vio``: a visual-inertial odometry class of sensing - odometry 30 Hz, 25 ms +- 5 ms late,
  3 mm / 0.3 deg noise, dropouts of 0.2 s (mean) now and then; IMU 500 Hz with 0.005 rad/s and
  0.05 m/s^2 constant biases (std per axis); wrist force bias 0.3 N and drift 0.02 N/sqrt(s)
  (a random walk). Chosen here, as
  orders of magnitude of a consumer MEMS IMU and a small six-axis wrist sensor, not from one
  datasheet: the bias random walks (0.0005 rad/s/sqrt(s), 0.005 m/s^2/sqrt(s): over a 100 s
  flight the walk reaches the constant bias's size), the scale errors (0.5 %), the velocity
  noise of the VIO (1 cm/s), "now and then" as a burst starting at 0.5 % of the odometry
  samples (one every ~7 s at 30 Hz), the IMU's transport delay (2 ms +- 0.5 ms), the arm
  state's (5 ms +- 1 ms: a servo bus read and a Zenoh hop), the F/T sensor's filter delay
  (5 ms), and the torque channels' noise and bias (2 mN m, 10 mN m; only with
  ``force_torque: true``).
* ``degraded``: worse than vio, for finding the limits - odometry 20 Hz, 50 ms +- 15 ms,
  5 mm / 0.5 deg, dropouts of 0.5 s starting at 2 % of the samples, biases twice vio's (walks and scale errors too),
  force bias 0.5 N, drift 0.05 N/sqrt(s); the rest chosen here: gyro, accelerometer and
  wrist noise twice today's, 2 cm/s velocity noise, IMU 4 ms +- 1 ms, arm state
  10 ms +- 3 ms, F/T filter 10 ms.
"""

from __future__ import annotations

from types import MappingProxyType

__all__ = ["PRESETS", "PRESET_NAMES"]

_MOCAP: dict = {}

_VIO = {
    "odometry_rate_hz": 30.0,
    "odometry_latency_ms": 25.0,
    "odometry_jitter_ms": 5.0,
    "position_noise": 0.003,
    "attitude_noise_deg": 0.3,
    "velocity_noise": 0.01,
    "odometry_dropout_prob": 0.005,
    "odometry_dropout_mean_s": 0.2,
    "gyro_rate": 500.0,
    "imu_latency_ms": 2.0,
    "imu_jitter_ms": 0.5,
    "gyro_bias": 0.005,
    "gyro_bias_walk": 0.0005,
    "accel_bias": 0.05,
    "accel_bias_walk": 0.005,
    "gyro_scale_error": 0.005,
    "accel_scale_error": 0.005,
    "arm_latency_ms": 5.0,
    "arm_jitter_ms": 1.0,
    "force_latency_ms": 5.0,
    "force_bias": 0.3,
    "force_drift": 0.02,
    "torque_noise": 0.002,
    "torque_bias": 0.01,
}

_DEGRADED = {
    "odometry_rate_hz": 20.0,
    "odometry_latency_ms": 50.0,
    "odometry_jitter_ms": 15.0,
    "position_noise": 0.005,
    "attitude_noise_deg": 0.5,
    "velocity_noise": 0.02,
    "odometry_dropout_prob": 0.02,
    "odometry_dropout_mean_s": 0.5,
    "gyro_rate": 500.0,
    "gyro_noise": 0.01,
    "accel_noise": 0.1,
    "imu_latency_ms": 4.0,
    "imu_jitter_ms": 1.0,
    "gyro_bias": 0.01,
    "gyro_bias_walk": 0.001,
    "accel_bias": 0.1,
    "accel_bias_walk": 0.01,
    "gyro_scale_error": 0.01,
    "accel_scale_error": 0.01,
    "arm_latency_ms": 10.0,
    "arm_jitter_ms": 3.0,
    "force_latency_ms": 10.0,
    "force_noise": 0.1,
    "force_bias": 0.5,
    "force_drift": 0.05,
    "torque_noise": 0.005,
    "torque_bias": 0.02,
}

#: preset name -> read-only mapping of ``world.sensors`` file keys to values (file units)
PRESETS = MappingProxyType(
    {
        "mocap": MappingProxyType(_MOCAP),
        "vio": MappingProxyType(_VIO),
        "degraded": MappingProxyType(_DEGRADED),
    }
)
PRESET_NAMES = tuple(PRESETS)
