"""Tests of the disturbance-torque Kalman filter (uam_fc.control.torque_kf)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uam_fc.config import ConfigError, Reader
from uam_fc.control.attitude import AttitudeController
from uam_fc.control.torque_kf import TorqueEstimate, TorqueKalmanFilter, TorqueKFParams
from uam_fc.geometry import quat_integrate

J_NOM = np.diag([0.029, 0.029, 0.055])
DT = 0.002  # 500 Hz inner loop
SIGMA = 0.005  # gyro noise, rad/s per sample
D_STEP = np.array([0.5, -0.3, 0.1])


def _cross(a, b):
    return np.array((a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]))


def run(
    kf,
    *,
    J_true=J_NOM,
    T=1.5,
    dt=DT,
    seed=0,
    noise=SIGMA,
    lag=0.02,
    disturbance=lambda t: np.zeros(3),
    closed_loop=True,
    command=None,
    tell_command=True,
    tau_known=None,
    omega0=(0.0, 0.0, 0.0),
    nan_every=0,
    dt_jitter=0.0,
):
    """Rigid body J_true wdot = -w x J_true w + tau_rotor + d(t), rotor torque a first-order lag
    (``lag`` s) of the command. Per tick: gyro sample (+ noise) -> kf.update(sample, command of
    the interval that ended, dt) -> new command (attitude law holding level with tau_hat, or
    ``command(t)``) -> plant advances over the next dt. Returns t, tau_hat, disturbance, results."""
    rng = np.random.default_rng(seed)
    Jinv = np.linalg.inv(J_true)
    q = np.array([1.0, 0.0, 0.0, 0.0])
    q_d = q.copy()
    omega = np.array(omega0, float)
    tau_rotor = np.zeros(3)
    cmd = np.zeros(3)
    att = AttitudeController()
    ts, taus, dists, results = [], [], [], []
    t = 0.0
    k = 0
    h_dt = dt
    while t < T:
        # plant over the last interval with the command held
        sub = 4
        h = h_dt / sub
        d = disturbance(t)
        a = math.exp(-h / lag) if lag > 0 else 0.0
        for _ in range(sub):
            tau_rotor = cmd + (tau_rotor - cmd) * a
            wdot = Jinv @ (tau_rotor + d - _cross(omega, J_true @ omega))
            q = quat_integrate(q, omega + 0.5 * h * wdot, h)
            omega = omega + h * wdot
        t += h_dt
        k += 1
        z = omega + rng.normal(0.0, noise, 3)
        if nan_every and k % nan_every == 0:
            z[k % 3] = np.nan
        known = None if tau_known is None else tau_known(t)
        res = kf.update(z, cmd if tell_command else np.zeros(3), h_dt, tau_known_frd=known)
        results.append(res)
        ts.append(t)
        taus.append(res.tau_hat_frd)
        dists.append(disturbance(t))
        if closed_loop:
            cmd = att.update(q, res.omega_hat_frd, q_d, res.tau_hat_frd).torque_frd
        else:
            cmd = np.asarray(command(t), float)
        h_dt = dt * (1.0 + dt_jitter * (2.0 * rng.random() - 1.0))
    return np.array(ts), np.array(taus), np.array(dists), results


def _step(t0=0.2, d=D_STEP):
    return lambda t: d if t >= t0 else np.zeros(3)


# -- convergence ------------------------------------------------------------------------------
@pytest.mark.parametrize("mismatch", [1.1, 0.9])
@pytest.mark.parametrize("backend", ["filterpy", "numpy"])
def test_constant_torque_step_is_tracked_within_half_a_second(mismatch, backend):
    """0.005 rad/s gyro noise at 500 Hz, true inertia 10% off the filter's, closed loop."""
    kf = TorqueKalmanFilter(TorqueKFParams(backend=backend), J_NOM)
    t, tau, d, _ = run(kf, J_true=mismatch * J_NOM, disturbance=_step(0.2), T=1.5)
    err = np.abs(tau - d)
    assert np.max(err[(t >= 0.7)]) < 0.03
    assert np.max(err[(t > 0.2) & (t < 0.21)]) > 0.2  # it really was a step
    assert np.max(err[(t > 0.1) & (t < 0.2)]) < 0.03  # and nothing before it


def test_zero_disturbance_estimate_stays_near_zero():
    kf = TorqueKalmanFilter(TorqueKFParams(), J_NOM)
    t, tau, _, _ = run(kf, J_true=1.1 * J_NOM, T=3.0, seed=3)
    tail = tau[t > 0.2]
    rms = np.sqrt(np.mean(tail**2, axis=0))
    assert np.all(rms < 0.005), rms
    assert np.all(np.abs(np.mean(tail, axis=0)) < 0.002)


