"""The friction measured while sliding (uam_fc.control.friction_estimate), its predicted yaw moment
and what the controller does with it (uam_fc.control.friction_yaw, friction_watch), and the
guard reason it trips with.

Synthetic sliding on a tilted plane: a tool pressed with F at a known Coulomb coefficient, the
wrist force with noise, with and without stick-slip (the tool held still while the tangential
force builds up to the static limit, then released)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uam_fc.control.contact_guard import REASON_TEXT, REASONS, ContactGuard
from uam_fc.control.friction_estimate import FrictionEstimator
from uam_fc.control.friction_watch import TRIP_REASON, FrictionWatch
from uam_fc.control.friction_yaw import DOWN_RATE, FrictionYaw
from uam_fc.control.params import controller_from_dict

P = controller_from_dict({}).contact
DT = 0.01
# a plane tilted 30 deg about north, its normal out of the surface (NED: up is -z)
N = (0.0, math.sin(math.radians(30.0)), -math.cos(math.radians(30.0)))
U = (1.0, 0.0, 0.0)  # in the plane


def _slide(mu, force_n=2.0, speed=0.08, seconds=6.0, noise_n=0.05, stick_slip=False, seed=1, mu_static=None):
    """Ticks of (p_tool, v_cmd, f_ned) sliding along U; with stick-slip the tool sticks for
    0.15 s every 0.4 s (held: no motion, a tangential force ramping up to mu_static F along
    -U), then catches up at twice the speed."""
    rng = np.random.default_rng(seed)
    mu_s = 1.4 * mu if mu_static is None else mu_static
    x, out = 0.0, []
    for k in range(int(seconds / DT)):
        t = k * DT
        phase = t % 0.4
        if stick_slip and phase < 0.15:
            v, f_t = 0.0, mu_s * force_n * phase / 0.15  # builds up while held
        else:
            v, f_t = (2.0 if stick_slip and phase < 0.3 else 1.0) * speed, mu * force_n
        x += v * DT
        p = (x * U[0], x * U[1], x * U[2])
        f = [force_n * N[j] - f_t * U[j] + noise_n * rng.standard_normal() for j in range(3)]
        out.append((p, (speed * U[0], speed * U[1], speed * U[2]), f))
    return out


def _estimate(ticks, est=None):
    est = est or FrictionEstimator()
    for p, v, f in ticks:
        est.update(p, v, f, N, True, DT)
    return est


@pytest.mark.parametrize("mu", [0.05, 0.3, 0.6])
def test_steady_sliding_with_noise_converges_to_the_true_friction(mu):
    est = _estimate(_slide(mu))
    assert est.mu == pytest.approx(mu, abs=0.02)
    assert est.confidence == 1.0 and est.samples > 400
    assert est.std < 0.1


@pytest.mark.parametrize("mu", [0.2, 0.5])
def test_stick_slip_leaves_out_the_held_tool_and_keeps_the_sliding_coefficient(mu):
    ticks = _slide(mu, stick_slip=True, noise_n=0.08)
    est = _estimate(ticks)
    assert est.mu == pytest.approx(mu, abs=0.03)
    # a plain mean of the force ratio over the same ticks is off by the stick phases
    ratios = [
        -(f[0] * U[0] + f[1] * U[1] + f[2] * U[2]) / (f[0] * N[0] + f[1] * N[1] + f[2] * N[2]) for _, _, f in ticks
    ]
    assert abs(float(np.mean(ratios)) - mu) > abs(est.mu - mu)
    # the sliding ticks count, 0.25 of every 0.4 s, and the first ~35 ms of a stick (the
    # measured velocity's low-pass lags): at most 0.7 of the time
    assert 0.55 < est.t_sliding_s / 6.0 < 0.7


def test_no_sample_without_pressing_plane_speed_or_force():
    ticks = _slide(0.4, seconds=1.0)
    for kw in (dict(pressing=False), dict(n=None), dict(v=None), dict(f_scale=0.1)):
        est = FrictionEstimator()
        for p, v, f in ticks:
            f = [c * kw.get("f_scale", 1.0) for c in f]
            est.update(p, kw.get("v", v), f, kw.get("n", N), kw.get("pressing", True), DT)
        assert math.isnan(est.mu) and est.samples == 0 and est.confidence == 0.0, kw
    # a commanded speed below the threshold is not sliding either
    est = FrictionEstimator(min_speed=0.1)
    _estimate(ticks, est)
    assert est.samples == 0


def test_bad_samples_do_not_break_the_estimate():
    ticks = _slide(0.3, seconds=3.0)
    est = FrictionEstimator()
    for k, (p, v, f) in enumerate(ticks):
        if k % 37 == 0:
            f = [math.nan, 0.0, 0.0]
        if k % 53 == 0:
            f = [5.0, 5.0, -0.5]  # a spike against a small normal force: clipped, then outvoted
        est.update(p, v, f, N, True, DT)
    assert est.mu == pytest.approx(0.3, abs=0.02)


# -- the predicted moment and what it changes ---------------------------------------------
A = 0.29


def _yaw(share=0.8, force_min=0.5, trip_s=0.3):
    return FrictionYaw(A, share, force_min, trip_s)


def test_sliding_across_the_lever_predicts_mu_f_r_and_lowers_the_force_to_the_share():
    # table, lever 0.15 m north, sliding east (across it): M = mu F r
    y = _yaw()
    r, n, v = (0.15, 0.0), (0.0, 0.0, -1.0), (0.0, 0.1, 0.0)
    for _ in range(100):
        scale = y.update(0.5, 1.0, 3.0, r, n, v, DT)
    assert y.moment_nm == pytest.approx(0.5 * 3.0 * 0.15, rel=1e-12)  # 0.225 < 0.8 A = 0.232
    assert scale == 1.0 and y.rate == 1.0 and not y.infeasible
    for _ in range(100):
        scale = y.update(0.6, 1.0, 3.0, r, n, v, DT)
    assert y.moment_nm == pytest.approx(0.27)
    assert scale == pytest.approx(0.8 * A / 0.27, rel=1e-9)  # pressed at the share: 2.58 N
    assert scale * y.moment_nm == pytest.approx(0.8 * A) and y.rate == 1.0 and not y.infeasible


def test_sliding_along_the_lever_has_no_moment_at_any_friction():
    y = _yaw()
    for _ in range(50):
        scale = y.update(0.9, 1.0, 5.0, (0.15, 0.0), (0.0, 0.0, -1.0), (0.1, 0.0, 0.0), DT)
    assert y.moment_nm == pytest.approx(0.0, abs=1e-15) and scale == 1.0 and y.rate == 1.0


def test_force_comes_down_at_its_rate_and_the_path_waits_for_it():
    y = _yaw()
    r, n, v = (0.15, 0.0), (0.0, 0.0, -1.0), (0.0, 0.1, 0.0)
    y.update(0.55, 1.0, 4.0, r, n, v, DT)  # M = 0.33 > A: the target scale 0.703
    assert y.scale == pytest.approx(1.0 - DOWN_RATE * DT) and y.rate == 0.0  # still above A: stopped
    rates = []
    for _ in range(30):
        y.update(0.55, 1.0, 4.0, r, n, None, DT)  # stopped: the direction of travel is kept
        rates.append(y.rate)
    assert y.scale == pytest.approx(0.8 * A / 0.33, rel=1e-9)
    assert rates[-1] == 1.0 and min(rates) == 0.0 and not y.infeasible


def test_infeasible_when_even_the_lowest_force_exceeds_the_authority():
    y = _yaw(trip_s=0.3)
    r, n, v = (0.15, 0.0), (0.0, 0.0, -1.0), (0.0, 0.1, 0.0)
    t = 0.0
    while not y.infeasible and t < 2.0:
        y.update(0.6, 1.0, 8.0, r, n, v, DT)  # 0.72 N m at 8 N, 0.36 at the 4 N allowed
        t += DT
    assert t == pytest.approx(0.31, abs=1.5 * DT)
    assert y.need_nm == pytest.approx(0.36) and y.scale == 0.5 and y.rate == 0.0


def test_a_held_tools_measured_moment_lowers_the_force_but_never_stops_the_path():
    # no estimate yet (the tool has not slid): 0.09 N m per newton measured at 5 N = 0.45 N m
    y = _yaw()
    r, n, v = (0.15, 0.0), (0.0, 0.0, -1.0), (0.0, 0.1, 0.0)
    for _ in range(100):
        y.update(math.nan, 0.0, 5.0, r, n, v, DT, m_meas=0.09)
    assert y.scale == pytest.approx(0.8 * A / 0.45, rel=1e-9) and y.rate == 1.0 and not y.infeasible
    # the peak is held: a quiet tick does not undo it at once
    y.update(math.nan, 0.0, 5.0, r, n, v, DT, m_meas=0.0)
    assert y.scale == pytest.approx(0.8 * A / 0.45, rel=1e-2)


def test_a_young_estimate_lowers_the_force_but_cannot_end_the_path():
    y = _yaw()
    r, n, v = (0.15, 0.0), (0.0, 0.0, -1.0), (0.0, 0.1, 0.0)
    for _ in range(100):
        y.update(0.6, 0.2, 8.0, r, n, v, DT)  # 0.36 N m at the lowest force, but only 0.2 s slid
    assert y.scale == 0.5 and y.need_nm == pytest.approx(0.36) and not y.infeasible


def test_nothing_acts_before_the_estimate_is_confident_or_with_the_share_off():
    r, n, v = (0.15, 0.0), (0.0, 0.0, -1.0), (0.0, 0.1, 0.0)
    y = _yaw()
    for _ in range(50):
        y.update(0.6, 0.05, 8.0, r, n, v, DT)
        y.update(math.nan, 1.0, 8.0, r, n, v, DT)
    assert y.scale == 1.0 and y.rate == 1.0 and not y.infeasible
    y = _yaw(share=0.0)
    for _ in range(100):
        y.update(0.6, 1.0, 8.0, r, n, v, DT)
    assert y.moment_nm == pytest.approx(0.72) and y.scale == 1.0 and y.rate == 1.0 and not y.infeasible


# -- the guard reason ---------------------------------------------------------------------
def test_new_reason_is_appended_and_the_old_codes_keep_their_numbers():
    assert REASONS[:7] == ("", "force", "ee_error", "saturation", "tilt", "force_lost", "contact_lost")
    assert REASONS[-1] == TRIP_REASON == "friction_exceeds_yaw_authority"
    assert TRIP_REASON in REASON_TEXT


def test_watch_trips_the_guard_with_the_figures_and_the_force_ramps_out():
    guard = ContactGuard(P)
    guard.arm(4, 8.0)
    w = FrictionWatch(P, A)

    class Task:
        step, force_n = 4, 8.0

    w.follow_task(Task)
    # a table, lever 0.15 m north, sliding east at 0.08 m/s at friction 0.6, 8 N
    ticks = _slide(0.6, force_n=8.0, noise_n=0.02, seconds=4.0)
    n = (0.0, 0.0, -1.0)
    t = 0.0
    for p, _, f in ticks:
        tool = (0.15 + p[1], p[0], p[2])  # slides east: relabel U (north) as east
        fe = (f[1], f[0], -8.0)
        f_cmd = w.update(t, 8.0, n, (0.0, 0.08, 0.0), fe, tool, (p[0], 0.0, -0.25), guard, 0.004, DT)
        t += DT
        if guard.tripped:
            break
    assert guard.reason_name == TRIP_REASON
    assert "measured friction 0.60" in guard.detail and f"against {A:.3f} N m available" in guard.detail
    assert guard.force_at_trip == pytest.approx(f_cmd) and f_cmd == pytest.approx(4.0)
    assert guard.force_cap(guard.t_trip + P.abort_ramp_s, f_cmd) == 0.0
    # a new step starts afresh
    Task.step = 5
    w.follow_task(Task)
    assert math.isnan(w.mu) and w.scale == 1.0 and w.rate == 1.0
