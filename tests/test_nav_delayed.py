"""The navigation filter with late odometry, IMU biases and dropouts (issue 15).

Synthetic truth: constant NED acceleration and a constant body rate; the IMU reads the
truth's specific force and rate plus biases; odometry is the truth at its measurement
time, delivered ``delay_s`` later. No sensor noise unless a test adds it: what is measured
is the filter's own error.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from uam_fc.control.params import load_controller
from uam_fc.geometry import quat_mul, quat_rotate
from uam_fc.nav import NavFilter, steady_state_gain
from uam_fc.nav_history import NavHistory

G = 9.81
DT = 0.002
BASE = load_controller().nav


def _exp_half(w, t):
    """Quaternion of the rotation by ``w t`` (rotation vector)."""
    a = np.asarray(w, dtype=float) * t
    ang = float(np.linalg.norm(a))
    if ang < 1e-15:
        return np.array((1.0, 0.0, 0.0, 0.0))
    return np.concatenate(([math.cos(ang / 2)], math.sin(ang / 2) * a / ang))


class Truth:
    """p = p0 + v0 t + a t^2 / 2 (NED), q = q0 * exp(w t) (constant FRD rate)."""

    def __init__(self, a_ned=(0.4, -0.2, 0.1), v0=(0.8, 0.3, -0.1), w_frd=(0.05, -0.04, 0.3)):
        self.a = np.array(a_ned)
        self.v0 = np.array(v0)
        self.p0 = np.array((1.0, -2.0, -1.5))
        self.w = np.array(w_frd)
        self.q0 = _exp_half((0.05, -0.03, 0.0), 1.0)

    def p(self, t):
        return self.p0 + self.v0 * t + 0.5 * self.a * t * t

    def v(self, t):
        return self.v0 + self.a * t

    def q(self, t):
        return quat_mul(self.q0, _exp_half(self.w, t))

    def specific_force_frd(self, t):
        q = self.q(t)
        qc = np.array((q[0], -q[1], -q[2], -q[3]))
        return quat_rotate(qc, self.a - np.array((0.0, 0.0, G)))


def fly(
    params,
    seconds,
    *,
    delay_s=0.04,
    odo_hz=30.0,
    gyro_bias=(0, 0, 0),
    accel_bias=(0, 0, 0),
    truth=None,
    gap=None,
    noise=0.0,
    seed=0,
):
    """Run the filter; returns (nav, times, position errors, per-tick bias estimates)."""
    truth = truth or Truth()
    nav = NavFilter(params, G, DT)
    rng = np.random.default_rng(seed)
    bg, ba = np.asarray(gyro_bias, dtype=float), np.asarray(accel_bias, dtype=float)
    n_odo = round(1.0 / (odo_hz * DT))
    pending = []
    ts, perr, gb, ab = [], [], [], []
    for i in range(int(round(seconds / DT)) + 1):
        t = i * DT
        if i % n_odo == 0 and not (gap is not None and gap[0] <= t < gap[1]):
            pending.append(t)
        w = (truth.w + bg).tolist()
        f = (truth.specific_force_frd(t) + ba).tolist()
        nav.predict_floats(t, w, f)
        while pending and pending[0] <= t - delay_s + 1e-9:
            tm = pending.pop(0)
            p = truth.p(tm) + noise * rng.standard_normal(3)
            nav.correct_floats(tm, p.tolist(), truth.v(tm).tolist(), truth.q(tm).tolist(), w, t)
        ts.append(t)
        perr.append(np.array(nav.p_ned) - truth.p(t))
        gb.append(list(nav.gyro_bias_frd))
        ab.append(list(nav.accel_bias_frd))
    return nav, np.array(ts), np.array(perr), np.array(gb), np.array(ab)


VIO = dataclasses.replace(BASE, odometry_rate=30.0, position_noise=0.003, velocity_noise=0.02)


def test_compensated_delay_error_is_much_smaller_than_uncompensated():
    p_on = dataclasses.replace(VIO, bias_estimation=False)
    p_off = dataclasses.replace(p_on, delay_compensation=False)
    _, t, e_on, _, _ = fly(p_on, 3.0, delay_s=0.04)
    _, _, e_off, _, _ = fly(p_off, 3.0, delay_s=0.04)
    late = t > 1.0
    rms_on = float(np.sqrt(np.mean(np.sum(e_on[late] ** 2, axis=1))))
    rms_off = float(np.sqrt(np.mean(np.sum(e_off[late] ** 2, axis=1))))
    # uncompensated: the pose lags by ~ |v| * 40 ms (|v| ~ 1-2 m/s: tens of mm)
    assert rms_off > 0.02
    assert rms_on < 0.02 * rms_off, (rms_on, rms_off)


def test_biases_converge():
    # gains that make the gyro bias converge within seconds (the defaults are slower for mocap)
    # (an accelerometer trusted more than the default accel_noise, which covers mocap's
    # model error, so that the accelerometer bias is observable within seconds)
    params = dataclasses.replace(
        VIO, attitude_noise=0.001, gyro_bias_noise=0.002, accel_noise=0.1, accel_bias_noise=0.05
    )
    bg, ba = np.array((0.005, -0.004, 0.003)), np.array((0.05, -0.04, 0.03))
    nav, t, e, gb, ab = fly(params, 9.0, delay_s=0.025, gyro_bias=bg, accel_bias=ba)

    def settle(est, true, tol):
        """The time from which every axis stays within ``tol`` of the truth."""
        bad = np.nonzero(np.max(np.abs(est - true), axis=1) > tol)[0]
        assert bad.size == 0 or bad[-1] + 1 < t.size, "not settled"
        return t[bad[-1] + 1] if bad.size else 0.0

    t_g = settle(gb, bg, 0.2 * np.max(np.abs(bg)))
    t_a = settle(ab, ba, 0.1 * np.max(np.abs(ba)))
    assert t_g < 7.0, t_g  # measured: 3.7 s to 20 %
    assert t_a < 4.0, t_a  # measured: 1.5 s to 10 %
    assert np.max(np.abs(e[t > 7.0])) < 1e-4
    # off: held at zero
    nav0, _, e0, gb0, ab0 = fly(
        dataclasses.replace(params, bias_estimation=False), 2.0, delay_s=0.025, gyro_bias=bg, accel_bias=ba
    )
    assert not gb0.any() and not ab0.any()


def test_dead_reckoning_over_a_dropout_and_the_horizon():
    params = dataclasses.replace(VIO, dead_reckoning_s=0.5)
    ba = np.array((0.05, -0.04, 0.03))
    nav, t, e, _, _ = fly(params, 6.0, delay_s=0.025, accel_bias=ba, gap=(5.0, 5.2))
    # 0.2 s without odometry (0.225 s since the last measurement), the accelerometer bias
    # partly estimated by then: within a few mm (measured: 1.3 mm)
    during = (t >= 5.0) & (t < 5.25)
    assert np.max(np.abs(e[during])) < 0.004
    assert not nav.lost(6.0)
    # a gap beyond the horizon: lost after dead_reckoning_s, odometry age on the clock
    nav, t, e, _, _ = fly(params, 3.0, delay_s=0.025, gap=(2.0, 10.0))
    t_last = nav.odometry_age_s(0.0)  # -(time of the newest fused measurement)
    assert -t_last < 2.0 and nav.odometry_age_s(2.4) == pytest.approx(2.4 + t_last, abs=1e-12)
    assert not nav.lost(-t_last + 0.5) and nav.lost(-t_last + 0.5 + DT)


def test_old_and_future_samples_are_dropped_and_counted():
    nav = NavFilter(dataclasses.replace(BASE, history_s=0.1), G, DT)
    truth = Truth()
    nav.correct_floats(0.0, truth.p(0).tolist(), truth.v(0).tolist(), truth.q(0).tolist(), [0.0] * 3, 0.0)
    for i in range(200):
        t = i * DT
        nav.predict_floats(t, truth.w.tolist(), truth.specific_force_frd(t).tolist())
    now = 199 * DT
    p_before = list(nav.p_ned)
    for tm in (now - 0.15, now + 0.01):  # older than the history, from the future
        nav.correct_floats(tm, (truth.p(tm) + 1.0).tolist(), truth.v(tm).tolist(), truth.q(tm).tolist(), [0.0] * 3, now)
    assert (nav.dropped_old, nav.dropped_future) == (1, 1)
    assert nav.p_ned == p_before  # nothing fused
    tm = now - 0.05  # inside the history: fused
    nav.correct_floats(tm, (truth.p(tm) + 0.01).tolist(), truth.v(tm).tolist(), truth.q(tm).tolist(), [0.0] * 3, now)
    assert (nav.dropped_old, nav.dropped_future) == (1, 1) and nav.p_ned != p_before


def test_history_ring_buffer():
    h = NavHistory(0.01, 0.002)  # capacity 7
    assert h.at(0.0) is None and len(h) == 0
    for i in range(20):
        h.push((i * 0.002, i))
    assert len(h) == h.capacity == 7
    assert h.at(1.0)[1] == 19  # after the newest: the newest
    assert h.at(19 * 0.002 - 0.003)[1] == 17  # the newest at or before
    assert h.at(19 * 0.002 - 0.011) is None  # beyond history_s
    assert h.oldest_t_s() == pytest.approx(19 * 0.002 - 0.01)


def test_zero_latency_without_biases_is_the_filter_without_history():
    """No latency, no biases: with and without delay compensation the same estimates (the
    history is never consulted), and the p/v gain is the 2-state steady-state gain of the
    filter before issue 15."""
    mocap = dataclasses.replace(BASE, bias_estimation=False)
    a = fly(mocap, 1.0, delay_s=0.0, odo_hz=250.0, noise=0.001)
    b = fly(dataclasses.replace(mocap, delay_compensation=False), 1.0, delay_s=0.0, odo_hz=250.0, noise=0.001)
    assert np.array_equal(a[2], b[2])  # same arithmetic on the same inputs: bit for bit
    nav = a[0]
    want = steady_state_gain(1.0 / mocap.odometry_rate, mocap.accel_noise, mocap.position_noise, mocap.velocity_noise)
    assert np.array_equal(nav.K[:2], want) and not nav.K[2].any()
    assert np.max(np.abs(a[2][a[1] > 0.5])) < 0.001  # the noise, filtered


def test_flight_controller_takes_the_biases_out_of_rate_and_specific_force(vehicle):
    from uam_fc.flight_controller import FlightController, Setpoints
    from uam_fc.messages import ImuSample, VehicleState

    fc = FlightController(vehicle, load_controller())
    odo = VehicleState(0.0, np.zeros(3), np.zeros(3), np.array((1.0, 0, 0, 0)), np.zeros(3))
    fc.update(0.0, Setpoints(), odometry=odo)
    fc.nav.gyro_bias_frd = [0.01, 0.0, 0.0]
    fc.nav.accel_bias_frd = [0.0, 0.0, 0.5]
    for i in range(1, 40):
        fc.update(
            i * DT, Setpoints(), imu=ImuSample(i * DT, np.array((0.01, 0.0, 0.0)), np.array((0.0, 0.0, -G + 0.5)))
        )
    assert fc.omega_meas == [0.0, 0.0, 0.0]
    assert fc.specific_force_frd[2] == pytest.approx(-G, abs=1e-3)
    st = fc.status()
    assert st.odometry_age_s == pytest.approx(39 * DT) and not st.nav_lost and st.nav_dropped == 0  # IMU clock


def test_history_lookup_with_uneven_intervals():
    h = NavHistory(0.05, 0.002)
    times = [0.0, 0.002, 0.004, 0.010, 0.011, 0.012, 0.013, 0.020, 0.022]  # a gap, a burst
    for i, t in enumerate(times):
        h.push((t, i))
    for q in (0.0, 0.001, 0.004, 0.009, 0.0105, 0.012, 0.0135, 0.019, 0.021, 0.022):
        want = max(i for i, t in enumerate(times) if t <= q)
        assert h.at(q)[1] == want, q
    assert h.at(-0.001) is None


def test_switching_delay_compensation_back_on_starts_a_new_history():
    nav = NavFilter(VIO, G, DT)
    truth = Truth()
    nav.correct_floats(0.0, truth.p(0).tolist(), truth.v(0).tolist(), truth.q(0).tolist(), [0.0] * 3, 0.0)
    for i in range(50):
        nav.predict_floats(i * DT, truth.w.tolist(), truth.specific_force_frd(i * DT).tolist())
    nav.set_params(dataclasses.replace(VIO, delay_compensation=False))
    nav.set_params(VIO)
    assert len(nav.history) == 0
    nav.correct_floats(0.05, truth.p(0.05).tolist(), truth.v(0.05).tolist(), truth.q(0.05).tolist(), [0.0] * 3, 0.1)
    assert nav.dropped_old == 1  # no state stored for that time any more: not compared with a stale one


def test_the_first_sample_after_a_dropout_does_not_replace_the_attitude():
    """After 0.9 s without odometry the attitude moves as far towards one sample as after
    two nominal intervals, not all the way (which would carry that sample's noise)."""
    params = dataclasses.replace(VIO, attitude_tau=0.3)
    nav = NavFilter(params, G, DT)
    q0 = (1.0, 0.0, 0.0, 0.0)
    nav.correct_floats(0.0, [0.0] * 3, [0.0] * 3, q0, [0.0] * 3, 0.0)
    nav.correct_floats(0.9, [0.0] * 3, [0.0] * 3, (math.cos(0.005), math.sin(0.005), 0.0, 0.0), [0.0] * 3, 0.9)
    roll = 2.0 * math.asin(nav.q_wxyz[1])
    assert roll == pytest.approx(0.01 * (2.0 / 30.0) / 0.3, rel=1e-3)  # k = 2 dt_nominal / tau
