"""Simulated sensors of the plant: seeded noise, biases, delays and dropouts on the truth.

Three streams (:class:`Measurements`), configured by :class:`~uam_sitl.world.SensorConfig`
(``world.sensors``, presets in :mod:`uam_sitl.sensor_presets`; ``docs/sensors.md``):

* odometry (:class:`~uam_fc.messages.VehicleState`), default 250 Hz, any rate in 20-250 Hz:
  position (m, NED), velocity (m/s, NED) of the vehicle CoM, attitude (``q_wxyz`` body FRD
  -> NED, perturbed by a small random rotation in the body frame), body rates (rad/s, FRD,
  white noise only: the VIO's rate, no IMU bias). A rate that is not an integer divisor of
  the plant rate samples at the first plant step at or after each multiple of its period
  (30 Hz at 1 kHz: intervals of 33 and 34 ms, 30 samples per second exactly). Dropout
  bursts lose the samples measured in them (see ``SensorConfig``).
* IMU (:class:`~uam_fc.messages.ImuSample`), default 500 Hz (nearest integer divisor): gyro
  (rad/s, FRD) and accelerometer = specific force at the vehicle CoM (m/s^2, FRD;
  ``(0, 0, -9.81)`` hovering level), from the mean acceleration over the last plant step;
  each axis reads ``(1 + scale error) truth + constant bias + random walk + white noise``.
* arm (:class:`~uam_fc.messages.ArmState`), at the faster of ``arm_rate_hz`` (default 100 Hz)
  and ``wrist_rate_hz`` (default 500 Hz), each sample carrying both: joint angles (rad) and rates
  (rad/s), and the wrist F/T sensor: ``f_tip_frd`` (N) its force reading rotated into FRD
  with the true joint angles, ``tau_ft_frd`` (N m, about the sensor origin) its torques or
  ``None``. The plant gives the true reading (:meth:`SensorSuite.wrist_due` says on which
  steps): the environment's force, plus the tool's weight and inertia with
  ``force_tool_load``. The suite adds the constant bias and the random-walk drift in the
  sensor frame (frame 3 axes) and white noise. The force is ``force_latency_ms`` older
  than the joints of its sample (rounded to plant steps).

Delays: each stream has a delivery line (:mod:`uam_sitl.sensor_delay`) when its latency or
jitter is set: a sample keeps ``t_s`` = the time it was measured and is delivered at the
first plant step at or after ``t_s + max(0, latency + jitter (2u - 1))``, in order, at most
one per stream per plant step. Without delays the samples go out at the step that measures
them, as before.

A wrist force sensor fault (``SensorConfig.force_fault``, :class:`~uam_sitl.world.ForceFault`)
replaces the ``f_tip_frd`` (and ``tau_ft_frd``) of every arm sample at or after its time: NaN,
the last reading before it (frozen), or exactly zero. The noise is drawn as if the sensor
worked, so a fault changes no other reading, and nothing else of the arm state.

Randomness: the white noise is drawn from one ``numpy.random.Generator`` seeded with
``seed``, in blocks consumed in order (one numpy call per few hundred steps instead of one
per sample): ``Generator.standard_normal`` produces the same sequence however its draws are
chunked, so the noise is the same as one draw per sample, stream by stream in the order
odometry, IMU, arm, whichever biases, delays and dropouts are on. Those are drawn from
other generators: the per-run constants (biases, scale errors) from
``default_rng([seed, 1])``, and per stream (walks, jitter, dropouts) from
``default_rng([seed, 1, i])``, i = 0 odometry, 1 IMU, 2 arm, so that switching one of them
on changes neither the white noise nor another stream's draws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uam_fc.messages import ArmState, ImuSample, VehicleState

from .sensor_delay import DelayLine, delivery_delay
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


class _Draws:
    """Standard normals and uniforms in [0, 1) from one generator, drawn ahead in blocks of
    ``block`` (as Python floats: one numpy call per block, not per sample)."""

    __slots__ = ("rng", "block", "z", "_iz", "_u", "_iu")

    def __init__(self, rng: np.random.Generator, block: int = 256):
        self.rng = rng
        self.block = block
        self.z: list[float] = []  # standard normals drawn ahead, consumed from _iz
        self._iz = 0
        self._u: list[float] = []
        self._iu = 0

    def take(self, n: int) -> int:
        """Index in :attr:`z` of the next ``n`` standard normals, drawing a block when fewer
        are left; read :attr:`z` after the call (a new block replaces the list)."""
        i = self._iz
        if i + n > len(self.z):
            self.z = self.z[i:] + self.rng.standard_normal(self.block).tolist()
            i = 0
        self._iz = i + n
        return i

    def normals(self, n: int) -> list:
        i = self.take(n)
        return self.z[i : i + n]

    def uniform(self) -> float:
        i = self._iu
        if i >= len(self._u):
            self._u = self.rng.random(self.block).tolist()
            i = 0
        self._iu = i + 1
        return self._u[i]


class SensorSuite:
    """Turns truth into measurements at the configured rates, with the configured errors.

    ``dt`` (s) is the plant step; ``update`` is called once per plant step with the step
    count ``k`` after the step (1, 2, ...) and the truth at that instant. The IMU and arm
    streams with divisor ``n`` are measured when ``k % n == 0``; the odometry at the steps
    of its rate (see the module docstring). What is delivered at step ``k`` is what the
    delivery lines release then.
    """

    def __init__(self, config: SensorConfig | None = None, seed: int = 0, dt: float = 1e-3):
        self.config = config = SensorConfig() if config is None else config
        self.rng = np.random.default_rng(seed)
        self.dt = float(dt)
        self.div_odometry = _divisor(config.odometry_rate_hz, dt, "odometry_rate_hz")
        self.div_imu = _divisor(config.imu_rate_hz, dt, "imu_rate_hz")
        self.div_arm = _divisor(config.arm_state_rate_hz, dt, "arm_rate_hz")
        c = config
        # Odometry at its own rate: sample m (1, 2, ...) at the first step k >= m * period.
        self._odo_period_steps = 1.0 / (c.odometry_rate_hz * self.dt)
        self._odo_m = 1
        self._odo_next = self._odo_step(1)
        # Noise scales laid out as the draw order of each stream (one draw per sample).
        self._odo_scale = np.array(
            (c.position_noise,) * 3 + (c.velocity_noise,) * 3 + (c.attitude_noise,) * 3 + (c.gyro_noise,) * 3
        )
        self._imu_scale = np.array((c.gyro_noise,) * 3 + (c.accel_noise,) * 3)
        self._arm_scale = np.array((c.joint_angle_noise,) * 3 + (c.joint_rate_noise,) * 3 + (c.force_noise,) * 3)
        self._odo_sd = tuple(self._odo_scale.tolist())
        self._imu_sd = tuple(self._imu_scale.tolist())
        self._arm_sd = tuple(self._arm_scale.tolist())
        self._white = _Draws(self.rng, 2048)  # the white noise of every sample, in draw order
        ff = config.force_fault
        # (fault time less 1 ns: sample times are products of float steps, mode) or None
        self._fault = None if ff is None else (ff.t_s - 1e-9, ff.mode)
        self._f_last = (0.0, 0.0, 0.0)  # the last wrist reading before the fault (freeze)
        self._tau_last = (0.0, 0.0, 0.0)
        # -- errors beyond white noise: constants per run, then per-stream generators ----
        z = np.random.default_rng([seed, 1]).standard_normal(18).tolist()
        self.gyro_bias_frd = tuple(c.gyro_bias * v for v in z[0:3])
        self.accel_bias_frd = tuple(c.accel_bias * v for v in z[3:6])
        self.gyro_scale = tuple(1.0 + c.gyro_scale_error * v for v in z[6:9])
        self.accel_scale = tuple(1.0 + c.accel_scale_error * v for v in z[9:12])
        self.force_bias_sensor = tuple(c.force_bias * v for v in z[12:15])
        self.torque_bias_sensor = tuple(c.torque_bias * v for v in z[15:18])
        self._draws = tuple(_Draws(np.random.default_rng([seed, 1, i])) for i in range(3))
        self._imu_err = bool(
            c.gyro_bias
            or c.gyro_bias_walk
            or c.accel_bias
            or c.accel_bias_walk
            or c.gyro_scale_error
            or c.accel_scale_error
        )
        self._gyro_walk = [0.0, 0.0, 0.0]  # random-walk parts of the biases (rad/s, m/s^2)
        self._accel_walk = [0.0, 0.0, 0.0]
        self._imu_t_last = 0.0
        # Dropouts: (probability, mean burst s) or None; the end of the current burst (s).
        self._dropout = (c.odometry_dropout_prob, c.odometry_dropout_mean_s) if c.odometry_dropout_prob > 0 else None
        self._burst_end = -math.inf
        # The wrist: errors in the sensor frame need the plant's full model (R_frd_3).
        # Bias, drift and torques need the sensor frame (R_frd_3) and the torque truth; the tool's
        # load is the plant's part of the truth (it is in ``f_tip_frd`` when the plant models it).
        self._ft_full = bool(c.force_torque or c.force_bias or c.force_drift)
        self._force_drift = [0.0, 0.0, 0.0]  # N, sensor frame
        self._ft_t_last = 0.0
        self._force_lag = int(round(c.force_latency_ms * 1e-3 / self.dt))  # plant steps
        self._ft_queue: list = []  # (arm step served, f_frd, tau_frd) measured ahead of it

        # Delivery lines (None: the stream goes out when measured).
        def line(latency_ms, jitter_ms):
            return None if not (latency_ms or jitter_ms) else (DelayLine(), latency_ms * 1e-3, jitter_ms * 1e-3)

        self._odo_line = line(c.odometry_latency_ms, c.odometry_jitter_ms)
        self._imu_line = line(c.imu_latency_ms, c.imu_jitter_ms)
        self._arm_line = line(c.arm_latency_ms, c.arm_jitter_ms)
        self._delayed = self._odo_line is not None or self._imu_line is not None or self._arm_line is not None

    @property
    def full_wrist_model(self) -> bool:
        """The plant must give the full wrist reading (``f_frd``, ``tau_frd``, ``R_frd_3``) on
        :meth:`wrist_due` steps; else the environment's force in FRD is enough."""
        return self._ft_full

    @property
    def force_torque(self) -> bool:
        return self.config.force_torque

    def _odo_step(self, m: int) -> int:
        # 1e-6 of a step of slack: m * period is a float product (250 Hz: exactly 4 m)
        return math.ceil(m * self._odo_period_steps - 1e-6)

    def wrist_due(self, k: int) -> bool:
        """The plant must pass the wrist reading at step ``k``: the force of the arm sample
        ``force_lag`` steps later (or, in the first steps, of this step's arm sample)."""
        n = self.div_arm
        lag = self._force_lag
        if lag == 0:
            return k % n == 0
        return (k + lag) % n == 0 or (k <= lag and k % n == 0)

    def _noise(self, sd: tuple) -> list:
        """The next ``len(sd)`` standard normals times the standard deviations ``sd``."""
        white = self._white
        i = white.take(len(sd))
        return [z * s for z, s in zip(white.z[i : i + len(sd)], sd)]

    def update(
        self, k: int, t_s: float, x, specific_force_frd, f_tip_frd, tau_ft_frd=None, R_frd_3=None
    ) -> Measurements:
        """Measurements delivered at step ``k`` (time ``t_s``, s).

        ``x``: the 19-value truth ``[p_ned, v_ned, q_wxyz, omega_frd, q_arm, qdot_arm]`` as a
        list of floats; ``specific_force_frd`` (m/s^2, 3 floats) read on IMU steps. On
        :meth:`wrist_due` steps: ``f_tip_frd`` (N, 3 floats) the true wrist force in FRD
        and, with :attr:`full_wrist_model`, ``tau_ft_frd`` (N m, FRD, about the sensor
        origin; ``None`` without torque channels) and ``R_frd_3`` (row-major 9 floats, the
        sensor frame's axes in FRD). Each is ``None`` on other steps.
        """
        odo_due = k >= self._odo_next
        imu_due = k % self.div_imu == 0
        arm_due = k % self.div_arm == 0
        wrist = self._force_lag and f_tip_frd is not None
        if not (odo_due or imu_due or arm_due or self._delayed or wrist):
            return _NOTHING
        if wrist:  # a force measured ahead of its arm sample (the F/T sensor's filter delay)
            self._wrist_ahead(k, t_s, f_tip_frd, tau_ft_frd, R_frd_3)
        odo = imu = arm = None
        if odo_due:
            self._odo_m += 1
            self._odo_next = self._odo_step(self._odo_m)
            odo = self._odometry(t_s, x)
            if self._dropout is not None and self._dropped(t_s):
                odo = None
            if odo is not None and self._odo_line is not None:
                self._push(self._odo_line, self._draws[0], t_s, odo)
                odo = None
        if imu_due:
            g0, g1, g2, g3, g4, g5 = self._imu_sd
            white = self._white
            i = white.take(6)
            z = white.z
            sx, sy, sz = specific_force_frd
            if self._imu_err:
                imu = self._imu_with_errors(t_s, x, specific_force_frd, z, i)
            else:
                imu = ImuSample(
                    t_s,
                    np.array((x[10] + z[i] * g0, x[11] + z[i + 1] * g1, x[12] + z[i + 2] * g2)),
                    np.array((sx + z[i + 3] * g3, sy + z[i + 4] * g4, sz + z[i + 5] * g5)),
                )
            if self._imu_line is not None:
                self._push(self._imu_line, self._draws[1], t_s, imu)
                imu = None
        if arm_due:
            n = self._noise(self._arm_sd)
            tau = None
            if self._force_lag:
                f, tau = self._wrist_for(k, t_s, n, f_tip_frd, tau_ft_frd, R_frd_3)
            elif self._ft_full:
                f, tau = self._wrist_reading(t_s, n, f_tip_frd, tau_ft_frd, R_frd_3)
            else:
                fx, fy, fz = f_tip_frd
                f = (float(fx) + n[6], float(fy) + n[7], float(fz) + n[8])
            if self._fault is not None:
                f, tau = self._faulty_force(t_s, f, tau)
            arm = ArmState(
                t_s,
                np.array((x[13] + n[0], x[14] + n[1], x[15] + n[2])),
                np.array((x[16] + n[3], x[17] + n[4], x[18] + n[5])),
                np.array(f),
                None if tau is None else np.array(tau),
            )
            if self._arm_line is not None:
                self._push(self._arm_line, self._draws[2], t_s, arm)
                arm = None
        if self._delayed:
            if self._odo_line is not None:
                odo = self._odo_line[0].pop(t_s)
            if self._imu_line is not None:
                imu = self._imu_line[0].pop(t_s)
            if self._arm_line is not None:
                arm = self._arm_line[0].pop(t_s)
            if odo is None and imu is None and arm is None:
                return _NOTHING
        return Measurements(odo, imu, arm)

    @staticmethod
    def _push(line, draws: _Draws, t_s: float, sample) -> None:
        dl, latency_s, jitter_s = line
        u = draws.uniform() if jitter_s else 0.5
        dl.push(t_s + delivery_delay(latency_s, jitter_s, u), sample)

    def _dropped(self, t_s: float) -> bool:
        """The odometry sample measured at ``t_s`` is lost: inside a burst, or one starts."""
        if t_s < self._burst_end:
            return True
        p, mean_s = self._dropout
        d = self._draws[0]
        if d.uniform() < p:
            self._burst_end = t_s - mean_s * math.log(1.0 - d.uniform())  # exponential length
            return True
        return False

    def _imu_with_errors(self, t_s, x, sf, z, i) -> ImuSample:
        """Gyro and accelerometer with scale errors, constant biases and random walks."""
        c = self.config
        h = t_s - self._imu_t_last
        self._imu_t_last = t_s
        gw, aw = self._gyro_walk, self._accel_walk
        if c.gyro_bias_walk or c.accel_bias_walk:
            w = self._draws[1].normals(6)
            sg, sa = c.gyro_bias_walk * math.sqrt(h), c.accel_bias_walk * math.sqrt(h)
            for a in range(3):
                gw[a] += sg * w[a]
                aw[a] += sa * w[a + 3]
        g, gb, gs = self._imu_sd, self.gyro_bias_frd, self.gyro_scale
        ab, as_ = self.accel_bias_frd, self.accel_scale
        return ImuSample(
            t_s,
            np.array([gs[a] * x[10 + a] + gb[a] + gw[a] + z[i + a] * g[a] for a in range(3)]),
            np.array([as_[a] * sf[a] + ab[a] + aw[a] + z[i + 3 + a] * g[3 + a] for a in range(3)]),
        )

    def _wrist_ahead(self, k, t_s, f_frd, tau_frd, R3) -> None:
        """Keep the wrist reading measured at step ``k`` for the arm sample it belongs to."""
        n, lag = self.div_arm, self._force_lag
        entry = (t_s, f_frd, tau_frd, R3)
        q = self._ft_queue
        if k <= lag and k % n == 0:  # this step's arm sample: nothing was measured lag steps before it
            i = len(q)  # ahead of the readings kept for later samples (a lag longer than the period)
            while i and q[i - 1][0] > k:
                i -= 1
            q.insert(i, (k, *entry))
        if (k + lag) % n == 0:
            self._ft_queue.append((k + lag, *entry))

    def _wrist_for(self, k, t_s, n, f_frd, tau_frd, R3):
        """The wrist reading of the arm sample at step ``k`` (measured ``force_lag`` steps before)."""
        q = self._ft_queue
        while q and q[0][0] < k:
            q.pop(0)
        if q and q[0][0] == k:
            _, t_f, f_frd, tau_frd, R3 = q.pop(0)
        else:  # not expected (the plant passes the reading on every wrist_due step)
            raise WorldError(f"sensors.force_latency_ms: no wrist reading for the arm sample at step {k}")
        if self._ft_full:
            return self._wrist_reading(t_f, n, f_frd, tau_frd, R3)
        fx, fy, fz = f_frd
        return (float(fx) + n[6], float(fy) + n[7], float(fz) + n[8]), None

    def _wrist_reading(self, t_f, n, f_frd, tau_frd, R3):
        """Force (and torques) of the wrist sensor measured at ``t_f`` (s): the truth in FRD,
        plus bias and drift in the sensor frame rotated by ``R3`` = R_frd_3, plus white noise."""
        c = self.config
        d = self._force_drift
        if c.force_drift:
            h = t_f - self._ft_t_last
            w = self._draws[2].normals(3)
            s = c.force_drift * math.sqrt(h if h > 0.0 else 0.0)
            d[0] += s * w[0]
            d[1] += s * w[1]
            d[2] += s * w[2]
        self._ft_t_last = t_f
        b = self.force_bias_sensor
        bx, by, bz = b[0] + d[0], b[1] + d[1], b[2] + d[2]
        R = R3
        fx, fy, fz = f_frd
        f = (
            fx + R[0] * bx + R[1] * by + R[2] * bz + n[6],
            fy + R[3] * bx + R[4] * by + R[5] * bz + n[7],
            fz + R[6] * bx + R[7] * by + R[8] * bz + n[8],
        )
        if not c.force_torque:
            return f, None
        tb = self.torque_bias_sensor
        w = self._draws[2].normals(3)
        sn = c.torque_noise
        tx, ty, tz = tau_frd
        tau = (
            tx + R[0] * tb[0] + R[1] * tb[1] + R[2] * tb[2] + sn * w[0],
            ty + R[3] * tb[0] + R[4] * tb[1] + R[5] * tb[2] + sn * w[1],
            tz + R[6] * tb[0] + R[7] * tb[1] + R[8] * tb[2] + sn * w[2],
        )
        return f, tau

    def _faulty_force(self, t_s: float, f: tuple, tau) -> tuple:
        """The wrist reading ``f`` (N, FRD) and torques ``tau`` (or None) at ``t_s`` (s) as the
        force fault leaves them."""
        t_fault, mode = self._fault
        if t_s < t_fault:
            self._f_last = f
            if tau is not None:
                self._tau_last = tau
            return f, tau
        if mode == "nan":
            out = (math.nan, math.nan, math.nan)
        elif mode == "zero":
            out = (0.0, 0.0, 0.0)
        else:  # freeze
            return self._f_last, None if tau is None else self._tau_last
        return out, None if tau is None else out

    def _odometry(self, t_s: float, x) -> VehicleState:
        white = self._white
        i = white.take(12)
        z = white.z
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
