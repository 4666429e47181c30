"""Simulated sensors of the plant: seeded noise on the truth, at fixed rates.

Three streams, each at an integer divisor of the plant rate (1 kHz by default):

* odometry (:class:`~uam_fc.messages.VehicleState`), default 250 Hz: position (m, NED),
  velocity (m/s, NED) of the vehicle CoM, attitude (``q_wxyz`` body FRD -> NED, perturbed
  by a small random rotation in the body frame), body rates (rad/s, FRD, gyro noise);
* IMU (:class:`~uam_fc.messages.ImuSample`), default 500 Hz: gyro (rad/s, FRD) and
  accelerometer = specific force at the vehicle CoM (m/s^2, FRD; ``(0, 0, -9.81)``
  hovering level), from the mean acceleration over the last plant step;
* arm (:class:`~uam_fc.messages.ArmState`), default 100 Hz: joint angles (rad) and rates
  (rad/s), and the wrist force sensor, the force the environment applies at the tool
  (N, FRD).

A wrist force sensor fault (``SensorConfig.force_fault``, :class:`~uam_sitl.world.ForceFault`)
replaces the ``f_tip_frd`` of every arm sample at or after its time: NaN, the last reading
before it (frozen), or exactly zero. The noise is drawn as if the sensor worked, so a fault
changes no other reading, and nothing else of the arm state.

All noise is white Gaussian with the configured standard deviations, drawn from one
``numpy.random.Generator`` seeded at construction, so a run is reproducible. No delay or
bias is modelled. The standard normals are drawn in blocks and consumed in order (one
numpy call per few hundred steps instead of one per sample): ``Generator.standard_normal``
produces the same sequence however its draws are chunked, so the noise is the same as one
draw per sample, stream by stream in the order odometry, IMU, arm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uam_fc.messages import ArmState, ImuSample, VehicleState

from .world import SensorConfig, WorldError

__all__ = ["Measurements", "SensorSuite"]


@dataclass(frozen=True, slots=True)
class Measurements:
    """What the sensors produced at one plant step; ``None`` for a stream not due."""

    odometry: VehicleState | None = None
    imu: ImuSample | None = None
    arm: ArmState | None = None


_NOTHING = Measurements()


def _divisor(rate_hz: float, dt: float, name: str) -> int:
    if rate_hz * dt > 1.0 + 1e-9:
        raise WorldError(f"sensors.{name}: {rate_hz:g} Hz is faster than the plant rate {1.0 / dt:g} Hz")
    return max(1, int(round(1.0 / (rate_hz * dt))))


class SensorSuite:
    """Turns truth into noisy measurements at the configured rates.

    ``dt`` (s) is the plant step; ``update`` is called once per plant step with the step
    count ``k`` after the step (1, 2, ...) and the truth at that instant. A stream with
    divisor ``n`` is due when ``k % n == 0``.
    """

    def __init__(self, config: SensorConfig | None = None, seed: int = 0, dt: float = 1e-3):
        self.config = config = SensorConfig() if config is None else config
        self.rng = np.random.default_rng(seed)
        self.dt = float(dt)
        self.div_odometry = _divisor(config.odometry_rate_hz, dt, "odometry_rate_hz")
        self.div_imu = _divisor(config.imu_rate_hz, dt, "imu_rate_hz")
        self.div_arm = _divisor(config.arm_rate_hz, dt, "arm_rate_hz")
        c = config
        # Noise scales laid out as the draw order of each stream (one draw per sample).
        self._odo_scale = np.array(
            (c.position_noise,) * 3 + (c.velocity_noise,) * 3 + (c.attitude_noise,) * 3 + (c.gyro_noise,) * 3
        )
        self._imu_scale = np.array((c.gyro_noise,) * 3 + (c.accel_noise,) * 3)
        self._arm_scale = np.array((c.joint_angle_noise,) * 3 + (c.joint_rate_noise,) * 3 + (c.force_noise,) * 3)
        self._odo_sd = tuple(self._odo_scale.tolist())
        self._imu_sd = tuple(self._imu_scale.tolist())
        self._arm_sd = tuple(self._arm_scale.tolist())
        self._normals: list[float] = []  # standard normals drawn ahead, consumed from _next
        self._next = 0
        ff = config.force_fault
        # (fault time less 1 ns: sample times are products of float steps, mode) or None
        self._fault = None if ff is None else (ff.t_s - 1e-9, ff.mode)
        self._f_last = (0.0, 0.0, 0.0)  # the last wrist reading before the fault (freeze)

    _BLOCK = 2048

    def _take(self, n: int) -> int:
        """Index in ``_normals`` of the next ``n`` standard normals (drawing a block if needed)."""
        i = self._next
        if i + n > len(self._normals):
            self._normals = self._normals[i:] + self.rng.standard_normal(self._BLOCK).tolist()
            i = 0
        self._next = i + n
        return i

    def _noise(self, sd: tuple) -> list:
        """The next ``len(sd)`` standard normals times the standard deviations ``sd``."""
        i = self._take(len(sd))
        return [z * s for z, s in zip(self._normals[i:i + len(sd)], sd)]

    def update(self, k: int, t_s: float, x, specific_force_frd, f_tip_frd) -> Measurements:
        """Measurements due at step ``k`` (time ``t_s``, s).

        ``x``: the 19-value truth ``[p_ned, v_ned, q_wxyz, omega_frd, q_arm, qdot_arm]`` as a
        list of floats; ``specific_force_frd`` (m/s^2) and ``f_tip_frd`` (N) as 3 floats
        (each read only when its stream is due: ``None`` on other steps).
        """
        odo_due = k % self.div_odometry == 0
        imu_due = k % self.div_imu == 0
        arm_due = k % self.div_arm == 0
        if not (odo_due or imu_due or arm_due):
            return _NOTHING
        odo = self._odometry(t_s, x) if odo_due else None
        imu = arm = None
        if imu_due:
            g0, g1, g2, g3, g4, g5 = self._imu_sd
            i = self._take(6)
            z = self._normals
            sx, sy, sz = specific_force_frd
            imu = ImuSample(
                t_s,
                np.array((x[10] + z[i] * g0, x[11] + z[i + 1] * g1, x[12] + z[i + 2] * g2)),
                np.array((sx + z[i + 3] * g3, sy + z[i + 4] * g4, sz + z[i + 5] * g5)),
            )
        if arm_due:
            n = self._noise(self._arm_sd)
            fx, fy, fz = f_tip_frd
            f = (float(fx) + n[6], float(fy) + n[7], float(fz) + n[8])
            if self._fault is not None:
                f = self._faulty_force(t_s, f)
            arm = ArmState(
                t_s,
                np.array((x[13] + n[0], x[14] + n[1], x[15] + n[2])),
                np.array((x[16] + n[3], x[17] + n[4], x[18] + n[5])),
                np.array(f),
            )
        return Measurements(odo, imu, arm)

    def _faulty_force(self, t_s: float, f: tuple) -> tuple:
        """The wrist reading ``f`` (N, FRD) at ``t_s`` (s) as the force fault leaves it."""
        t_fault, mode = self._fault
        if t_s < t_fault:
            self._f_last = f
            return f
        if mode == "nan":
            return (math.nan, math.nan, math.nan)
        if mode == "zero":
            return (0.0, 0.0, 0.0)
        return self._f_last  # freeze

    def _odometry(self, t_s: float, x) -> VehicleState:
        i = self._take(12)
        z = self._normals
        g = self._odo_sd
        # Attitude: q * exp(delta / 2), delta a small rotation vector in the body frame.
        dx, dy, dz = z[i + 6] * g[6], z[i + 7] * g[7], z[i + 8] * g[8]
        ang = math.sqrt(dx * dx + dy * dy + dz * dz)
        if ang > 1e-12:
            s = math.sin(0.5 * ang) / ang
            a, b, c, d = math.cos(0.5 * ang), dx * s, dy * s, dz * s
        else:
            a, b, c, d = 1.0, 0.5 * dx, 0.5 * dy, 0.5 * dz
        w, qx, qy, qz = x[6], x[7], x[8], x[9]
        qw = w * a - qx * b - qy * c - qz * d
        q1 = w * b + qx * a + qy * d - qz * c
        q2 = w * c - qx * d + qy * a + qz * b
        q3 = w * d + qx * c - qy * b + qz * a
        q = np.array((-qw, -q1, -q2, -q3) if qw < 0.0 else (qw, q1, q2, q3))
        return VehicleState(
            t_s,
            np.array((x[0] + z[i] * g[0], x[1] + z[i + 1] * g[1], x[2] + z[i + 2] * g[2])),
            np.array((x[3] + z[i + 3] * g[3], x[4] + z[i + 4] * g[4], x[5] + z[i + 5] * g[5])),
            q,
            np.array((x[10] + z[i + 9] * g[9], x[11] + z[i + 10] * g[10], x[12] + z[i + 11] * g[11])),
        )
