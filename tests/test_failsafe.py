"""The link failsafes (``uam_fc.failsafe``) with scripted time, as PX4's ``failsafe_test.cpp``:
each timeout, the action on a loss, the recovery, and that the policy drives the commander
through its public API only."""

from __future__ import annotations

import dataclasses

import pytest

from uam_fc.commander import ArmRequest, Commander, Disarm, Mode, NavInput, Result
from uam_fc.control.params import CommanderParams, FailsafeParams
from uam_fc.failsafe import Failsafe

PARAMS = FailsafeParams(odometry_timeout=0.1, arm_timeout=0.2, plant_timeout=1.0)
TICK_US = 2000


def nav(z=-1.0, vz=0.0, x=0.3, vx=0.05):
    return NavInput((x, 0.0, z), (vx, 0.0, vz), 0.2)


class PublicOnly:
    """The commander seen through its public API: a private attribute read or any
    attribute written fails the test."""

    def __init__(self, cm: Commander):
        object.__setattr__(self, "_cm", cm)
        object.__setattr__(self, "used", set())

    def __getattr__(self, name):
        assert not name.startswith("_"), f"the policy read Commander.{name}"
        self.used.add(name)
        return getattr(object.__getattribute__(self, "_cm"), name)

    def __setattr__(self, name, value):
        raise AssertionError(f"the policy wrote Commander.{name}")


def flying_commander() -> Commander:
    """Armed in the air (hold at z = -1 m)."""
    cm = Commander(CommanderParams(), landed=False)
    assert cm.request(ArmRequest(force=True), 0.0, 0.0, nav()).result is Result.ACCEPTED
    cm.take_events()
    return cm


def run(fs, t0_us, t1_us, *, odometry=True, arm=True, started=True):
    """Ticks from t0 to t1 (exclusive); returns the tick times at which update() asked to act."""
    trips = []
    for t_us in range(t0_us, t1_us, TICK_US):
        if fs.update(t_us * 1e-6, t_us, odometry, arm, started):
            trips.append(t_us)
    return trips


def names(fs):
    return [e.event for e in fs.take_events()]


def test_zero_case_links_healthy_no_events():
    fs = Failsafe(PARAMS, mission=True)
    assert run(fs, 0, 2_000_000) == []
    assert not (fs.odometry_lost or fs.arm_lost or fs.active) and fs.events == []


def test_odometry_timeout_trips_strictly_after_the_timeout_and_only_once():
    fs = Failsafe(PARAMS, mission=False)
    run(fs, 0, 1_000_001)  # last odometry at 1.0 s
    trips = run(fs, 1_002_000, 1_500_000, odometry=False)
    assert trips == [1_102_000]  # 1.1 s is not yet "more than 0.1 s"
    assert fs.odometry_lost


def test_no_odometry_timeout_before_the_start():
    fs = Failsafe(PARAMS, mission=False)
    run(fs, 0, 2001, started=False)
    assert run(fs, 2000, 1_000_000, odometry=False, started=False) == []
    assert not fs.odometry_lost


def test_loss_in_flight_descends_through_the_commander_and_latches():
    cm = flying_commander()
    fs = Failsafe(PARAMS, mission=True)
    run(fs, 0, 1_000_001)
    [t_trip] = run(fs, 1_002_000, 1_200_000, odometry=False)
    fs.act(cm, t_trip * 1e-6, 0.0, nav(z=-1.0))
    assert fs.active and fs.t_onset_s == pytest.approx(1.102)
    ev = fs.take_events()
    assert [e.event for e in ev] == ["odometry_timeout"]
    assert "failsafe descent at 0.5 m/s from z = -1.000 m" in ev[0].detail
    assert cm.mode is Mode.LAND and cm.armed and not cm.landed
    # The commander's descent: from the estimate, no horizontal correction, down at land_speed.
    sp, ref = cm.update(t_trip * 1e-6 + 2.0, 0.0, nav(z=-0.9, x=0.5, vx=0.02))
    assert ref.step_type == "failsafe" and sp.armed and sp.ee is None and sp.arm_frd is None
    assert sp.vehicle.p_ned[0] == 0.5 and sp.vehicle.v_ned[0] == 0.02
    assert sp.vehicle.v_ned[2] == pytest.approx(0.5) and sp.vehicle.p_ned[2] == pytest.approx(-1.0 + 0.5 * 1.5)
    # Odometry back: reported, the failsafe stays latched; lost again: reported only.
    run(fs, 1_200_000, 1_210_000)
    assert names(fs) == ["odometry_restored"] and fs.active and not fs.odometry_lost
    [t2] = run(fs, 1_210_000, 1_400_000, odometry=False)
    fs.act(cm, t2 * 1e-6, 0.0, nav())
    ev = fs.take_events()
    assert [e.event for e in ev] == ["odometry_timeout"] and "already active" in ev[0].detail


