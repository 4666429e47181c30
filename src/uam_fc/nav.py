"""Navigation filter: a smoothed pose and velocity from odometry, gyro and accelerometer.

Why: the end effector is steered by inverse kinematics through the vehicle's pose, so
raw odometry noise (1 mm, 0.1 deg) passes straight into the tool position and the contact
force. This filter predicts with the IMU at the inner-loop rate and corrects with odometry:

* attitude: gyro integration on the manifold, pulled towards the odometry attitude with a
  first-order time constant ``attitude_tau`` (a complementary filter);
* position/velocity per NED axis: ``p += v dt + a dt^2/2``, ``v += a dt`` with
  ``a = R(q) f_imu + g``, corrected by odometry position and velocity with the steady-state
  Kalman gain of that model (computed once from the noise parameters).

Pure: the caller passes samples and their timestamps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .geometry import quat_mul, quat_normalize, quat_rotate
from .messages import ImuSample, VehicleState

__all__ = ["NavParams", "NavFilter"]


@dataclass(frozen=True, slots=True)
class NavParams:
    """Noise model of the navigation filter (SI).

    ``accel_noise`` (m/s^2): process noise of the acceleration input (sensor noise plus
    model error); ``position_noise`` (m), ``velocity_noise`` (m/s): odometry noise;
    ``odometry_rate`` (Hz) the nominal correction rate; ``attitude_tau`` (s) the
    complementary filter's time constant.
    """

    accel_noise: float = 0.5
    position_noise: float = 0.001
    velocity_noise: float = 0.005
    odometry_rate: float = 250.0
    attitude_tau: float = 0.05

    @classmethod
    def from_reader(cls, r) -> "NavParams":
        d = cls()
        out = cls(
            accel_noise=r.float("accel_noise", d.accel_noise, gt=0.0),
            position_noise=r.float("position_noise", d.position_noise, gt=0.0),
            velocity_noise=r.float("velocity_noise", d.velocity_noise, gt=0.0),
            odometry_rate=r.float("odometry_rate", d.odometry_rate, gt=0.0),
            attitude_tau=r.float("attitude_tau", d.attitude_tau, gt=0.0),
        )
        r.done()
        return out


def steady_state_gain(dt: float, accel_noise: float, pos_noise: float, vel_noise: float) -> np.ndarray:
    """Steady-state Kalman gain (2x2) of a double integrator measured in p and v every ``dt``."""
    F = np.array(((1.0, dt), (0.0, 1.0)))
    G = np.array((0.5 * dt * dt, dt))
    Q = np.outer(G, G) * accel_noise**2
    Rm = np.diag((pos_noise**2, vel_noise**2))
    P = np.eye(2)
    K = np.zeros((2, 2))
    for _ in range(2000):
        Pp = F @ P @ F.T + Q
        K = Pp @ np.linalg.inv(Pp + Rm)
        P_new = (np.eye(2) - K) @ Pp
        if np.allclose(P_new, P, rtol=1e-12, atol=0.0):
            break
        P = P_new
    return K


class NavFilter:
    """Fuses odometry and IMU into a smooth ``VehicleState``; see the module docstring."""

    def __init__(self, params: NavParams, gravity: float = 9.81):
        self.params = params
        self.g = float(gravity)
        self.K = steady_state_gain(1.0 / params.odometry_rate, params.accel_noise, params.position_noise, params.velocity_noise)
        self.reset()

    def reset(self) -> None:
        self.initialized = False
        self.t_s = 0.0
        self.p = [0.0, 0.0, 0.0]
        self.v = [0.0, 0.0, 0.0]
        self.q = np.array((1.0, 0.0, 0.0, 0.0))
        self.omega = [0.0, 0.0, 0.0]
        self._t_imu = None
        self._t_odo = None

    def predict(self, imu: ImuSample) -> None:
        """Propagate with one IMU sample (gyro and specific force, FRD)."""
        if not self.initialized:
            return
        if self._t_imu is None:
            self._t_imu = imu.t_s
            self.omega = [float(v) for v in imu.omega_frd]
            return
        dt = imu.t_s - self._t_imu
        self._t_imu = imu.t_s
        if not (0.0 < dt <= 0.05):
            return
        w = [float(v) for v in imu.omega_frd]
        self.omega = w
        # Attitude: rotate by the mean rate over the interval (on the manifold).
        wx, wy, wz = w
        rate = math.sqrt(wx * wx + wy * wy + wz * wz)
        half = 0.5 * rate * dt
        if rate * dt < 1e-12:
            dq = (1.0, 0.5 * wx * dt, 0.5 * wy * dt, 0.5 * wz * dt)
        else:
            s = math.sin(half) / rate
            dq = (math.cos(half), wx * s, wy * s, wz * s)
        q = quat_mul(self.q, dq)
        self.q = q / math.sqrt(float(q @ q))
        a = quat_rotate(self.q, imu.specific_force_frd)
        ax, ay, az = float(a[0]), float(a[1]), float(a[2]) + self.g
        p, v = self.p, self.v
        h = 0.5 * dt * dt
        self.p = [p[0] + v[0] * dt + ax * h, p[1] + v[1] * dt + ay * h, p[2] + v[2] * dt + az * h]
        self.v = [v[0] + ax * dt, v[1] + ay * dt, v[2] + az * dt]
        self.t_s = imu.t_s

    def correct(self, odo: VehicleState) -> None:
        """Correct with one odometry sample (position, velocity, attitude in NED)."""
        if not self.initialized:
            self.p = [float(v) for v in odo.p_ned]
            self.v = [float(v) for v in odo.v_ned]
            self.q = quat_normalize(odo.q_wxyz)
            self.omega = [float(v) for v in odo.omega_frd]
            self.initialized = True
            self.t_s = odo.t_s
            self._t_odo = odo.t_s
            return
        dt = odo.t_s - (self._t_odo if self._t_odo is not None else odo.t_s)
        self._t_odo = odo.t_s
        K = self.K
        k00, k01, k10, k11 = float(K[0, 0]), float(K[0, 1]), float(K[1, 0]), float(K[1, 1])
        p, v = self.p, self.v
        for i in range(3):
            ep = float(odo.p_ned[i]) - p[i]
            ev = float(odo.v_ned[i]) - v[i]
            p[i] += k00 * ep + k01 * ev
            v[i] += k10 * ep + k11 * ev
        # Attitude: move a fraction of the way to the measurement.
        qm = np.asarray(odo.q_wxyz, dtype=float)
        qe = quat_mul((self.q[0], -self.q[1], -self.q[2], -self.q[3]), qm)
        if qe[0] < 0.0:
            qe = -qe
        k = min(1.0, max(dt, 1.0 / self.params.odometry_rate) / self.params.attitude_tau)
        # Small-angle fraction of the error rotation.
        dq = (1.0, k * qe[1], k * qe[2], k * qe[3])
        self.q = quat_normalize(quat_mul(self.q, dq))
        if self._t_imu is None:
            self.omega = [float(v) for v in odo.omega_frd]
        self.t_s = max(self.t_s, odo.t_s)

    def state(self) -> VehicleState:
        return VehicleState(self.t_s, np.array(self.p), np.array(self.v), self.q.copy(), np.array(self.omega))