def test_estimate_follows_dt_jitter():
    kf = TorqueKalmanFilter(TorqueKFParams(), J_NOM)
    t, tau, d, _ = run(kf, disturbance=_step(0.2), T=1.5, dt_jitter=0.2, seed=5)
    assert np.max(np.abs(tau - d)[t >= 0.7]) < 0.03


# -- known inputs are not disturbance ----------------------------------------------------------
def _manoeuvre(t):
    return np.array(
        (
            0.5 * math.sin(2 * math.pi * 2.0 * t),
            0.4 * math.sin(2 * math.pi * 3.0 * t + 1.0),
            0.1 * math.sin(2 * math.pi * 1.5 * t),
        )
    )


def test_commanded_torque_is_not_mistaken_for_disturbance():
    kf = TorqueKalmanFilter(TorqueKFParams(), J_NOM)
    t, tau, _, _ = run(kf, closed_loop=False, command=_manoeuvre, T=2.0)
    told = np.sqrt(np.mean(tau[t > 0.2] ** 2, axis=0))
    kf = TorqueKalmanFilter(TorqueKFParams(), J_NOM)
    t, tau_hidden, _, _ = run(kf, closed_loop=False, command=_manoeuvre, T=2.0, tell_command=False)
    hidden = np.sqrt(np.mean(tau_hidden[t > 0.2] ** 2, axis=0))
    assert np.all(told < 0.01), told
    assert np.all(hidden > 0.05), hidden  # an uninformed filter would see it all as disturbance
    assert np.all(told < 0.1 * hidden)


def test_gyroscopic_torque_is_not_mistaken_for_disturbance():
    J = np.array([[0.029, 0.0, 0.001], [0.0, 0.031, 0.0], [0.001, 0.0, 0.055]])
    omega0 = (2.0, -1.0, 4.0)
    gyro = _cross(omega0, J @ np.array(omega0))
    assert np.linalg.norm(gyro) > 0.1  # a sizeable torque-free precession
    kf = TorqueKalmanFilter(TorqueKFParams(), J)
    t, tau, _, res = run(kf, J_true=J, closed_loop=False, command=lambda t: np.zeros(3), omega0=omega0, T=2.0)
    assert np.all(np.sqrt(np.mean(tau[t > 0.3] ** 2, axis=0)) < 0.005)
    assert np.linalg.norm(res[-1].omega_hat_frd) > 3.0  # still tumbling


def test_known_external_torque_feedforward_is_not_estimated():
    def ext(t):
        return np.array((0.4, -0.2 + 0.2 * math.sin(4.0 * t), 0.05))

    kf = TorqueKalmanFilter(TorqueKFParams(), J_NOM)
    t, tau, _, _ = run(kf, disturbance=ext, tau_known=ext, T=2.0)
    assert np.all(np.sqrt(np.mean(tau[t > 0.3] ** 2, axis=0)) < 0.005)
    # not told: the filter finds it - the constant parts closely, the 0.8 N m/s sine on y
    # with the lag of a random-walk model (~ rate * 2 zeta / bandwidth ~ 0.02 N m)
    kf = TorqueKalmanFilter(TorqueKFParams(), J_NOM)
    t, tau, d, _ = run(kf, disturbance=ext, T=2.0)
    err = np.abs(tau - d)[t > 0.5]
    assert np.max(err[:, [0, 2]]) < 0.01
    assert np.sqrt(np.mean(err[:, 1] ** 2)) < 0.03


def test_actuator_lag_model_removes_spurious_estimate():
    """With 20 ms motors, a filter that assumes instant torque reads the lag as disturbance."""
    errs = {}
    for lag in (0.02, 0.0):
        kf = TorqueKalmanFilter(TorqueKFParams(actuator_time_constant=lag), J_NOM)
        t, tau, _, _ = run(kf, closed_loop=False, command=_manoeuvre, lag=0.02, T=2.0)
        errs[lag] = np.sqrt(np.mean(tau[t > 0.2] ** 2))
    assert errs[0.02] < 0.01
    assert errs[0.0] > 4.0 * errs[0.02], errs
    # and with instant actuators the lag-free model is the right one
    kf = TorqueKalmanFilter(TorqueKFParams(actuator_time_constant=0.0), J_NOM)
    t, tau, _, _ = run(kf, closed_loop=False, command=_manoeuvre, lag=0.0, T=2.0)
    assert np.sqrt(np.mean(tau[t > 0.2] ** 2)) < 0.01


