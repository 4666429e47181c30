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

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .control.param_table import section_dataclass
from .geometry import quat_normalize
from .messages import ImuSample, VehicleState

__all__ = ["NavParams", "NavFilter"]


@dataclass(frozen=True, slots=True)
@section_dataclass("nav")
class NavParams:
    """Noise model of the navigation filter (SI).

    ``accel_noise`` (m/s^2): process noise of the acceleration input (sensor noise plus
    model error); ``position_noise`` (m), ``velocity_noise`` (m/s): odometry noise;
    ``odometry_rate`` (Hz) the nominal correction rate; ``attitude_tau`` (s) the
    complementary filter's time constant.
    """

    accel_noise: float
    position_noise: float
    velocity_noise: float
    odometry_rate: float
    attitude_tau: float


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
    """Fuses odometry and IMU into a smooth ``VehicleState``; see the module docstring.

    The state is kept as plain Python floats (``p``, ``v``, ``omega``: 3-lists, ``q``: a
    4-tuple ``w, x, y, z``), replaced (never mutated) on every update, so a caller may hold
    on to them for the rest of its tick: the flight controller reads them directly instead
    of building a :class:`VehicleState` every tick (see STYLE.md, point 14).
    """

    def __init__(self, params: NavParams, gravity: float = 9.81):
        self.params = params
        self.g = float(gravity)
        self.K = steady_state_gain(1.0 / params.odometry_rate, params.accel_noise, params.position_noise, params.velocity_noise)
        self._k = (float(self.K[0, 0]), float(self.K[0, 1]), float(self.K[1, 0]), float(self.K[1, 1]))
        self._min_dt_odo = 1.0 / params.odometry_rate
        self.reset()

    def set_params(self, params: NavParams) -> None:
        """New noise model and ``attitude_tau`` from the next sample on; the filter state
        (pose, velocity, rate, sample times) is kept and the steady-state gain recomputed.
        ``odometry_rate`` is fixed at construction (it sets the gain's sample interval): a
        different value is ignored and the running one stays in :attr:`params`."""
        if not isinstance(params, NavParams):
            raise TypeError(f"params must be NavParams, got {type(params).__name__}")
        if params.odometry_rate != self.params.odometry_rate:
            params = dataclasses.replace(params, odometry_rate=self.params.odometry_rate)
        K = steady_state_gain(1.0 / params.odometry_rate, params.accel_noise, params.position_noise, params.velocity_noise)
        k = (float(K[0, 0]), float(K[0, 1]), float(K[1, 0]), float(K[1, 1]))
        if not all(math.isfinite(v) for v in k):
            raise ValueError(f"navigation gain is not finite for {params}")
        self.params = params
        self.K = K
        self._k = k

    def reset(self) -> None:
        self.initialized = False
        self.t_s = 0.0
        self.p_ned = [0.0, 0.0, 0.0]
        self.v_ned = [0.0, 0.0, 0.0]
        self.q_wxyz = (1.0, 0.0, 0.0, 0.0)
        self.omega_frd = [0.0, 0.0, 0.0]
        self._t_imu = None
        self._t_odo = None

    def predict(self, imu: ImuSample) -> None:
        """Propagate with one IMU sample (gyro and specific force, FRD)."""
        self.predict_floats(imu.t_s, _floats(imu.omega_frd), _floats(imu.specific_force_frd))

    def predict_floats(self, t_s: float, omega_frd: list, specific_force_frd) -> None:
        """:meth:`predict` with the sample given as its time and two 3-lists of floats (the
        filter keeps ``omega_frd`` as its rate: pass a list the caller will not modify)."""
        if not self.initialized:
            return
        if self._t_imu is None:
            self._t_imu = t_s
            self.omega_frd = omega_frd
            return
        dt = t_s - self._t_imu
        self._t_imu = t_s
        if not (0.0 < dt <= 0.05):
            return
        w = omega_frd
        self.omega_frd = w
        # Attitude: rotate by the mean rate over the interval (on the manifold).
        wx, wy, wz = w
        rate = math.sqrt(wx * wx + wy * wy + wz * wz)
        half = 0.5 * rate * dt
        if rate * dt < 1e-12:
            dw, dx, dy, dz = 1.0, 0.5 * wx * dt, 0.5 * wy * dt, 0.5 * wz * dt
        else:
            s = math.sin(half) / rate
            dw, dx, dy, dz = math.cos(half), wx * s, wy * s, wz * s
        pw, px, py, pz = self.q_wxyz
        qw = pw * dw - px * dx - py * dy - pz * dz
        qx = pw * dx + px * dw + py * dz - pz * dy
        qy = pw * dy - px * dz + py * dw + pz * dx
        qz = pw * dz + px * dy - py * dx + pz * dw
        n = _norm4(qw, qx, qy, qz)
        qw, qx, qy, qz = qw / n, qx / n, qy / n, qz / n
        self.q_wxyz = (qw, qx, qy, qz)
        # a = R(q) f + g  (t = 2 q_vec x f; R f = f + w t + q_vec x t)
        fx, fy, fz = specific_force_frd
        tx = 2.0 * (qy * fz - qz * fy)
        ty = 2.0 * (qz * fx - qx * fz)
        tz = 2.0 * (qx * fy - qy * fx)
        ax = fx + qw * tx + (qy * tz - qz * ty)
        ay = fy + qw * ty + (qz * tx - qx * tz)
        az = fz + qw * tz + (qx * ty - qy * tx) + self.g
        p, v = self.p_ned, self.v_ned
        h = 0.5 * dt * dt
        self.p_ned = [p[0] + v[0] * dt + ax * h, p[1] + v[1] * dt + ay * h, p[2] + v[2] * dt + az * h]
        self.v_ned = [v[0] + ax * dt, v[1] + ay * dt, v[2] + az * dt]
        self.t_s = t_s

    def correct(self, odo: VehicleState) -> None:
        """Correct with one odometry sample (position, velocity, attitude in NED)."""
        self.correct_floats(
            odo.t_s, _floats(odo.p_ned), _floats(odo.v_ned), _floats(odo.q_wxyz), _floats(odo.omega_frd)
        )

    def correct_floats(self, t_s: float, p_ned: list, v_ned: list, q_wxyz, omega_frd: list) -> None:
        """:meth:`correct` with the sample given as its time and lists of floats (the filter
        may keep ``p_ned``, ``v_ned``, ``omega_frd``: pass lists the caller will not modify)."""
        if not self.initialized:
            self.p_ned = p_ned
            self.v_ned = v_ned
            self.q_wxyz = tuple(quat_normalize(q_wxyz).tolist())
            self.omega_frd = omega_frd
            self.initialized = True
            self.t_s = t_s
            self._t_odo = t_s
            return
        dt = t_s - (self._t_odo if self._t_odo is not None else t_s)
        self._t_odo = t_s
        k00, k01, k10, k11 = self._k
        p, v = self.p_ned, self.v_ned
        mp, mv = p_ned, v_ned
        e0, e1, e2 = mp[0] - p[0], mp[1] - p[1], mp[2] - p[2]
        f0, f1, f2 = mv[0] - v[0], mv[1] - v[1], mv[2] - v[2]
        self.p_ned = [p[0] + (k00 * e0 + k01 * f0), p[1] + (k00 * e1 + k01 * f1), p[2] + (k00 * e2 + k01 * f2)]
        self.v_ned = [v[0] + (k10 * e0 + k11 * f0), v[1] + (k10 * e1 + k11 * f1), v[2] + (k10 * e2 + k11 * f2)]
        # Attitude: move a fraction of the way to the measurement, qe = conj(q) * q_meas.
        pw, px, py, pz = self.q_wxyz
        mw, mx, my, mz = q_wxyz
        px, py, pz = -px, -py, -pz
        ew = pw * mw - px * mx - py * my - pz * mz
        ex = pw * mx + px * mw + py * mz - pz * my
        ey = pw * my - px * mz + py * mw + pz * mx
        ez = pw * mz + px * my - py * mx + pz * mw
        if ew < 0.0:
            ex, ey, ez = -ex, -ey, -ez
        k = min(1.0, max(dt, self._min_dt_odo) / self.params.attitude_tau)
        # Small-angle fraction of the error rotation: q * (1, k qe_vec), renormalised.
        dx, dy, dz = k * ex, k * ey, k * ez
        pw, px, py, pz = self.q_wxyz
        qw = pw - px * dx - py * dy - pz * dz
        qx = pw * dx + px + py * dz - pz * dy
        qy = pw * dy - px * dz + py + pz * dx
        qz = pw * dz + px * dy - py * dx + pz
        n = _norm4(qw, qx, qy, qz)
        if not (n > 0.0 and math.isfinite(n)):
            raise ValueError(f"cannot normalize quaternion {[qw, qx, qy, qz]}")
        if qw < 0.0:
            n = -n
        self.q_wxyz = (qw / n, qx / n, qy / n, qz / n)
        if self._t_imu is None:
            self.omega_frd = omega_frd
        self.t_s = max(self.t_s, t_s)

    def state(self) -> VehicleState:
        return VehicleState(self.t_s, np.array(self.p_ned), np.array(self.v_ned), np.array(self.q_wxyz),
                            np.array(self.omega_frd))


def _floats(x) -> list:
    """A short vector as a list of Python floats (numpy's ``tolist`` is the cheap path)."""
    return x.tolist() if type(x) is np.ndarray else [float(v) for v in x]


def _norm4(w: float, x: float, y: float, z: float) -> float:
    """Euclidean norm of a quaternion."""
    return math.sqrt(w * w + x * x + y * y + z * z)
