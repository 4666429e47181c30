"""The touchdown law (uam_fc.control.touchdown), the approach's two-speed profile, and the
wrist-rate contact detection and guard force check, against their formulas."""

from __future__ import annotations

import math

import pytest

from uam_fc.control.contact_admittance import TOUCH_HOLD_S, TOUCH_PERSIST_S, ContactAdmittance
from uam_fc.control.contact_guard import REASONS, ContactGuard
from uam_fc.control.params import load_controller
from uam_fc.control.touchdown import TouchdownModel, stop_delay, touch_band, touch_speed
from uam_fc.trajectory.profiles import RampProfile, TwoSpeedProfile


def test_stop_delay_sums_the_chain():
    assert stop_delay(0.015, 0.004, 100.0, 0.01) == pytest.approx(0.015 + 0.004 + 0.01 + 0.01)
    assert stop_delay(0.015, 0.004, 100.0, 0.01, 0.004) == pytest.approx(0.015 + 0.004 + 0.004 + 0.01 + 0.01)
    assert stop_delay(-1.0, -1.0, 200.0, -1.0) == pytest.approx(0.005)  # negative parts count as 0


def test_touch_speed_puts_the_peak_on_its_bound():
    tau, k, th = 0.03, 20000.0, 0.3
    for force in (0.5, 2.0, 5.0):
        v = touch_speed(force, th, 1.5, 0.0, k, tau)
        # the modelled peak F_th + k v tau is the bound min(1.5 F, guard limit)
        bound = min(1.5 * force, max(2.0 * force, force + 2.0))
        assert th + k * v * tau == pytest.approx(bound)
    # a set guard limit below 1.5 F binds instead
    v = touch_speed(4.0, th, 1.5, 5.0, k, tau)
    assert th + k * v * tau == pytest.approx(5.0)
    # a force at the threshold keeps a tenth of the bound as its margin
    v = touch_speed(0.2, th, 1.5, 0.0, k, tau)
    assert k * v * tau == pytest.approx(0.1 * 0.3)
    assert touch_speed(2.0, th, 1.5, 0.0, 0.0, tau) == math.inf


def test_touch_band():
    assert touch_band(0.003, 30.0, 3.0, 0.02) == pytest.approx(0.009 + 0.02 / 30.0)
    assert touch_band(0.0, 250.0, 3.0, 0.0) == 0.0


def test_model_from_the_controller_config():
    cp = load_controller()
    td = TouchdownModel.from_params(cp)
    c = cp.contact
    assert td.tau_stop_s == pytest.approx(
        c.touch_latency + c.touch_filter_tau + TOUCH_PERSIST_S + 1.0 / cp.rates.arm_hz + c.servo_lag
    )
    band, v = td.approach(2.0, 0.02, 20000.0)
    assert v == pytest.approx(touch_speed(2.0, c.contact_threshold, c.touch_peak, c.max_force, 20000.0, td.tau_stop_s))
    assert v < 0.02
    assert band == pytest.approx(touch_band(cp.nav.position_noise, cp.nav.odometry_rate, c.touch_sigmas, 0.02))
    # a soft enough surface needs no slow part
    assert td.approach(2.0, 0.02, 10.0) == (0.0, 0.02)


@pytest.mark.parametrize("slow", [0.001, 0.005])
def test_two_speed_profile(slow):
    L, fast_len, vf, a = 0.08, 0.02, 0.02, 0.25
    prof = TwoSpeedProfile(L, fast_len, vf, slow, a)
    assert prof.single is None
    T, n = prof.duration, 20000
    prev = prof.sample(0.0)
    assert prev == (0.0, 0.0, 0.0)
    for i in range(1, n + 1):
        t = T * i / n
        s, v, acc = prof.sample(t)
        assert 0.0 <= v <= vf + 1e-12 and abs(acc) <= a * 1.0001
        # s integrates v (the trapezoid rule errs by at most accel dt^2 / 4 per step)
        assert s == pytest.approx(prev[0] + 0.5 * (prev[1] + v) * (T / n), abs=0.25 * a * (T / n) ** 2 + 1e-12)
        prev = (s, v, acc)
    assert prev[0] == pytest.approx(L)
    # the slow speed is reached at fast_length and kept to the last ramp
    t_band = next(T * i / n for i in range(n) if prof.sample(T * i / n)[0] >= fast_len)
    assert prof.sample(t_band)[1] == pytest.approx(slow, rel=1e-3)
    ramp = 1.875 * slow / a
    assert T == pytest.approx(
        1.875 * vf / a
        + (fast_len - 0.5 * vf * 1.875 * vf / a - (slow + vf) / 2 * 1.875 * (vf - slow) / a) / vf
        + 1.875 * (vf - slow) / a
        + (L - fast_len - 0.5 * slow * ramp) / slow
        + ramp
    )


