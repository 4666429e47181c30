"""Navigation filter: pose, velocity and IMU biases from late odometry, gyro and accelerometer.

Why: the end effector is steered by inverse kinematics through the vehicle's pose, so
raw odometry noise (1 mm, 0.1 deg) passes straight into the tool position and the contact
force; visual-inertial odometry arrives late (25-60 ms) and the IMU has biases. This
filter predicts with the IMU at the inner-loop rate and corrects with odometry. It is an
error-state filter with constant (steady-state) gains, written in plain floats so that a
predict costs a few microseconds:

* prediction (every IMU sample): attitude by the bias-corrected gyro on the manifold;
  per NED axis ``p += v dt + a dt^2/2``, ``v += a dt`` with ``a = R(q) (f_imu - b_a) + g``;
* position/velocity/accelerometer bias: the steady-state Kalman gain of the per-axis
  model ``(p, v, b)`` measured in ``p`` and ``v`` every ``1/odometry_rate`` (computed once
  from the noise parameters; with ``bias_estimation`` off the 2-state model ``(p, v)``,
  exactly the filter without biases). The bias correction is found in NED and rotated
  into FRD, where the bias lives;
* attitude and gyro bias: a complementary filter with an integral term (Mahony's). The
  attitude moves a fraction ``dt/attitude_tau`` of the way to the odometry (``dt`` the
  interval since the previous sample, between ``1/odometry_rate`` and twice that: a sample
  after a dropout gets no more weight than any other); the gyro bias
  integrates the body-frame error with the continuous steady-state Kalman bias gain
  ``k_i = gyro_bias_noise / (attitude_noise sqrt(dt_odo))`` of the model
  ``theta' = omega - b``, ``b' = w`` measured in ``theta``.

Late odometry (``delay_compensation``): a sample measured at ``t_m`` before the state's
time is compared with the state stored at ``t_m`` in a :class:`~uam_fc.nav_history.NavHistory`
(the newest entry at or before ``t_m``, its position extrapolated by its velocity over the
rest, under one IMU period). The resulting error-state correction is applied to the
current state carried forward over ``tau = t_state - t_m``: ``dp + dv tau`` and ``dv``, and
the attitude correction as a rotation in NED (left-multiplied). Why not re-propagate the
stored IMU samples: the error dynamics over ``tau`` are, to first order, exactly this
transport (a position/velocity error propagates as a double integrator; a world-frame
attitude error is invariant under gyro propagation), re-propagating 12-30 IMU samples
would cost 10-30x more per correction, and what is left out (the attitude error's and the
bias correction's effect on the acceleration over ``tau``) is ~1e-4 m/s over 60 ms. The
corrections applied after an entry was stored are kept in running sums (the entry stores
their values when it was written), so the state at ``t_m`` includes them without rewriting
the history. Samples older than ``history_s`` or measured after ``now`` are counted
(``dropped_old``, ``dropped_future``) and dropped. Off: every sample is fused against the
current state, as if measured now.

Dropouts: the filter dead-reckons on the IMU; :meth:`NavFilter.odometry_age_s` is the age of
the newest fused odometry measurement and :meth:`NavFilter.lost` is true beyond
``dead_reckoning_s`` (the caller's failsafe acts on it).

Not estimated: IMU scale errors (they look like a slowly varying bias here).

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
from .nav_history import NavHistory
from .vectors import floats as _floats

__all__ = ["NavParams", "NavFilter", "steady_state_gain", "steady_state_gain_bias"]


@dataclass(frozen=True, slots=True)
@section_dataclass("nav")
class NavParams:
    """Noise model and switches of the navigation filter (SI).

    ``accel_noise`` (m/s^2): process noise of the acceleration input (sensor noise plus
    model error); ``position_noise`` (m), ``velocity_noise`` (m/s): odometry noise;
    ``odometry_rate`` (Hz) the nominal correction rate; ``attitude_tau`` (s) the
    complementary filter's time constant; ``delay_compensation``, ``bias_estimation``: the
    module docstring's switches; ``attitude_noise`` (rad) odometry attitude noise;
    ``gyro_bias_noise`` (rad/s/sqrt(s)), ``accel_bias_noise`` (m/s^2/sqrt(s)): the biases'
    random walks; ``history_s`` (s) the state history's span; ``dead_reckoning_s`` (s) the
    odometry age beyond which the navigation is lost.
    """

    accel_noise: float
    position_noise: float
    velocity_noise: float
    odometry_rate: float
    attitude_tau: float
    delay_compensation: bool
    bias_estimation: bool
    attitude_noise: float
    gyro_bias_noise: float
    accel_bias_noise: float
    history_s: float
    dead_reckoning_s: float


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


def steady_state_gain_bias(
    dt: float, accel_noise: float, pos_noise: float, vel_noise: float, bias_noise: float
) -> np.ndarray:
    """Steady-state Kalman gain (3x2) of ``(p, v, b)`` with ``v' = a_meas - b``, ``b`` a random
    walk of density ``bias_noise``, measured in p and v every ``dt`` (rows p, v, b)."""
    from scipy.linalg import solve_discrete_are  # scipy comes with filterpy

    F = np.array(((1.0, dt, -0.5 * dt * dt), (0.0, 1.0, -dt), (0.0, 0.0, 1.0)))
    G = np.array((0.5 * dt * dt, dt, 0.0))
    Q = np.outer(G, G) * accel_noise**2
    Q[2, 2] = bias_noise**2 * dt
    H = np.array(((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)))
    Rm = np.diag((pos_noise**2, vel_noise**2))
    P = solve_discrete_are(F.T, H.T, Q, Rm)  # a priori covariance
    return P @ H.T @ np.linalg.inv(H @ P @ H.T + Rm)


class NavFilter:
    """Fuses odometry and IMU into a smooth ``VehicleState``; see the module docstring.

    The state is kept as plain Python floats (``p_ned``, ``v_ned``, ``omega_frd``: 3-lists,
    ``q_wxyz``: a 4-tuple ``w, x, y, z``; ``gyro_bias_frd`` rad/s and ``accel_bias_frd``
    m/s^2: 3-lists), replaced (never mutated) on every update, so a caller may hold on to
    them for the rest of its tick: the flight controller reads them directly instead of
    building a :class:`VehicleState` every tick (docs/conventions.md, the hot-path rule). ``omega_frd`` is
    the bias-corrected gyro rate. Counters: ``dropped_old``, ``dropped_future`` (odometry
    samples dropped, module docstring).
    """

    def __init__(self, params: NavParams, gravity: float = 9.81, imu_dt_s: float = 0.002):
        self.g = float(gravity)
        self._imu_dt = float(imu_dt_s)
        self.params = params
        self._min_dt_odo = 1.0 / params.odometry_rate
        self._set_gains(params)
        self.history = NavHistory(params.history_s, self._imu_dt)
        self.reset()

    def _set_gains(self, params: NavParams) -> None:
        dt = 1.0 / params.odometry_rate
        if params.bias_estimation:
            K = steady_state_gain_bias(
                dt, params.accel_noise, params.position_noise, params.velocity_noise, params.accel_bias_noise
            )
            ki = params.gyro_bias_noise / (params.attitude_noise * math.sqrt(dt))
        else:
            K = steady_state_gain(dt, params.accel_noise, params.position_noise, params.velocity_noise)
            K = np.vstack((K, np.zeros((1, 2))))
            ki = 0.0
        k = tuple(float(v) for v in K.ravel())
        if not (all(math.isfinite(v) for v in k) and math.isfinite(ki)):
            raise ValueError(f"navigation gain is not finite for {params}")
        self.K = K
        self._k = k  # k00 k01 (p), k10 k11 (v), k20 k21 (accelerometer bias, NED)
        self._ki = ki
        self._delay = bool(params.delay_compensation)
        self._bias = bool(params.bias_estimation)

    def set_params(self, params: NavParams) -> None:
        """New noise model, switches and ``attitude_tau`` from the next sample on; the filter
        state (pose, velocity, rate, sample times, history) is kept and the gains recomputed;
        biases are kept (zeroed if ``bias_estimation`` goes off). ``odometry_rate`` and
        ``history_s`` are fixed at construction (the gain's sample interval, the history's
        size): a different value is ignored and the running one stays in :attr:`params`."""
        if not isinstance(params, NavParams):
            raise TypeError(f"params must be NavParams, got {type(params).__name__}")
        params = dataclasses.replace(params, odometry_rate=self.params.odometry_rate, history_s=self.params.history_s)
        if params.delay_compensation != self._delay:
            self.history.clear()  # entries from before a pause would stand for the present
        self._set_gains(params)
        self.params = params
        if not self._bias:
            self.gyro_bias_frd = [0.0, 0.0, 0.0]
            self.accel_bias_frd = [0.0, 0.0, 0.0]

    def reset(self) -> None:
        self.initialized = False
        self.t_s = 0.0
        self.p_ned = [0.0, 0.0, 0.0]
        self.v_ned = [0.0, 0.0, 0.0]
        self.q_wxyz = (1.0, 0.0, 0.0, 0.0)
        self.omega_frd = [0.0, 0.0, 0.0]
        self.gyro_bias_frd = [0.0, 0.0, 0.0]
        self.accel_bias_frd = [0.0, 0.0, 0.0]
        self._t_imu = None
        self._t_odo = None  # measurement time of the newest fused odometry sample
        # Running sums of the corrections (module docstring): position sum(dp - dv t_m),
        # velocity sum(dv), attitude sum of the NED half-angle vectors. Replaced, never mutated.
        self._corr = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        self.history.clear()
        self.dropped_old = 0
        self.dropped_future = 0

    # -- queries -------------------------------------------------------------------
    def odometry_age_s(self, now_s: float) -> float:
        """Seconds from the newest fused odometry measurement to ``now_s`` (inf if none yet).
        ``now_s`` on the samples' clock: the flight controller passes :attr:`t_s`, the newest
        IMU sample's time (in real time its tick clock is another clock than the plant's
        stamps; in lockstep and in process they differ by the IMU's latency)."""
        return math.inf if self._t_odo is None else now_s - self._t_odo

    def lost(self, now_s: float) -> bool:
        """Initialized, and the odometry older than ``dead_reckoning_s``: the IMU dead
        reckoning is past its horizon."""
        return self.initialized and now_s - self._t_odo > self.params.dead_reckoning_s

    # -- prediction ----------------------------------------------------------------
    def predict(self, imu: ImuSample) -> None:
        """Propagate with one IMU sample (gyro and specific force, FRD)."""
        self.predict_floats(imu.t_s, _floats(imu.omega_frd), _floats(imu.specific_force_frd))

    def predict_floats(self, t_s: float, omega_frd: list, specific_force_frd) -> None:
        """:meth:`predict` with the sample given as its time and two 3-lists of floats (the
        filter may keep ``omega_frd`` as its rate: pass a list the caller will not modify)."""
        if not self.initialized:
            return
        if self._bias:
            b = self.gyro_bias_frd
            w = [omega_frd[0] - b[0], omega_frd[1] - b[1], omega_frd[2] - b[2]]
            b = self.accel_bias_frd
            f = specific_force_frd
            fx, fy, fz = f[0] - b[0], f[1] - b[1], f[2] - b[2]
        else:
            w = omega_frd
            fx, fy, fz = specific_force_frd
        self.omega_frd = w
        if self._t_imu is None:
            self._t_imu = t_s
            return
        dt = t_s - self._t_imu
        self._t_imu = t_s
        if not (0.0 < dt <= 0.05):
            return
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
        q = (qw, qx, qy, qz)
        self.q_wxyz = q
        # a = R(q) f + g  (t = 2 q_vec x f; R f = f + w t + q_vec x t)
        tx = 2.0 * (qy * fz - qz * fy)
        ty = 2.0 * (qz * fx - qx * fz)
        tz = 2.0 * (qx * fy - qy * fx)
        ax = fx + qw * tx + (qy * tz - qz * ty)
        ay = fy + qw * ty + (qz * tx - qx * tz)
        az = fz + qw * tz + (qx * ty - qy * tx) + self.g
        p, v = self.p_ned, self.v_ned
        h = 0.5 * dt * dt
        p = [p[0] + v[0] * dt + ax * h, p[1] + v[1] * dt + ay * h, p[2] + v[2] * dt + az * h]
        v = [v[0] + ax * dt, v[1] + ay * dt, v[2] + az * dt]
        self.p_ned, self.v_ned = p, v
        self.t_s = t_s
        if self._delay:
            self.history.push((t_s, p, v, q, self._corr))

    # -- correction ----------------------------------------------------------------
    def correct(self, odo: VehicleState, now_s: float | None = None) -> None:
        """Correct with one odometry sample (position, velocity, attitude in NED) measured at
        ``odo.t_s``; ``now_s`` the caller's tick time (a sample measured after it is dropped;
        in real time, where the tick clock is the monotonic clock, it is never behind the
        plant's stamps)."""
        self.correct_floats(
            odo.t_s, _floats(odo.p_ned), _floats(odo.v_ned), _floats(odo.q_wxyz), _floats(odo.omega_frd), now_s
        )

    def correct_floats(
        self, t_s: float, p_ned: list, v_ned: list, q_wxyz, omega_frd: list, now_s: float | None = None
    ) -> None:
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
        tau = 0.0
        p, v, qm = self.p_ned, self.v_ned, self.q_wxyz  # the state the sample is compared with
        cA, cB, cT = self._corr
        if self._delay:
            if now_s is not None and t_s > now_s + 1e-9:
                self.dropped_future += 1
                return
            if t_s < self.t_s and self._t_imu is not None:
                e = self.history.at(t_s)
                if e is None:
                    self.dropped_old += 1
                    return
                te, pe, ve, qm, (eA, eB, eT) = e
                tau = self.t_s - t_s
                # the stored state at t_s, with the corrections applied since it was stored
                h = t_s - te
                b0, b1, b2 = cB[0] - eB[0], cB[1] - eB[1], cB[2] - eB[2]
                p = [
                    pe[0] + ve[0] * h + (cA[0] - eA[0]) + b0 * t_s,
                    pe[1] + ve[1] * h + (cA[1] - eA[1]) + b1 * t_s,
                    pe[2] + ve[2] * h + (cA[2] - eA[2]) + b2 * t_s,
                ]
                v = [ve[0] + b0, ve[1] + b1, ve[2] + b2]
                dx, dy, dz = cT[0] - eT[0], cT[1] - eT[1], cT[2] - eT[2]
                if dx != 0.0 or dy != 0.0 or dz != 0.0:
                    qm = _left_small(qm, dx, dy, dz)
        dt = t_s - (self._t_odo if self._t_odo is not None else t_s)
        self._t_odo = max(self._t_odo, t_s) if self._t_odo is not None else t_s
        k00, k01, k10, k11, k20, k21 = self._k
        mp, mv = p_ned, v_ned
        e0, e1, e2 = mp[0] - p[0], mp[1] - p[1], mp[2] - p[2]
        f0, f1, f2 = mv[0] - v[0], mv[1] - v[1], mv[2] - v[2]
        dp0, dp1, dp2 = k00 * e0 + k01 * f0, k00 * e1 + k01 * f1, k00 * e2 + k01 * f2
        dv0, dv1, dv2 = k10 * e0 + k11 * f0, k10 * e1 + k11 * f1, k10 * e2 + k11 * f2
        pc, vc = self.p_ned, self.v_ned
        if tau == 0.0:
            self.p_ned = [pc[0] + dp0, pc[1] + dp1, pc[2] + dp2]
        else:
            self.p_ned = [pc[0] + (dp0 + dv0 * tau), pc[1] + (dp1 + dv1 * tau), pc[2] + (dp2 + dv2 * tau)]
        self.v_ned = [vc[0] + dv0, vc[1] + dv1, vc[2] + dv2]
        # Attitude: the NED error rotation qe = q_meas * conj(q) (half-angle vector part).
        pw, px, py, pz = qm
        mw, mx, my, mz = q_wxyz
        ew = mw * pw + mx * px + my * py + mz * pz
        ex = -mw * px + mx * pw - my * pz + mz * py
        ey = -mw * py + mx * pz + my * pw - mz * px
        ez = -mw * pz - mx * py + my * px + mz * pw
        if ew < 0.0:
            ex, ey, ez = -ex, -ey, -ez
        # The fraction of the nominal interval, at most twice it: after a dropout the
        # gyro-propagated attitude is still good (bias estimated), and one noisy sample must
        # not replace it (with the interval since the last sample, 0.9 s would snap to it).
        dt_k = min(max(dt, self._min_dt_odo), 2.0 * self._min_dt_odo)
        k = min(1.0, dt_k / self.params.attitude_tau)
        dx, dy, dz = k * ex, k * ey, k * ez
        q = _left_small(self.q_wxyz, dx, dy, dz)
        if q[0] < 0.0:
            q = (-q[0], -q[1], -q[2], -q[3])
        self.q_wxyz = q
        if self._delay:
            t_m = t_s
            self._corr = (
                (cA[0] + dp0 - dv0 * t_m, cA[1] + dp1 - dv1 * t_m, cA[2] + dp2 - dv2 * t_m),
                (cB[0] + dv0, cB[1] + dv1, cB[2] + dv2),
                (cT[0] + dx, cT[1] + dy, cT[2] + dz),
            )
        if self._bias:
            # Accelerometer bias: its NED correction into FRD (R(q)^T), at the compared attitude.
            n0, n1, n2 = k20 * e0 + k21 * f0, k20 * e1 + k21 * f1, k20 * e2 + k21 * f2
            bx, by, bz = _rotate_inv(qm, n0, n1, n2)
            ba = self.accel_bias_frd
            self.accel_bias_frd = [ba[0] + bx, ba[1] + by, ba[2] + bz]
            # Gyro bias: b -= k_i dt e_body (angle = 2 x half-angle vector).
            gx, gy, gz = _rotate_inv(qm, ex, ey, ez)
            c = 2.0 * self._ki * dt_k
            bg = self.gyro_bias_frd
            self.gyro_bias_frd = [bg[0] - c * gx, bg[1] - c * gy, bg[2] - c * gz]
        if self._t_imu is None:
            self.omega_frd = omega_frd
        self.t_s = max(self.t_s, t_s)

    def state(self) -> VehicleState:
        return VehicleState(
            self.t_s, np.array(self.p_ned), np.array(self.v_ned), np.array(self.q_wxyz), np.array(self.omega_frd)
        )


def _left_small(q, dx: float, dy: float, dz: float) -> tuple:
    """``(1, d) * q`` renormalised: ``q`` turned by the small NED half-angle vector ``d``."""
    pw, px, py, pz = q
    qw = pw - dx * px - dy * py - dz * pz
    qx = px + dx * pw + dy * pz - dz * py
    qy = py + dy * pw + dz * px - dx * pz
    qz = pz + dz * pw + dx * py - dy * px
    n = _norm4(qw, qx, qy, qz)
    if not (n > 0.0 and math.isfinite(n)):
        raise ValueError(f"cannot normalize quaternion {[qw, qx, qy, qz]}")
    return (qw / n, qx / n, qy / n, qz / n)


def _rotate_inv(q, vx: float, vy: float, vz: float) -> tuple:
    """``R(q)^T v``: a NED vector in FRD."""
    w, x, y, z = q
    x, y, z = -x, -y, -z
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz), vz + w * tz + (x * ty - y * tx))


def _norm4(w: float, x: float, y: float, z: float) -> float:
    """Euclidean norm of a quaternion."""
    return math.sqrt(w * w + x * x + y * y + z * z)
