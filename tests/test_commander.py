"""Commander: modes, arming checks, land detector (pure; a kinematic vehicle follows the reference)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uam_fc.commander import (
    ArmRequest,
    Commander,
    Disarm,
    Land,
    LandedState,
    Mode,
    NavInput,
    OffboardSetpoint,
    Result,
    ReturnToLaunch,
    SetMode,
    StartMission,
    Takeoff,
    ToolTarget,
)
from uam_fc.control.params import CommanderParams
from uam_fc.mission import GotoStep, HoldStep, LandStep, MissionPlan, TakeoffStep

DT = 0.01


class Sim:
    """A vehicle that follows the position reference exactly, stopped by the ground at z = 0."""

    def __init__(self, cm: Commander, p=(0.0, 0.0, 0.0)):
        self.cm = cm
        self.p = np.array(p, dtype=float)
        self.v = np.zeros(3)
        self.t = 0.0
        self.wall = 100.0
        self.sp = None

    def nav(self, **kw) -> NavInput:
        return NavInput(tuple(self.p), tuple(self.v), 0.0, **kw)

    def req(self, r, **kw):
        return self.cm.request(r, self.t, self.wall, self.nav(**kw))

    def run(self, seconds: float, until=None):
        for _ in range(int(round(seconds / DT))):
            sp, ref = self.cm.update(self.t, self.wall, self.nav())
            self.sp = sp
            z_ref = float(sp.vehicle.p_ned[2])
            new = np.array(sp.vehicle.p_ned, dtype=float)
            if sp.armed is False:
                new = self.p.copy()
            new[2] = min(new[2], 0.0) if sp.armed else self.p[2]
            self.v = (new - self.p) / DT
            self.p = new
            self.t += DT
            self.wall += DT
            del z_ref
            if until is not None and until():
                return True
        return False


def texts(cm):
    return [e.text for e in cm.take_events() if e.kind == "statustext"]


def test_arming_checks_and_force():
    cm = Commander(CommanderParams())
    s = Sim(cm)
    for kw, why in (
        ({"valid": False}, "navigation"),
        ({"odometry_ok": False}, "odometry"),
        ({"arm_ok": False}, "arm link"),
        ({"failsafe": True}, "failsafe"),
    ):
        r = s.req(ArmRequest(), **kw)
        assert r.result is Result.DENIED and why in r.text
        assert not cm.armed
    assert any("Arming denied" in t for t in texts(cm))
    assert s.req(ArmRequest(force=True), valid=False).result is Result.ACCEPTED and cm.armed
    assert s.req(Disarm()).result is Result.ACCEPTED and not cm.armed
    assert s.req(ArmRequest()).result is Result.ACCEPTED and cm.home_ned == (0.0, 0.0, 0.0)


def test_takeoff_hold_land_disarm():
    cp = CommanderParams(takeoff_alt=2.0, disarm_land=1.5)
    cm = Commander(cp)
    s = Sim(cm)
    assert s.req(Takeoff()).result is Result.DENIED  # disarmed
    assert s.req(ArmRequest()).result is Result.ACCEPTED
    assert s.req(Takeoff()).result is Result.ACCEPTED
    assert cm.mode is Mode.TAKEOFF and cm.landed_state is LandedState.TAKEOFF
    assert s.run(20.0, until=lambda: cm.mode is Mode.LOITER)
    assert s.p[2] == pytest.approx(-2.0, abs=1e-6)
    assert cm.landed_state is LandedState.IN_AIR and not cm.landed
    assert s.req(Disarm()).result is Result.DENIED  # in the air
    assert s.req(Takeoff()).result is Result.DENIED  # already flying
    s.run(1.0)
    assert s.p[2] == pytest.approx(-2.0, abs=1e-9)  # hold
    assert s.req(Land()).result is Result.ACCEPTED and cm.landed_state is LandedState.LANDING
    t0 = s.t
    assert s.run(30.0, until=lambda: cm.landed)
    # 2 m at 0.5 m/s (+0.5 s of ramp) plus the detector's 1 s
    assert s.t - t0 == pytest.approx(2.0 / 0.5 + 0.5 + 1.0 + 0.3 / 0.5, abs=0.2)
    assert cm.landed_state is LandedState.ON_GROUND and cm.armed
    assert s.sp.armed is False  # motors idle once landed
    assert s.run(5.0, until=lambda: not cm.armed)
    assert s.t - t0 > 2.0 / 0.5 + 1.0 + 1.5
    ev = texts(cm)
    assert "Landing detected" in ev and any(t.startswith("Disarmed") for t in ev)


def test_takeoff_altitude_argument_is_above_home_and_checked():
    cm = Commander(CommanderParams())
    s = Sim(cm, p=(1.0, 2.0, 0.0))
    s.req(ArmRequest())
    assert s.req(Takeoff(altitude=500.0)).result is Result.FAILED
    assert s.req(Takeoff(altitude=1.2, yaw=0.5)).result is Result.ACCEPTED
    assert s.run(30.0, until=lambda: cm.mode is Mode.LOITER)
    assert np.allclose(s.p, (1.0, 2.0, -1.2), atol=1e-6)
    assert s.sp.vehicle.yaw == pytest.approx(0.5, abs=1e-6)


def test_preflight_auto_disarm():
    cm = Commander(CommanderParams(disarm_preflight=3.0))
    s = Sim(cm)
    s.req(ArmRequest())
    assert s.run(10.0, until=lambda: not cm.armed)
    assert s.t == pytest.approx(3.0, abs=0.05)


def test_offboard_entry_velocity_and_timeout():
    cp = CommanderParams(offboard_timeout=1.0)
    cm = Commander(cp)
    s = Sim(cm)
    s.req(ArmRequest())
    s.req(Takeoff(altitude=1.0))
    s.run(20.0, until=lambda: cm.mode is Mode.LOITER)
    assert s.req(SetMode(Mode.OFFBOARD)).result is Result.DENIED  # no setpoint yet
    cm.offboard(OffboardSetpoint(p_ned=(1.0, 0.0, -1.0), yaw=0.0), s.wall)
    assert s.req(SetMode(Mode.OFFBOARD)).result is Result.ACCEPTED
    s.run(0.1)
    assert np.allclose(s.p, (1.0, 0.0, -1.0))
    # velocity only: the position reference moves at that velocity
    for _ in range(50):
        cm.offboard(OffboardSetpoint(v_ned=(0.0, 0.5, 0.0)), s.wall)
        s.run(DT)
    assert s.p[1] == pytest.approx(0.5 * 0.5, abs=0.02) and s.p[0] == pytest.approx(1.0)
    texts(cm)
    t_last = s.wall
    assert s.run(3.0, until=lambda: cm.mode is Mode.LOITER)
    assert s.wall - t_last == pytest.approx(1.0, abs=0.02)
    assert any("Offboard setpoints lost" in t for t in texts(cm))
    p = s.p.copy()
    s.run(1.0)
    assert np.allclose(s.p, p)  # holds where it was


def test_offboard_timeout_counts_wall_time_only():
    cm = Commander(CommanderParams(offboard_timeout=1.0))
    s = Sim(cm)
    s.req(ArmRequest())
    cm.offboard(OffboardSetpoint(p_ned=(0.0, 0.0, -1.0)), s.wall)
    assert s.req(SetMode(Mode.OFFBOARD)).result is Result.ACCEPTED
    for _ in range(500):  # 5 s of controller time in 0 s of wall time
        cm.update(s.t, s.wall, s.nav())
        s.t += DT
    assert cm.mode is Mode.OFFBOARD


def test_return_to_launch():
    cp = CommanderParams(rtl_alt=3.0, disarm_land=0.5)
    cm = Commander(cp)
    s = Sim(cm)
    assert s.req(ReturnToLaunch()).result is Result.DENIED
    s.req(ArmRequest())
    s.req(Takeoff(altitude=1.0))
    s.run(20.0, until=lambda: cm.mode is Mode.LOITER)
    cm.offboard(OffboardSetpoint(p_ned=(3.0, -2.0, -1.0)), s.wall)
    s.req(SetMode(Mode.OFFBOARD))
    s.run(0.1)
    assert s.req(ReturnToLaunch()).result is Result.ACCEPTED and cm.mode is Mode.RTL
    zmin = []
    assert s.run(60.0, until=lambda: zmin.append(s.p[2]) or cm.landed)
    assert min(zmin) == pytest.approx(-3.0, abs=1e-3)  # climbed to the return altitude
    assert np.allclose(s.p[:2], (0.0, 0.0), atol=1e-3) and s.p[2] == 0.0  # Sim's ground: min(z, 0.0)
    assert s.run(5.0, until=lambda: not cm.armed)


def test_mission_mode_reports_items_and_lands():
    steps = (
        TakeoffStep(1.0, 1.0, None, 1.0, None, 10.0),
        GotoStep(np.array((1.0, 0.0, -1.0)), None, 1.0, None, 1.0, 1.0, 0.05, 10.0),
        HoldStep(0.5),
        LandStep(0.5, None, 1.0, 0.0, None, 10.0),
    )
    plan = MissionPlan("m", "", "ground", None, steps)
    cm = Commander(CommanderParams(disarm_land=0.5))
    s = Sim(cm)
    assert s.req(StartMission()).result is Result.DENIED  # no mission
    cm.set_mission(plan, step_seq=(0, 1, 1, 2))
    assert cm.mission_total == 3
    assert s.req(SetMode(Mode.MISSION)).result is Result.ACCEPTED and cm.mode is Mode.MISSION
    s.run(1.0)
    assert s.p[2] == 0.0  # disarmed: waits
    s.req(ArmRequest())
    reached = []
    assert s.run(
        60.0,
        until=lambda: (
            reached.extend(e.seq for e in cm.events if e.kind == "item_reached")
            or cm.take_events()
            and False
            or (cm.mission_done and not cm.armed)
        ),
    )
    assert reached == [0, 1, 2]
    assert np.allclose(s.p, (1.0, 0.0, 0.0), atol=1e-3)


def test_tool_target_moves_smoothly_in_each_frame():
    cm = Commander(CommanderParams(arm_speed=0.1, disarm_preflight=0.0))
    s = Sim(cm)
    s.req(ArmRequest())
    nav = s.nav(tool_frd=(0.0, 0.0, 0.41))
    assert cm.request(ToolTarget("xyz", (0, 0, 0)), s.t, s.wall, nav).result is Result.FAILED
    assert cm.request(ToolTarget("frd", (0.2, 0.0, math.nan)), s.t, s.wall, nav).result is Result.FAILED
    assert cm.request(ToolTarget("frd", (0.2, 0.0, 0.25)), s.t, s.wall, nav).result is Result.ACCEPTED
    sp, _ = cm.update(s.t, s.wall, nav)
    assert np.allclose(sp.arm_frd, (0.0, 0.0, 0.41))
    d = math.dist((0, 0, 0.41), (0.2, 0, 0.25))
    T = 1.875 * d / 0.1
    sp, _ = cm.update(s.t + T / 2, s.wall, nav)
    assert np.allclose(sp.arm_frd, (0.1, 0.0, 0.33))
    sp, _ = cm.update(s.t + T + 0.1, s.wall, nav)
    assert np.allclose(sp.arm_frd, (0.2, 0.0, 0.25)) and sp.ee is None
    assert cm.request(ToolTarget("ned", (0.3, 0.0, 0.3)), s.t, s.wall, nav).result is Result.ACCEPTED
    sp, _ = cm.update(s.t + 100.0, s.wall, nav)
    assert sp.arm_frd is None and np.allclose(sp.ee.p_ned, (0.3, 0.0, 0.3))
