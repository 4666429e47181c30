"""Kalman filter estimating the disturbance torque on the vehicle from gyro data.

Thesis section 2-4: the torque due to the arm (and whatever the environment applies at
the end effector) is estimated with a discrete Kalman filter and fed to the inner loop
(``tau_hat`` of Eq. 5).

State ``x = [omega_frd (3) rad/s, tau_d_frd (3) N m]``. Process model (Euler on Eq. 2)::

    omega_{k+1} = omega_k + dt J^-1 (T_k + tau_known_k - omega_k x J omega_k + tau_d_k)
    tau_d_{k+1} = tau_d_k + w_k            (random walk)

The known torques (rotor torque ``T``, optional feedforward ``tau_known``) and the
gyroscopic term, evaluated at the current estimate, enter as ``B u`` with ``B = [J^-1; 0]``
and ``u = dt (T + tau_known - omega_hat x J omega_hat)``. Measurement: the gyro,
``z = omega + v``, ``v ~ N(0, gyro_noise_std^2 I)``.

Process noise is the exact discretisation of a continuous white ``tau_d_dot`` with
spectral density ``torque_noise_density^2`` ((N m)^2/s) plus white noise on
``omega_dot`` of density ``rate_noise_density^2`` ((rad/s)^2/s) for model error::

    Q = q^2 [[dt^3/3 J^-1 J^-T, dt^2/2 J^-1], [dt^2/2 J^-T, dt I]] + diag(s^2 dt I, 0)

``F`` and ``Q`` depend on ``dt``; they are rebuilt only when ``dt`` differs from the one
they were built for by more than ``dt_tolerance`` (relative). ``u`` always uses the true
``dt``.

Deviation from the thesis (optional, on by default): the rotors do not produce a commanded
torque instantly. With ``actuator_time_constant > 0`` the commanded torque passes through
a first-order lag (the motors' time constant) before it enters the model; without it the
filter reads the lag as a spurious disturbance during every manoeuvre. The lag is a
deterministic input filter, not a filter state.

Timing convention: :meth:`TorqueKalmanFilter.update` is called once per inner tick with the
gyro sample taken now and the torque command that was applied during the interval ``dt``
that just ended (the previous tick's achieved mixer torque), before the attitude law runs.

Bad gyro samples: a non-finite ``omega_meas_frd`` is skipped - the filter predicts only,
the result has ``measurement_rejected=True`` and a zero innovation, and the counter in
:meth:`status` increments - so one NaN from a sensor never poisons the state. Non-finite
torques or ``dt`` are caller errors and raise ``ValueError`` before any state changes.

Backends: ``"filterpy"`` (primary: ``filterpy.kalman.KalmanFilter``, with a closed-form
3x3 inverse plugged into its ``inv`` hook) and ``"numpy"`` (fallback: the same equations
written directly against the structure ``H = [I 0]``, state kept as floats, covariance
update ``P - K H P`` symmetrised instead of filterpy's Joseph form, which is the same for
the optimal gain; with a diagonal inertia, as in ``config/vehicle.yaml``, every matrix is
block-diagonal per axis and it runs three exact 2-state filters in plain floats, ~3x faster
than filterpy). All give the same estimates to rounding (tested).

Pure: no I/O, clocks, globals or logging.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..vectors import as_floats
from .param_table import param, read, section_dataclass

# filterpy is imported where the filterpy backend is built: importing it pulls in scipy,
# about 1 s of start-up in every process that only needs the numpy backend.

__all__ = ["TorqueKFParams", "TorqueEstimate", "TorqueKFStatus", "TorqueKalmanFilter"]

BACKENDS = tuple(sorted(param("torque_kf", "backend").choices))


@dataclass(frozen=True, slots=True)
@section_dataclass("torque_kf")
class TorqueKFParams:
    """Noise model and options of the torque Kalman filter (SI units).

    ``gyro_noise_std`` rad/s: standard deviation of one gyro sample (default 0.005).
    ``torque_noise_density`` N m/sqrt(s): random-walk density of the disturbance torque;
    sets how fast the estimate follows a change (default 0.02: on the default vehicle at
    500 Hz with 0.005 rad/s gyro noise and a 10% inertia error, a 0.5 N m step is tracked
    to 0.03 N m in ~0.1 s; estimate noise ~0.0015 N m RMS).
    ``rate_noise_density`` rad/s/sqrt(s): process noise on the rate model (default 0.02).
    ``initial_rate_std`` rad/s, ``initial_torque_std`` N m: initial standard deviations
    (defaults 0.1, 0.5).
    ``actuator_time_constant`` s: first-order lag from commanded to produced torque; set it
    to the motors' time constant (default 0.02 = ``config/vehicle.yaml``), 0 for none.
    ``dt_tolerance``: relative change of ``dt`` that triggers a rebuild of F and Q
    (default 0.01).
    ``backend``: ``"filterpy"`` (default) or ``"numpy"``.
    """

    gyro_noise_std: float
    torque_noise_density: float
    rate_noise_density: float
    initial_rate_std: float
    initial_torque_std: float
    actuator_time_constant: float
    dt_tolerance: float
    backend: str

    def __post_init__(self):
        for name in ("gyro_noise_std", "torque_noise_density", "initial_rate_std", "initial_torque_std"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {v}")
            object.__setattr__(self, name, v)
        for name in ("rate_noise_density", "actuator_time_constant", "dt_tolerance"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")
            object.__setattr__(self, name, v)
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {', '.join(BACKENDS)}; got {self.backend!r}")

    @classmethod
    def from_reader(cls, reader) -> TorqueKFParams:
        """Read the fields above (same names, all optional; declared in
        :mod:`uam_fc.control.param_table`) from a :class:`uam_fc.config.Reader`; unknown
        keys and bad values raise ``ConfigError``."""
        return read(reader, "torque_kf", cls)


@dataclass(frozen=True, slots=True)
class TorqueEstimate:
    """Output of :meth:`TorqueKalmanFilter.update`.

    ``tau_hat_frd`` (3,) N m: estimated disturbance torque (feed to Eq. 5's ``tau_hat``).
    ``omega_hat_frd`` (3,) rad/s: filtered body rate.
    ``innovation`` (3,) rad/s: gyro minus predicted rate (zeros if the sample was rejected).
    ``measurement_rejected``: the gyro sample was non-finite and was skipped.
    """

    tau_hat_frd: np.ndarray
    omega_hat_frd: np.ndarray
    innovation: np.ndarray
    measurement_rejected: bool = False


@dataclass(frozen=True, slots=True)
class TorqueKFStatus:
    """Internals: estimates, their standard deviations (sqrt of the covariance diagonal),
    the last innovation, the torque the actuator-lag model says the rotors produced
    (``tau_rotor_frd``, N m), the ``dt`` F and Q were built for, update and rejection
    counts since reset."""

    tau_hat_frd: np.ndarray
    omega_hat_frd: np.ndarray
    tau_std_frd: np.ndarray
    omega_std_frd: np.ndarray
    innovation: np.ndarray
    tau_rotor_frd: np.ndarray
    dt_model: float | None
    updates: int
    rejected: int


def _inv3(S: np.ndarray) -> np.ndarray:
    """Closed-form inverse of a 3x3 matrix (np.linalg.inv costs ~9 us here, this ~2 us)."""
    (a, b, c), (d, e, f), (g, h, i) = S.tolist()
    A, B, C = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * A + b * B + c * C
    if not (det != 0.0 and math.isfinite(det)):
        raise np.linalg.LinAlgError("singular innovation covariance")
    k = 1.0 / det
    return np.array(
        (
            (A * k, (c * h - b * i) * k, (b * f - c * e) * k),
            (B * k, (a * i - c * g) * k, (c * d - a * f) * k),
            (C * k, (b * g - a * h) * k, (a * e - b * d) * k),
        )
    )


class TorqueKalmanFilter:
    """Disturbance-torque Kalman filter on the vehicle's rotational dynamics (Eq. 2).

    ``inertia_frd``: the vehicle inertia the filter assumes, kg m^2 about the CoM in FRD,
    a 3x3 symmetric positive definite matrix or its diagonal (3,).
    """

    def __init__(self, params: TorqueKFParams | None, inertia_frd):
        self.params = params if params is not None else TorqueKFParams()
        if inertia_frd is None:
            raise ValueError("inertia_frd is required (kg m^2, 3x3 or diagonal)")
        J = np.asarray(inertia_frd, dtype=float)
        if J.shape == (3,):
            J = np.diag(J)
        if J.shape != (3, 3) or not np.all(np.isfinite(J)):
            raise ValueError(f"inertia_frd must be finite 3x3 or (3,), got {np.asarray(inertia_frd).tolist()}")
        if not np.allclose(J, J.T, rtol=0.0, atol=1e-12 * float(np.max(np.abs(J)))):
            raise ValueError(f"inertia_frd must be symmetric, got {J.tolist()}")
        if not np.linalg.eigvalsh(J)[0] > 0.0:
            raise ValueError(f"inertia_frd must be positive definite, got {J.tolist()}")
        self.inertia_frd = J
        self._J = J.tolist()
        self._Jinv = np.linalg.inv(J)
        self._Jinv_list = self._Jinv.tolist()
        B = np.zeros((6, 3))
        B[:3, :] = self._Jinv
        self._B = B
        p = self.params
        self._R = np.eye(3) * p.gyro_noise_std**2
        self._r = float(self._R[0, 0])  # gyro variance as a Python float for the per-axis step
        self._H = np.hstack((np.eye(3), np.zeros((3, 3))))
        self._I6 = np.eye(6)
        self._use_filterpy = p.backend == "filterpy"
        # With a diagonal inertia every matrix of the filter is block-diagonal per axis, so
        # the numpy backend runs three exact 2-state filters in plain floats.
        self._per_axis = not self._use_filterpy and bool(np.all(J == np.diag(np.diag(J))))
        self.reset()

    @property
    def per_axis(self) -> bool:
        """The numpy backend with a diagonal inertia runs three 2-state filters in plain
        floats instead of one 6-state filter in matrices."""
        return self._per_axis

    def set_params(self, params: TorqueKFParams) -> None:
        """New noise model, actuator lag and ``dt_tolerance`` from the next :meth:`update` on.

        The estimate ``x``, its covariance ``P``, the actuator-lag state and the counters are
        kept; ``R`` and (if already built) ``F``/``Q`` are rebuilt from the new noise
        densities. The backend is fixed at construction: a different ``backend`` is ignored
        (the running one is kept and stays in :attr:`params`). ``initial_*_std`` take
        effect at the next :meth:`reset`.
        """
        if not isinstance(params, TorqueKFParams):
            raise TypeError(f"params must be TorqueKFParams, got {type(params).__name__}")
        if params.backend != self.params.backend:
            params = dataclasses.replace(params, backend=self.params.backend)
        R = np.eye(3) * params.gyro_noise_std**2
        self.params = params
        self._R = R
        self._r = float(R[0, 0])
        if self._use_filterpy:
            self._kf.R = R
        if self._dt_model is not None:
            self._build(self._dt_model)

    # -- lifecycle ---------------------------------------------------------------------
    def reset(self) -> None:
        """Zero the estimates, restore the initial covariance and forget the lag state."""
        p = self.params
        P0 = np.diag([p.initial_rate_std**2] * 3 + [p.initial_torque_std**2] * 3)
        self._dt_model: float | None = None
        self._F = self._I6.copy()
        self._Q = np.zeros((6, 6))
        if self._use_filterpy:
            from filterpy.kalman import KalmanFilter

            kf = KalmanFilter(dim_x=6, dim_z=3, dim_u=3)
            kf.B = self._B
            kf.H = self._H
            kf.R = self._R
            kf.P = P0
            kf.inv = _inv3
            self._kf = kf
        else:
            self._x = [0.0] * 6  # plain floats: the state update is cheaper without numpy
            self._P = P0
            # per-axis covariances [p_ww, p_wt, p_tt] (used when the inertia is diagonal)
            self._Pax = [[p.initial_rate_std**2, 0.0, p.initial_torque_std**2] for _ in range(3)]
        self._tau_rotor = [0.0, 0.0, 0.0]
        self._innovation = (0.0, 0.0, 0.0)
        self._updates = 0
        self._rejected = 0

    def status(self) -> TorqueKFStatus:
        x, P = self._state()
        sd = np.sqrt(np.diag(P))
        return TorqueKFStatus(
            x[3:6].copy(),
            x[0:3].copy(),
            sd[3:6],
            sd[0:3],
            np.array(self._innovation),
            np.array(self._tau_rotor),
            self._dt_model,
            self._updates,
            self._rejected,
        )

    def _state(self) -> tuple[np.ndarray, np.ndarray]:
        if self._use_filterpy:
            return self._kf.x[:, 0], self._kf.P
        if self._per_axis:
            P = np.zeros((6, 6))
            for i, (pww, pwt, ptt) in enumerate(self._Pax):
                P[i, i], P[i, i + 3], P[i + 3, i], P[i + 3, i + 3] = pww, pwt, pwt, ptt
            return np.array(self._x), P
        return np.array(self._x), self._P

    # -- model -------------------------------------------------------------------------
    def _build(self, dt: float) -> None:
        p = self.params
        Ji = self._Jinv
        F = self._I6.copy()
        F[:3, 3:] = dt * Ji
        q2 = p.torque_noise_density**2
        Q = np.empty((6, 6))
        Q[:3, :3] = q2 * dt**3 / 3.0 * (Ji @ Ji.T) + (p.rate_noise_density**2 * dt) * np.eye(3)
        Q[:3, 3:] = q2 * dt**2 / 2.0 * Ji
        Q[3:, :3] = Q[:3, 3:].T
        Q[3:, 3:] = q2 * dt * np.eye(3)
        self._F, self._FT, self._Q = F, F.T.copy(), Q
        # per-axis (diagonal inertia): F block dt/J_i, Q entries - as Python floats: numpy
        # scalars would turn the whole per-axis filter (state and covariance) into numpy
        # scalar arithmetic, the same IEEE operations at several times the cost
        self._Fax = [(float(F[i, i + 3]), float(Q[i, i]), float(Q[i, i + 3]), float(Q[i + 3, i + 3])) for i in range(3)]
        self._dt_model = dt
        if self._use_filterpy:
            self._kf.F = F
            self._kf.Q = Q

    # -- the tick ----------------------------------------------------------------------
    def update(self, omega_meas_frd, torque_cmd_frd, dt: float, tau_known_frd=None) -> TorqueEstimate:
        tau_hat, omega_hat, innov, rejected = self._update(omega_meas_frd, torque_cmd_frd, dt, tau_known_frd)
        return TorqueEstimate(np.array(tau_hat), np.array(omega_hat), np.array(innov), rejected)

    def update_floats(self, omega_meas_frd, torque_cmd_frd, dt: float, tau_known_frd=None) -> list:
        """:meth:`update` for the control tick: the estimate ``tau_hat_frd`` as a list of
        floats, no result object (the same filter step; :meth:`status` is unchanged). The
        vectors are sequences of Python floats of length 3, checked once where they entered
        the controller; the finiteness checks stay."""
        return self._update(omega_meas_frd, torque_cmd_frd, dt, tau_known_frd, True)[0]

    def _update(self, omega_meas_frd, torque_cmd_frd, dt: float, tau_known_frd, floats_given: bool = False):
        """Predict over the last interval with the known torques, then correct with the gyro.

        ``omega_meas_frd`` (3,) rad/s: gyro sample now (non-finite -> skipped, see module).
        ``torque_cmd_frd`` (3,) N m: rotor torque commanded during the interval that just
        ended (pass the mixer's achieved torque, so saturation is not read as disturbance).
        ``dt`` s (> 0): length of that interval. ``tau_known_frd`` (3,) N m: optional known
        external torque (e.g. the RNEA arm reaction used as feedforward); the estimate is
        then only the unknown remainder.
        """
        dt = float(dt)
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be finite and > 0 s, got {dt}")
        tx, ty, tz = torque_cmd_frd if floats_given else as_floats(torque_cmd_frd, 3, "torque_cmd_frd")
        if tau_known_frd is None:
            kx = ky = kz = 0.0
        else:
            kx, ky, kz = tau_known_frd if floats_given else as_floats(tau_known_frd, 3, "tau_known_frd")
        if not math.isfinite(tx + ty + tz + kx + ky + kz):
            raise ValueError(
                f"torques must be finite, got torque_cmd_frd={list(torque_cmd_frd)}, tau_known_frd={tau_known_frd}"
            )
        z = omega_meas_frd if floats_given else as_floats(omega_meas_frd, 3, "omega_meas_frd")
        rejected = not math.isfinite(z[0] + z[1] + z[2])

        params = self.params
        dtm = self._dt_model
        if dtm is None or abs(dt - dtm) > params.dt_tolerance * dtm:
            self._build(dt)

        # Rotor torque averaged over the interval through the first-order actuator lag.
        tau_m = params.actuator_time_constant
        ar = self._tau_rotor
        if tau_m > 0.0:
            a = math.exp(-dt / tau_m)
            w_avg = (1.0 - a) * tau_m / dt
            ux = tx + (ar[0] - tx) * w_avg
            uy = ty + (ar[1] - ty) * w_avg
            uz = tz + (ar[2] - tz) * w_avg
            ar[0], ar[1], ar[2] = tx + (ar[0] - tx) * a, ty + (ar[1] - ty) * a, tz + (ar[2] - tz) * a
        else:
            ux, uy, uz = tx, ty, tz
            ar[0], ar[1], ar[2] = tx, ty, tz

        # Gyroscopic term from the current rate estimate, plain floats (np.cross is slow here).
        if self._use_filterpy:
            wx, wy, wz = self._kf.x[0:3, 0].tolist()
        else:
            wx, wy, wz = self._x[0:3]
        (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = self._J
        hx = j00 * wx + j01 * wy + j02 * wz
        hy = j10 * wx + j11 * wy + j12 * wz
        hz = j20 * wx + j21 * wy + j22 * wz
        ux = dt * (ux + kx - (wy * hz - wz * hy))
        uy = dt * (uy + ky - (wz * hx - wx * hz))
        uz = dt * (uz + kz - (wx * hy - wy * hx))

        if self._use_filterpy:
            tau_hat, omega_hat, innov = self._step_filterpy(ux, uy, uz, None if rejected else z)
        elif self._per_axis:
            tau_hat, omega_hat, innov = self._step_per_axis(ux, uy, uz, None if rejected else z)
        else:
            tau_hat, omega_hat, innov = self._step_numpy(ux, uy, uz, None if rejected else z)
        self._innovation = innov
        self._updates += 1
        if rejected:
            self._rejected += 1
        return tau_hat, omega_hat, innov, rejected

    def _step_filterpy(self, ux: float, uy: float, uz: float, z):
        kf = self._kf
        kf.predict(u=np.array(((ux,), (uy,), (uz,))))
        if z is None:
            innov = (0.0, 0.0, 0.0)
        else:
            # passing H skips filterpy's reshape of z (z is already a column)
            kf.update(np.array(((z[0],), (z[1],), (z[2],))), H=self._H)
            innov = tuple(kf.y[:, 0].tolist())
        x = kf.x[:, 0]
        return x[3:6].tolist(), x[0:3].tolist(), innov

    def _step_per_axis(self, ux: float, uy: float, uz: float, z):
        # Same equations as _step_numpy for J = diag(J_i): per axis the state is (w, t),
        # F = [[1, a], [0, 1]] with a = dt_model / J_i, B u = u / J_i, H = [1, 0].
        x = self._x
        r = self._r
        innov = [0.0, 0.0, 0.0]
        Jinv = self._Jinv_list
        for i, u, (a, q11, q12, q22), P in zip((0, 1, 2), (ux, uy, uz), self._Fax, self._Pax):
            pww, pwt, ptt = P
            t = x[i + 3]
            w = x[i] + a * t + Jinv[i][i] * u
            pww = pww + 2.0 * a * pwt + a * a * ptt + q11
            pwt = pwt + a * ptt + q12
            ptt = ptt + q22
            if z is not None:
                y = z[i] - w
                s = 1.0 / (pww + r)
                k1, k2 = pww * s, pwt * s
                w += k1 * y
                t += k2 * y
                ptt -= k2 * pwt
                pww -= k1 * pww
                pwt -= k1 * pwt
                innov[i] = y
            x[i], x[i + 3] = w, t
            P[0], P[1], P[2] = pww, pwt, ptt
        return x[3:6], x[0:3], tuple(innov)

    def _step_numpy(self, ux: float, uy: float, uz: float, z):
        # x = F x + B u with F = [[I, dt_model J^-1], [0, I]], B = [J^-1; 0], in floats
        w0, w1, w2, t0, t1, t2 = self._x
        (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = self._Jinv_list
        d = self._dt_model
        v0, v1, v2 = ux + d * t0, uy + d * t1, uz + d * t2
        w0 += a00 * v0 + a01 * v1 + a02 * v2
        w1 += a10 * v0 + a11 * v1 + a12 * v2
        w2 += a20 * v0 + a21 * v1 + a22 * v2
        P = self._F @ self._P @ self._FT + self._Q
        if z is None:
            innov = (0.0, 0.0, 0.0)
        else:
            innov = (z[0] - w0, z[1] - w1, z[2] - w2)
            PHT = P[:, 0:3]
            K = PHT @ _inv3(P[0:3, 0:3] + self._R)
            # P = (I - K H) P, symmetrised (filterpy's Joseph form costs four more products)
            P = P - K @ PHT.T
            P = 0.5 * (P + P.T)
            k = K.tolist()
            i0, i1, i2 = innov
            w0, w1, w2, t0, t1, t2 = (
                w0 + k[0][0] * i0 + k[0][1] * i1 + k[0][2] * i2,
                w1 + k[1][0] * i0 + k[1][1] * i1 + k[1][2] * i2,
                w2 + k[2][0] * i0 + k[2][1] * i1 + k[2][2] * i2,
                t0 + k[3][0] * i0 + k[3][1] * i1 + k[3][2] * i2,
                t1 + k[4][0] * i0 + k[4][1] * i1 + k[4][2] * i2,
                t2 + k[5][0] * i0 + k[5][1] * i1 + k[5][2] * i2,
            )
        self._x = [w0, w1, w2, t0, t1, t2]
        self._P = P
        return [t0, t1, t2], [w0, w1, w2], innov