def test_loss_on_the_ground_or_disarmed_takes_no_action():
    for cm in (Commander(CommanderParams(), landed=True), Commander(CommanderParams(), landed=False)):
        fs = Failsafe(PARAMS, mission=False)
        run(fs, 0, 2001)
        [t] = run(fs, 2000, 300_000, odometry=False)
        fs.act(PublicOnly(cm), t * 1e-6, 0.0, nav())
        ev = fs.take_events()
        assert not fs.active and "no action" in ev[0].detail and cm.mode is Mode.LOITER


def test_landing_detected_by_the_commander_ends_the_descent_and_disarms():
    cm = flying_commander()
    fs = Failsafe(PARAMS, mission=True)
    fs.act(cm, 1.0, 0.0, nav(z=-1.0))
    fs.take_events()
    t = 1.0
    while not Failsafe.descent_over(cm):  # the vehicle sits on the ground at z = -0.5
        t += 0.01
        sp, _ = cm.update(t, 0.0, nav(z=-0.5, vz=0.0))
        assert t < 10.0
    assert cm.landed and not sp.armed  # motors idle from the tick the detector fires
    assert t - 1.0 > 1.0  # the detector needs the reference 0.3 m below for 1 s
    fs.land(cm, t, 0.0, nav(z=-0.5), clear=False)
    assert names(fs) == ["failsafe_landed"] and not cm.armed and fs.active  # the run ends
    # With a ground station flying: cleared, disarmed on the ground, holding.
    cm = flying_commander()
    fs = Failsafe(PARAMS, mission=True)
    fs.act(cm, 1.0, 0.0, nav())
    cm.update(1.01, 0.0, nav())
    assert cm.request(Disarm(force=True), 1.02, 0.0, nav()).result is Result.ACCEPTED  # by the ground station
    assert Failsafe.descent_over(cm)
    fs.land(cm, 1.02, 0.0, nav(), clear=True)
    assert names(fs) == ["odometry_timeout", "failsafe_landed", "failsafe_cleared"]
    assert not fs.active and cm.mode is Mode.LOITER and not cm.armed


def test_arm_link_timeout_and_recovery():
    fs = Failsafe(PARAMS, mission=False)
    run(fs, 0, 500_001)  # last arm state at 0.5 s
    run(fs, 502_000, 800_000, arm=False)
    ev = fs.take_events()
    assert [(e.event, e.t_s) for e in ev] == [("arm_link_timeout", pytest.approx(0.702))]
    assert "no arm state for 0.2 s" in ev[0].detail and fs.arm_lost
    run(fs, 800_000, 802_000)
    assert names(fs) == ["arm_link_restored"] and not fs.arm_lost


def test_a_mission_waits_for_its_first_arm_state_from_the_first_odometry():
    fs = Failsafe(PARAMS, mission=True)
    run(fs, 0, 400_000, arm=False, started=False)
    ev = fs.take_events()
    assert [(e.event, e.t_s) for e in ev] == [("arm_link_timeout", pytest.approx(0.202))]
    assert ev[0].detail.startswith("no arm state yet")
    fs = Failsafe(PARAMS, mission=False)  # idle: no arm state, no timeout
    run(fs, 0, 400_000, arm=False, started=False)
    assert fs.events == [] and not fs.arm_lost


def test_both_links_lost_at_one_tick_report_odometry_first():
    cm = flying_commander()
    fs = Failsafe(dataclasses.replace(PARAMS, arm_timeout=0.1), mission=True)
    run(fs, 0, 1_000_001)
    for t_us in range(1_002_000, 1_300_000, TICK_US):
        if fs.update(t_us * 1e-6, t_us, False, False, True):
            fs.act(cm, t_us * 1e-6, 0.0, nav())
    ev = fs.take_events()
    assert [e.event for e in ev] == ["odometry_timeout", "arm_link_timeout"] and ev[0].t_s == ev[1].t_s


def test_new_timeouts_apply_at_once_and_bad_ones_are_refused():
    fs = Failsafe(PARAMS, mission=False)
    run(fs, 0, 1_000_001)
    fs.set_params(dataclasses.replace(PARAMS, odometry_timeout=0.5))
    assert fs.plant_timeout_us == 1_000_000
    assert run(fs, 1_002_000, 1_600_000, odometry=False) == [1_502_000]
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="odometry_timeout"):
            Failsafe(dataclasses.replace(PARAMS, odometry_timeout=bad), mission=False)


def test_the_policy_uses_only_the_commanders_public_api():
    cm = flying_commander()
    spy = PublicOnly(cm)
    fs = Failsafe(PARAMS, mission=True)
    fs.act(spy, 1.0, 0.0, nav())
    t = 1.0
    while not Failsafe.descent_over(spy):
        t += 0.01
        cm.update(t, 0.0, nav(z=-0.5))
    fs.land(spy, t, 0.0, nav(), clear=True)
    assert spy.used <= {"armed", "landed", "params", "request"}, spy.used
    assert not cm.armed and cm.mode is Mode.LOITER and fs.t_onset_s == 1.0