def test_two_speed_profile_without_room_is_one_speed():
    prof = TwoSpeedProfile(0.08, 0.0005, 0.02, 0.002, 0.25)
    assert prof.single is not None
    ref = RampProfile(0.08, 0.002, 0.25)
    assert prof.duration == ref.duration and prof.sample(1.0) == ref.sample(1.0)
    assert TwoSpeedProfile(0.08, 0.03, 0.02, 0.02, 0.25).duration == RampProfile(0.08, 0.02, 0.25).duration


def test_guard_force_check_trips_at_once():
    cp = load_controller().contact
    g = ContactGuard(cp)
    g.arm(3, 2.0)  # limit max(4, 4) = 4 N
    assert g.check_force(1.0, 3.9, 2.0, 0.001) == 0
    code = g.check_force(1.002, 4.1, 2.0, 0.001)
    assert REASONS[code] == "force" and g.t_trip == 1.002 and g.force_at_trip == 2.0 and g.depth_at_trip == 0.001
    assert g.check_force(1.004, 0.0, 2.0, 0.0) == code  # latched
    g.disarm()
    assert g.check_force(2.0, 100.0, 2.0, 0.0) == 0  # not armed: nothing to trip


class _Task:
    def __init__(self, step, force_n):
        self.step, self.force_n = step, force_n


_WATCH = ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), False, False)


def test_touch_stops_the_approach_reference_until_pressing():
    adm = ContactAdmittance(load_controller().contact)
    adm.follow_task(_Task(0, 2.0))
    p1, p2 = [0.0, 0.0, -1.0], [0.0, 0.0, -0.999]
    assert adm.approach(0.0, p1, 0.0, False, _WATCH) == p1
    # a sample under the threshold between arm ticks: no contact
    adm.sense(0.002, 0.0, 0.29, False, 0.0, False)
    assert not adm.in_contact
    # above it for TOUCH_PERSIST_S: contact, the reference stays at the last commanded one
    adm.sense(0.004, 0.05, 0.31, False, 0.0, False)
    adm.sense(0.006, 0.05, 0.32, False, 0.0, False)
    assert not adm.touched  # one sample's excursion is no touch (4 ms: three samples at 500 Hz)
    adm.sense(0.004 + TOUCH_PERSIST_S, 0.05, 0.33, False, 0.0, False)
    assert adm.in_contact and adm.touched
    assert adm.approach(0.01, p2, 0.05, False, _WATCH) == p1
    # the mission presses: the latch is gone, the press law takes the reference
    adm.press(0.02, p2, [0.0, 0.0, -1.0], 0.5, 0.0, False, 0.01, _WATCH)
    assert not adm.touched


def test_touch_the_mission_does_not_take_is_let_go():
    adm = ContactAdmittance(load_controller().contact)
    adm.follow_task(_Task(0, 2.0))
    p1, p2 = [0.0, 0.0, -1.0], [0.1, 0.0, -1.0]
    adm.approach(0.0, p1, 0.0, False, _WATCH)
    adm.sense(0.002, 0.0, 0.5, False, 0.0, False)
    adm.sense(0.002 + TOUCH_PERSIST_S, 0.0, 0.5, False, 0.0, False)
    assert adm.approach(0.01, p2, 0.0, False, _WATCH) == p1
    assert adm.approach(0.002 + TOUCH_HOLD_S + 0.01, p2, 0.0, False, _WATCH) == p2
    assert not adm.touched
    # a bad reading detects nothing
    adm.sense(0.1, 0.0, 5.0, True, 0.0, False)
    assert not adm.touched


def test_sense_trips_the_guard_on_a_sample_between_arm_ticks():
    adm = ContactAdmittance(load_controller().contact)
    adm.follow_task(_Task(0, 2.0))
    adm.sense(0.002, 3.0, 3.5, False, 2.0, True)
    assert not adm.guard.tripped
    adm.sense(0.004, 3.2, 4.2, False, 2.0, True)  # the touch signal above max(4, 4) N
    assert adm.guard.reason_name == "force" and adm.guard.t_trip == 0.004