def test_innovation_is_gyro_noise_sized():
    kf = TorqueKalmanFilter(TorqueKFParams(), J_NOM)
    _, _, _, res = run(kf, closed_loop=False, command=_manoeuvre, T=2.0, seed=11)
    innov = np.array([r.innovation for r in res[100:]])
    rms = np.sqrt(np.mean(innov**2, axis=0))
    assert np.all((0.9 * SIGMA < rms) & (rms < 1.3 * SIGMA)), rms
    assert np.all(np.abs(innov.mean(axis=0)) < 0.2 * SIGMA)


# -- bad input --------------------------------------------------------------------------------
def test_nan_gyro_sample_is_skipped_and_does_not_poison_the_state():
    kf = TorqueKalmanFilter(TorqueKFParams(), J_NOM)
    t, tau, d, res = run(kf, disturbance=_step(0.2), T=1.5, nan_every=25)
    flagged = [r.measurement_rejected for r in res]
    assert sum(flagged) == len(res) // 25
    assert kf.status().rejected == sum(flagged)
    assert all(np.all(r.innovation == 0.0) for r, f in zip(res, flagged) if f)  # set to 0.0 when skipped
    assert np.all(np.isfinite(tau))
    assert np.all(np.isfinite(kf.status().tau_std_frd))
    assert np.max(np.abs(tau - d)[t >= 0.7]) < 0.03


def test_rejected_sample_is_a_pure_prediction():
    a = TorqueKalmanFilter(TorqueKFParams(), J_NOM)
    for _ in range(20):
        a.update(np.array([0.1, 0.0, -0.1]), np.array([0.05, 0.0, 0.0]), DT)
    before = a.status()
    res = a.update(np.array([np.nan, 0.0, 0.0]), np.array([0.05, 0.0, 0.0]), DT)
    after = a.status()
    assert res.measurement_rejected
    # torque estimate unchanged by a predict step (a random walk: F's torque rows are [0, I],
    # so the prediction copies it, exactly); its uncertainty grows
    np.testing.assert_allclose(after.tau_hat_frd, before.tau_hat_frd, atol=0.0)
    assert np.all(after.tau_std_frd > before.tau_std_frd)
    assert after.updates == before.updates + 1 and after.rejected == before.rejected + 1


@pytest.mark.parametrize("backend", ["filterpy", "numpy"])
def test_nonfinite_torque_or_bad_dt_raise_without_changing_state(backend):
    kf = TorqueKalmanFilter(TorqueKFParams(backend=backend), J_NOM)
    kf.update(np.array([0.1, 0.0, 0.0]), np.zeros(3), DT)
    before = kf.status()
    bad_calls = [
        (np.zeros(3), np.array([0.0, np.nan, 0.0]), DT, None),
        (np.zeros(3), np.zeros(3), DT, np.array([np.inf, 0.0, 0.0])),
        (np.zeros(3), np.zeros(3), 0.0, None),
        (np.zeros(3), np.zeros(3), -DT, None),
        (np.zeros(3), np.zeros(3), float("nan"), None),
        (np.zeros(4), np.zeros(3), DT, None),
        (np.zeros(3), np.zeros((3, 1)), DT, None),
    ]
    for z, tq, dt, known in bad_calls:
        with pytest.raises(ValueError):
            kf.update(z, tq, dt, tau_known_frd=known)
    after = kf.status()
    np.testing.assert_array_equal(after.tau_hat_frd, before.tau_hat_frd)
    np.testing.assert_array_equal(after.omega_hat_frd, before.omega_hat_frd)
    np.testing.assert_array_equal(after.tau_std_frd, before.tau_std_frd)
    assert after.updates == before.updates


@pytest.mark.parametrize(
    "inertia",
    [
        None,
        np.zeros(3),
        np.array([0.03, -0.01, 0.05]),
        np.array([[0.03, 0.01, 0], [0, 0.03, 0], [0, 0, 0.05]]),
        np.array([0.03, np.nan, 0.05]),
        np.zeros((2, 2)),
    ],
)
def test_invalid_inertia_raises(inertia):
    with pytest.raises(ValueError):
        TorqueKalmanFilter(TorqueKFParams(), inertia)


@pytest.mark.parametrize(
    "kw",
    [
        dict(gyro_noise_std=0.0),
        dict(torque_noise_density=-1.0),
        dict(actuator_time_constant=-0.01),
        dict(backend="scipy"),
        dict(initial_torque_std=float("nan")),
    ],
)
def test_invalid_params_raise(kw):
    with pytest.raises(ValueError):
        TorqueKFParams(**kw)


# -- backends, caching, lifecycle ---------------------------------------------------------------
@pytest.mark.parametrize(
    "J",
    [
        np.array([[0.029, 0.001, 0.0], [0.001, 0.031, 0.0005], [0.0, 0.0005, 0.055]]),  # 6x6 numpy path
        J_NOM,
    ],  # diagonal: three 2-state filters in floats
)
def test_filterpy_and_numpy_backends_agree(J):
    a = TorqueKalmanFilter(TorqueKFParams(backend="filterpy"), J)
    b = TorqueKalmanFilter(TorqueKFParams(backend="numpy"), J)
    rng = np.random.default_rng(1)
    worst = 0.0
    for k in range(2000):
        w = rng.normal(0.0, 0.5, 3)
        if k == 700:
            w[1] = np.nan
        tq = rng.normal(0.0, 0.3, 3)
        dt = DT * (1.0 + 0.3 * rng.random()) if k % 97 == 0 else DT
        ra = a.update(w, tq, dt, tau_known_frd=0.1 * tq)
        rb = b.update(w, tq, dt, tau_known_frd=0.1 * tq)
        assert ra.measurement_rejected == rb.measurement_rejected
        for x, y in (
            (ra.tau_hat_frd, rb.tau_hat_frd),
            (ra.omega_hat_frd, rb.omega_hat_frd),
            (ra.innovation, rb.innovation),
        ):
            worst = max(worst, float(np.max(np.abs(x - y))))
    assert worst < 1e-10
    sa, sb = a.status(), b.status()
    np.testing.assert_allclose(sa.tau_std_frd, sb.tau_std_frd, rtol=1e-9)
    np.testing.assert_allclose(sa.omega_std_frd, sb.omega_std_frd, rtol=1e-9)
    assert sa.rejected == sb.rejected == 1


def test_models_rebuilt_only_when_dt_changes_noticeably():
    kf = TorqueKalmanFilter(TorqueKFParams(dt_tolerance=0.01), J_NOM)
    assert kf.status().dt_model is None
    kf.update(np.zeros(3), np.zeros(3), DT)
    assert kf.status().dt_model == DT
    kf.update(np.zeros(3), np.zeros(3), DT * 1.005)  # within 1%: F and Q kept
    assert kf.status().dt_model == DT
    kf.update(np.zeros(3), np.zeros(3), DT * 1.05)
    assert kf.status().dt_model == DT * 1.05


def test_result_fields_and_reset():
    kf = TorqueKalmanFilter(TorqueKFParams(), J_NOM)
    res = kf.update(np.array([0.01, 0.0, 0.0]), np.array([0.1, 0.0, 0.0]), DT)
    assert isinstance(res, TorqueEstimate)
    assert res.tau_hat_frd.shape == res.omega_hat_frd.shape == res.innovation.shape == (3,)
    assert not res.measurement_rejected
    np.testing.assert_allclose(
        res.innovation[0], 0.01 - DT * 0.1 / 0.029 * (1 - 0.02 / DT * (1 - math.exp(-DT / 0.02))), rtol=1e-12
    )
    kf.update(np.array([0.5, 0.0, 0.0]), np.zeros(3), DT)
    st = kf.status()
    assert st.updates == 2 and np.any(st.tau_hat_frd != 0.0)
    kf.reset()
    st = kf.status()
    assert st.updates == 0 and st.rejected == 0 and st.dt_model is None
    np.testing.assert_array_equal(st.tau_hat_frd, 0.0)
    np.testing.assert_array_equal(st.tau_rotor_frd, 0.0)
    np.testing.assert_allclose(st.tau_std_frd, TorqueKFParams().initial_torque_std)


def test_from_reader():
    p = TorqueKFParams.from_reader(Reader({"gyro_noise_std": 0.01, "backend": "numpy"}, "c.yaml", "torque_kf"))
    assert p.gyro_noise_std == 0.01 and p.backend == "numpy"
    assert TorqueKFParams.from_reader(Reader({}, "c.yaml", "torque_kf")) == TorqueKFParams()


@pytest.mark.parametrize(
    "data, match",
    [
        ({"gyro_noise": 0.01}, r"c.yaml: torque_kf: unknown key\(s\): gyro_noise"),
        ({"gyro_noise_std": 0.0}, r"torque_kf.gyro_noise_std: must be > 0"),
        ({"actuator_time_constant": 2.0}, r"torque_kf.actuator_time_constant: must be <= 1"),
        ({"backend": "scipy"}, r"torque_kf.backend: must be one of filterpy, numpy"),
    ],
)
def test_from_reader_rejects_with_key_path(data, match):
    with pytest.raises(ConfigError, match=match):
        TorqueKFParams.from_reader(Reader(data, "c.yaml", "torque_kf"))
