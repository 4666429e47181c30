"""uam_fc.trajectory: the mission reference generator.

Checked: min-jerk end points exact and peak speed/acceleration as documented; position and
velocity of every reference continuous across all steps and phases (sampled at 1 ms, jumps
bounded by the profile limits); velocity and acceleration consistent with the position;
ee_path length and timing from speed and ramps; circle radius exact; the reference stops at
corners and passes tangent junctions at speed; contact events; tolerance waits; done at the
end; determinism and call-rate independence of the schedule; input rejection."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tolerances import ulps

from uam_fc.mission import load_mission, mission_from_dict
from uam_fc.trajectory import (
    CORNER_ANGLE,
    MissionSequencer,
    PlanePath,
    RampProfile,
    StartState,
    minjerk_duration,
)

from helpers import REPO

MISSIONS = REPO / "config" / "missions"
HANGING = np.array([0.0, 0.0, 0.41])  # tool FRD of the default arm at q = 0
DT = 1e-3
# Reference positions within 2 m of the origin, each a handful of roundings from its inputs
POS_ATOL = ulps(16, 2.0)


def plan_of(steps, start="ground"):
    return mission_from_dict({"mission": {"name": "t", "start": start, "steps": steps}}).mission


def rz(yaw, x):
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * x[0] - s * x[1], s * x[0] + c * x[1], x[2]])


class Run:
    """Samples of a sequencer run at a fixed rate, with a simulated contact detector:
    contact is reported (one tick late, like a controller) when the previous tool reference
    is at or below ``contact_w`` in the coordinates of ``contact_plane`` (a Plane, or a dict
    step index -> Plane)."""

    def __init__(self, plan, start=None, dt=DT, contact_plane=None, contact_w=0.0, vehicle=None, t_max=300.0, extra=5):
        start = start or StartState(np.zeros(3), 0.0, HANGING)
        self.seq = MissionSequencer(plan, start)
        self.dt = dt
        self.refs, self.in_contact = [], []
        prev, k, after = None, 0, 0
        while k * dt <= t_max:
            in_contact = False
            plane = contact_plane.get(prev.step_index) if isinstance(contact_plane, dict) and prev else contact_plane
            if prev is not None and prev.ee is not None and plane is not None:
                in_contact = plane.coords(prev.ee.p_ned)[2] <= contact_w
            vp = vehicle(prev) if (vehicle is not None and prev is not None) else None
            ref = self.seq.reference(k * dt, in_contact=in_contact, vehicle_p_ned=vp)
            self.refs.append(ref)
            self.in_contact.append(in_contact)
            prev = ref
            k += 1
            if ref.done:
                after += 1
                if after > extra:
                    break
        r = self.refs
        self.t = np.array([x.t_s for x in r])
        self.vp = np.array([x.vehicle.p_ned for x in r])
        self.vv = np.array([x.vehicle.v_ned for x in r])
        self.va = np.array([x.vehicle.a_ned for x in r])
        self.yaw = np.array([x.vehicle.yaw for x in r])
        self.yaw_rate = np.array([x.yaw_rate for x in r])
        self.ned = np.array([x.ee is not None for x in r])
        self.tool = np.array([x.ee.p_ned if x.ee is not None else x.arm_frd.p_frd for x in r])
        self.tool_v = np.array([x.ee.v_ned if x.ee is not None else x.arm_frd.v_frd for x in r])
        self.tool_a = np.array([x.ee.a_ned if x.ee is not None else x.arm_frd.a_frd for x in r])
        self.tool_ned = np.array(
            [x.ee.p_ned if x.ee is not None else x.vehicle.p_ned + rz(x.vehicle.yaw, x.arm_frd.p_frd) for x in r]
        )
        self.force = np.array([np.nan if x.contact is None else x.contact.force_n for x in r])
        self.step = np.array([x.step_index for x in r])
        self.phase = np.array([x.phase for x in r])

    def window(self, step=None, phase=None):
        m = np.ones(len(self.refs), bool)
        if step is not None:
            m &= self.step == step
        if phase is not None:
            m &= self.phase == phase
        return np.flatnonzero(m)


def assert_continuous(run: Run, v_max, a_max, yaw_rate_max=0.5, force_rate_max=10.0):
    """Position/velocity of vehicle, yaw, tool (in NED and in its own frame) and force have
    per-sample jumps bounded by the largest speed/acceleration the profiles allow."""
    dt = run.dt
    tol = 1.0 + 1e-6
    # The touchdown stop: at contact the references stop at once (velocity to 0 in one sample,
    # position continuous); elsewhere the velocity is continuous.
    stop = touchdown_stops(run)
    for k in np.flatnonzero(stop):
        assert np.linalg.norm(run.vv[k + 1]) == 0.0 and np.linalg.norm(run.tool_v[k + 1]) == 0.0
    assert np.max(np.linalg.norm(np.diff(run.vp, axis=0), axis=1)) <= v_max * dt * tol
    assert np.max(np.linalg.norm(np.diff(run.vv, axis=0), axis=1)[~stop]) <= a_max * dt * tol
    dyaw = np.abs(np.remainder(np.diff(run.yaw) + math.pi, 2 * math.pi) - math.pi)
    assert np.max(dyaw) <= yaw_rate_max * dt * tol
    assert np.max(np.abs(np.diff(run.yaw_rate))) <= 1.0 * dt * tol
    # The tool in NED is continuous even where its reference switches frame (FRD <-> NED).
    tool_speed = v_max + 0.5 * 0.5  # vehicle speed + yaw rate x arm reach
    assert np.max(np.linalg.norm(np.diff(run.tool_ned, axis=0), axis=1)) <= tool_speed * dt * tol
    same = run.ned[1:] == run.ned[:-1]
    assert np.max(np.linalg.norm(np.diff(run.tool, axis=0), axis=1)[same]) <= v_max * dt * tol
    assert np.max(np.linalg.norm(np.diff(run.tool_v, axis=0), axis=1)[same & ~stop]) <= a_max * dt * tol
    # Frame switches happen at rest: the sample before the switch may be up to one step before
    # its min-jerk move ends, where the speed is 30 d dt^2 / T^3 (d, T: the move; 4e-6 m/s for a
    # 3 cm retract over 0.6 s), so "at rest" is 1e-5 m/s.
    switch = np.flatnonzero(~same)
    for k in switch:
        for j in (k, k + 1):
            assert np.linalg.norm(run.tool_v[j]) < 1e-5 and np.linalg.norm(run.vv[j]) < 1e-5
    # The contact force starts and ends at zero and ramps smoothly.
    f = run.force
    on = ~np.isnan(f)
    if on.any():
        edges = np.flatnonzero(np.diff(on.astype(int)) != 0)
        for k in edges:
            inside = k if on[k] else k + 1
            assert f[inside] < force_rate_max * dt
        both = on[1:] & on[:-1]
        assert np.max(np.abs(np.diff(f))[both]) <= force_rate_max * dt * tol
    return switch


def touchdown_stops(run: Run) -> np.ndarray:
    """Mask over sample pairs (k, k+1): the approach stopped by contact between them."""
    return (run.phase[:-1] == "approach") & (run.phase[1:] == "contact")


def assert_derivatives_consistent(run: Run, accel_jumps: int):
    """Velocity = d(position)/dt everywhere; acceleration = d(velocity)/dt and continuous
    except at exactly ``accel_jumps`` samples (where the path curvature changes at speed).

    Central differences over a 1 ms step are off by ~jerk dt^2/6 where the jerk is smooth
    and by |jerk jump| dt/4 where it jumps (profile starts: <= ~12 m/s^3 here), hence the
    1e-4 m/s and 1e-2 m/s^2 bounds; a true acceleration jump (>= 0.1 m/s^2 here) shows as a
    per-sample change far above any jerk times dt (0.05 m/s^2 threshold)."""
    dt = run.dt
    # the samples around a touchdown stop (a velocity step by design) are left out
    stopped = np.zeros(len(run.refs), bool)
    for k in np.flatnonzero(touchdown_stops(run)):
        stopped[max(0, k - 1) : k + 3] = True
    for p, v, a, frame in ((run.vp, run.vv, run.va, None), (run.tool, run.tool_v, run.tool_a, run.ned)):
        ok = ~stopped[1:-1]
        if frame is not None:
            ok &= (frame[2:] == frame[1:-1]) & (frame[:-2] == frame[1:-1])
        dp = (p[2:] - p[:-2]) / (2 * dt)
        assert np.max(np.linalg.norm(dp - v[1:-1], axis=1)[ok]) < 1e-4
        pair_ok = np.ones(len(p) - 1, bool) if frame is None else frame[1:] == frame[:-1]
        pair_ok = pair_ok & ~stopped[1:]
        jumps = np.flatnonzero((np.linalg.norm(np.diff(a, axis=0), axis=1) > 0.05) & pair_ok)  # between k, k+1
        assert len(jumps) == accel_jumps
        dv = (v[2:] - v[:-2]) / (2 * dt)
        err = np.linalg.norm(dv - a[1:-1], axis=1)
        near = np.zeros(len(err), bool)
        for k in jumps:
            near[max(0, k - 2) : k + 2] = True
        assert np.max(err[ok & ~near]) < 1e-2
    dyaw = np.remainder(run.yaw[2:] - run.yaw[:-2] + math.pi, 2 * math.pi) - math.pi
    assert np.max(np.abs(dyaw / (2 * dt) - run.yaw_rate[1:-1])) < 1e-4


# ---------------------------------------------------------------------------------------
# Profiles
# ---------------------------------------------------------------------------------------
def test_minjerk_duration_from_speed_and_acceleration():
    # the expected values are minjerk_duration's own expressions, evaluated the same way: exact
    assert minjerk_duration(1.0, 0.5, 1.0) == 1.875 * 1.0 / 0.5  # speed-limited
    short = minjerk_duration(0.01, 0.5, 1.0)  # acceleration-limited
    assert short == math.sqrt(10 / math.sqrt(3) * 0.01 / 1.0)
    assert minjerk_duration(0.0, 0.5, 1.0) == 0.0
    assert minjerk_duration(-1.0, 0.5, 1.0) == minjerk_duration(1.0, 0.5, 1.0)


@pytest.mark.parametrize(
    "length, speed, accel", [(0.2, 0.1, 0.25), (0.01, 0.1, 0.25), (1.0, 0.02, 0.25), (0.0375, 0.1, 0.25)]
)
def test_ramp_profile_speed_accel_and_timing(length, speed, accel):
    prof = RampProfile(length, speed, accel)
    n = int(math.ceil(prof.duration / min(prof.duration / 20000, prof.ramp_time / 500)))
    ts = np.linspace(0.0, prof.duration, n + 1)  # fine enough to resolve the ramps
    s, sd, sdd = np.array([prof.sample(t) for t in ts]).T
    # sample() returns the literal end values at t <= 0 and t >= duration (linspace ends on it)
    assert s[0] == 0.0 and sd[0] == 0.0 and s[-1] == length and sd[-1] == 0.0 and sdd[-1] == 0.0
    assert np.all(np.diff(s) >= 0.0)
    assert np.max(sd) <= speed * (1 + 1e-12)
    assert np.max(np.abs(sdd)) <= accel * (1 + 1e-6)
    assert np.max(np.abs(sdd)) == pytest.approx(accel, rel=1e-4)  # the ramps use the full acceleration
    ramp = 1.875 * prof.peak_speed / accel
    if length >= speed * 1.875 * speed / accel:
        # the speed is kept as given, and the duration is RampProfile's own expression: exact
        assert prof.peak_speed == speed
        assert prof.duration == length / speed + 1.875 * speed / accel
    else:
        assert prof.peak_speed == math.sqrt(length * accel / 1.875)  # the same expression: exact
        # length / V equals the ramp time only analytically: a handful of roundings apart
        assert prof.duration == pytest.approx(2 * ramp, rel=ulps(16))
    # Velocity and acceleration are the derivatives of s.
    h = ts[1] - ts[0]
    np.testing.assert_allclose(np.gradient(s, h)[1:-1], sd[1:-1], atol=speed * 1e-4)
    np.testing.assert_allclose(np.gradient(sd, h)[1:-1], sdd[1:-1], atol=accel * 1e-3)


def test_plane_path_circle_radius_exact_and_corners():
    plan = load_mission(MISSIONS / "mission2.yaml").mission
    ee = plan.steps[5]
    path = PlanePath(ee.segments, ee.start_uv, ee.speed, ee.accel)
    # Runs: 4 corner stops (the square's corners), the last run passes the start point at speed.
    assert len(path.runs) == 5
    # corners (0.1 m coordinates) and run lengths (<= 0.73 m) are sums of a few segment ends or
    # lengths: a few ulp of those sizes
    np.testing.assert_allclose(path.corners(), [[-0.1, 0.1], [0.1, 0.1], [0.1, -0.1], [-0.1, -0.1]], atol=ulps(16, 0.1))
    lengths = [0.1, 0.2, 0.2, 0.2, 0.1 + 2 * math.pi * 0.1]
    assert [r[2].length for r in path.runs] == pytest.approx(lengths, abs=ulps(16, max(lengths)))
    ramp = 1.875 * 0.1 / ee.accel
    # five runs of L / V + ramp, from those lengths, summed: a few roundings each
    assert path.duration == pytest.approx(sum(L / 0.1 + ramp for L in lengths), rel=ulps(16))
    # The arc: from passing the start point until the end, exactly on the radius-0.1 circle.
    t_arc = path.run_start_s[4] + ramp + (0.1 - 0.1 * ramp / 2) / 0.1
    ts = np.linspace(t_arc, path.duration, 5001)
    pts = np.array([path.sample(t)[0] for t in ts])
    # centre at the origin: hypot(r cos phi, r sin phi) is r to a few roundings
    np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 1]), 0.1, atol=ulps(16, 0.1), rtol=0)
    p_arc0, v_arc0, _ = path.sample(t_arc)
    np.testing.assert_allclose(p_arc0, [-0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(v_arc0, [0.0, 0.1], atol=1e-12)  # passes the tangent junction at speed
    # the end angle (about 3 pi) is a few ulp off; the end point by that times r
    np.testing.assert_allclose(path.sample(path.duration)[0], [-0.1, 0.0], atol=ulps(8, 3 * math.pi * 0.1))
    # At every run boundary the path is at the corner and at rest: sample() evaluates the run's
    # first segment at s = 0, as corners() does, with zero speed and acceleration: exact.
    for t0, corner in zip(path.run_start_s[1:], path.corners()):
        p, v, a = path.sample(t0)
        np.testing.assert_array_equal(p, corner)
        assert np.hypot(*v) == 0.0 and np.hypot(*a) == 0.0


def test_plane_path_tiny_direction_change_is_passed_and_a_larger_one_stops():
    from uam_fc.mission import LineSegment

    def seg(a, b):
        return LineSegment(np.array(a, float), np.array(b, float))

    small = 0.5 * CORNER_ANGLE
    kink = [seg([0, 0], [0.1, 0]), seg([0.1, 0], [0.2, 0.1 * math.tan(small)])]
    assert len(PlanePath(kink, (0, 0), 0.1, 0.25).runs) == 1
    big = 2 * CORNER_ANGLE
    corner = [seg([0, 0], [0.1, 0]), seg([0.1, 0], [0.2, 0.1 * math.tan(big)])]
    assert len(PlanePath(corner, (0, 0), 0.1, 0.25).runs) == 2


# ---------------------------------------------------------------------------------------
# Min-jerk steps
# ---------------------------------------------------------------------------------------
def test_takeoff_goto_land_endpoints_exact_and_peak_speed():
    plan = plan_of(
        [
            {"type": "takeoff", "altitude": 1.0, "speed": 0.5},
            {"type": "goto", "position": [1.0, 0.0, -1.0], "speed": 0.5},
            {"type": "land", "speed": 0.3},
        ]
    )
    start = StartState(np.array([0.2, -0.1, 0.05]), 0.3, HANGING)
    seq = MissionSequencer(plan, start)
    r0 = seq.reference(0.0)
    np.testing.assert_array_equal(r0.vehicle.p_ned, start.p_ned)
    assert r0.vehicle.yaw == 0.3 and np.all(r0.vehicle.v_ned == 0.0)
    T_to = 1.875 * 1.0 / 0.5
    mid = seq.reference(T_to / 2)
    assert -mid.vehicle.v_ned[2] == pytest.approx(0.5, rel=1e-12)  # peak speed = speed
    r = seq.reference(T_to)
    assert r.step_index == 1 and r.step_type == "goto"
    np.testing.assert_array_equal(r.vehicle.p_ned, [0.2, -0.1, 0.05 - 1.0])  # exact
    assert np.all(r.vehicle.v_ned == 0.0) and np.all(r.vehicle.a_ned == 0.0)
    d = float(np.linalg.norm([0.8, 0.1, -0.05]))
    T_goto = 1.875 * d / 0.5
    mid = seq.reference(T_to + T_goto / 2)
    assert np.linalg.norm(mid.vehicle.v_ned) == pytest.approx(0.5, rel=1e-12)
    r = seq.reference(T_to + T_goto)
    np.testing.assert_array_equal(r.vehicle.p_ned, [1.0, 0.0, -1.0])
    assert r.step_type == "land" and r.vehicle.yaw == 0.3
    T_land = 1.875 * (1.05) / 0.3
    r = seq.reference(T_to + T_goto + T_land + 1e-9)  # exact once the profile has ended
    # the sum of three durations, the goto's distance computed two ways: a few roundings
    assert seq.status().step_start_s == pytest.approx(T_to + T_goto + T_land, rel=ulps(16))
    np.testing.assert_array_equal(r.vehicle.p_ned, [1.0, 0.0, 0.05])  # back to the takeoff z
    assert r.done and r.phase == "done" and r.step_index == 2
    # The arm hangs body-fixed throughout.
    np.testing.assert_array_equal(r.arm_frd.p_frd, HANGING)
    assert r.ee is None and r.contact is None and not r.ee_tracking


def test_goto_yaw_turns_the_short_way_and_is_rate_limited():
    plan = plan_of([{"type": "goto", "position": [0.0, 0.0, -1.0], "yaw": -3.0, "yaw_rate": 0.2}], start="air")
    seq = MissionSequencer(plan, StartState(np.array([0.0, 0.0, -1.0]), 3.0, HANGING))
    dyaw = 2 * math.pi - 6.0  # +0.283 rad through +-pi
    T = max(1.875 * dyaw / 0.2, math.sqrt(10 / math.sqrt(3) * dyaw / 1.0))
    mid = seq.reference(T / 2)
    assert mid.yaw_rate == pytest.approx(0.2 if T == 1.875 * dyaw / 0.2 else 1.875 * dyaw / T, rel=1e-12)
    assert mid.yaw_rate > 0
    assert abs(mid.vehicle.yaw) == pytest.approx(math.pi, abs=1e-12)
    end = seq.reference(T)
    # T is the sequencer's own duration expression, so the blend has ended (s = 1) and returns
    # the target yaw itself: exact
    assert end.vehicle.yaw == -3.0 and end.done


def test_arm_move_frd_and_ned_targets_and_frame_conversion():
    plan = plan_of(
        [
            {"type": "arm_move", "target_frd": [0.2, 0.0, 0.25], "duration": 2.0},
            {"type": "arm_move", "target_ned": [1.3, 0.2, -1.2], "speed": 0.1},
            {"type": "hold", "duration": 1.0},
            {"type": "goto", "position": [1.5, 0.0, -1.5], "yaw": 0.5},
        ],
        start="air",
    )
    start = StartState(np.array([1.0, 0.0, -1.5]), 0.4, HANGING)
    seq = MissionSequencer(plan, start)
    r = seq.reference(1.0)
    assert r.step_type == "arm_move" and r.arm_frd is not None and not r.ee_tracking
    # _smooth(1/2) is exactly 1/2, and a0 / 2 + a1 / 2 rounds once, like (a0 + a1) / 2: exact
    np.testing.assert_array_equal(r.arm_frd.p_frd, (HANGING + [0.2, 0.0, 0.25]) / 2)
    np.testing.assert_array_equal(r.vehicle.p_ned, start.p_ned)  # the vehicle holds
    r = seq.reference(2.0)
    assert r.step_index == 1 and r.ee is not None and r.arm_frd is None and r.ee_tracking
    p0 = start.p_ned + rz(0.4, [0.2, 0.0, 0.25])
    np.testing.assert_allclose(r.ee.p_ned, p0, atol=POS_ATOL)  # same point, now world-fixed
    T = minjerk_duration(np.linalg.norm(np.array([1.3, 0.2, -1.2]) - p0), 0.1, 0.5)
    r = seq.reference(2.0 + T + 1e-9)
    assert r.step_type == "hold" and r.ee_tracking
    np.testing.assert_array_equal(r.ee.p_ned, [1.3, 0.2, -1.2])
    r = seq.reference(3.0 + T + 1e-9)
    assert r.step_type == "goto" and r.arm_frd is not None
    np.testing.assert_allclose(r.arm_frd.p_frd, rz(-0.4, np.array([1.3, 0.2, -1.2]) - start.p_ned), atol=POS_ATOL)


# ---------------------------------------------------------------------------------------
# Continuity over whole missions
# ---------------------------------------------------------------------------------------
ALL_STEPS = [
    {"type": "takeoff", "altitude": 1.2, "speed": 0.5},
    {"type": "goto", "position": [1.0, 0.5, -1.5], "yaw": 2.9, "speed": 0.5},
    {"type": "arm_move", "target_frd": [0.15, 0.0, 0.25], "speed": 0.1},
    {"type": "hold", "duration": 0.5},
    {"type": "arm_move", "target_ned": [0.9, 0.55, -1.2], "duration": 1.5},
    {"type": "goto", "position": [1.2, 0.5, -1.3], "yaw": -2.9, "speed": 0.4},  # yaw crosses +-pi
    {
        "type": "ee_path",
        "plane": {"point": [1.1, 0.4, -1.0], "normal": [0.1, 0.2, -1.0]},
        "start": [0.0, 0.0],
        "speed": 0.1,
        "force": 2.0,
        "posture_frd": [0.15, 0.0, 0.25],
        "segments": [
            {"line": {"to": [0.1, 0.0]}},
            {"arc": {"center": [0.1, 0.05], "angle": 3.141592653589793}},  # tangent to the line
            {"line": {"by": [-0.1, 0.0]}},  # tangent to the arc's end
            {"line": {"by": [0.0, -0.1]}},  # corner
            {"arc": {"center_by": [0.0, 0.03], "angle": -6.283185307179586}},  # corner (radial start)
        ],
    },
    {
        "type": "ee_path",
        "plane": {"point": [1.1, 0.4, -1.0], "normal": [0.0, 0.0, -1.0]},
        "speed": 0.05,
        "force": 0.0,
        "segments": [{"line": {"by": [0.05, 0.05]}}],
    },
    {"type": "hold", "duration": 1.0},
    {"type": "land", "speed": 0.3},
]


def test_every_step_type_is_continuous_in_position_and_velocity():
    plan = plan_of(ALL_STEPS)
    planes = {i: s.plane for i, s in enumerate(plan.steps) if s.type == "ee_path"}
    run = Run(plan, contact_plane=planes)
    assert run.refs[-1].done
    visited = {(run.refs[k].step_type, run.refs[k].phase) for k in range(len(run.refs))}
    for phase in ("transfer", "approach", "contact", "press", "dwell", "path", "release", "retract"):
        assert ("ee_path", phase) in visited
    assert {"takeoff", "goto", "arm_move", "hold", "land"} <= {t for t, _ in visited}
    switches = assert_continuous(run, v_max=0.5, a_max=1.0, force_rate_max=2.0 * 1.875 / 1.0)
    assert len(switches) >= 4  # FRD -> NED -> FRD -> NED (ee_path) ... NED -> FRD (land)
    # Curvature jumps at speed: line -> arc and arc -> line of the first path (2).
    assert_derivatives_consistent(run, accel_jumps=2)
    assert not run.seq.status().warnings


def test_mission2_reference_continuity_path_timing_and_geometry():
    mf = load_mission(MISSIONS / "mission2.yaml")
    ee = mf.mission.steps[5]
    run = Run(mf.mission, contact_plane=ee.plane, contact_w=0.0)
    assert run.refs[-1].done and not run.seq.status().warnings
    assert_continuous(run, v_max=0.5, a_max=1.0, force_rate_max=2.0 * 1.875 / ee.force_ramp)
    assert_derivatives_consistent(run, accel_jumps=1)  # line -> circle at speed
    P = ee.plane
    path_k = run.window(step=5, phase="path")
    # Timing: the path phase lasts sum(L_i / V + 1.875 V / A) over the 5 runs between stops.
    lengths = [0.1, 0.2, 0.2, 0.2, 0.1 + 2 * math.pi * 0.1]
    ramp = 1.875 * ee.speed / ee.accel
    expected = sum(L / ee.speed + ramp for L in lengths)
    measured = run.t[path_k[-1] + 1] - run.t[path_k[0]]
    assert measured == pytest.approx(expected, abs=2 * DT)
    # Length: the integral of the speed is the square's perimeter plus the circle.
    speed = np.linalg.norm(run.tool_v[path_k], axis=1)
    assert np.sum(speed) * DT == pytest.approx(0.8 + 2 * math.pi * 0.1, abs=2e-4)
    assert np.max(speed) <= ee.speed * (1 + 1e-12)
    uvw = np.array([P.coords(p) for p in run.tool[path_k]])
    # On the plane at the height where the contact stopped the approach, inside the surface.
    assert np.ptp(uvw[:, 2]) < 1e-12
    w = uvw[0, 2]
    # contact is seen one tick after the reference crosses, and the reference stops there at
    # once (the tick it is seen): at most 2 ticks of approach past the plane
    assert -ee.approach_speed * 2 * DT - 1e-9 <= w <= 0.0
    # The reference stops at each square corner, passing exactly through it.
    for corner in ([-0.1, 0.1], [0.1, 0.1], [0.1, -0.1], [-0.1, -0.1]):
        d = np.hypot(uvw[:, 0] - corner[0], uvw[:, 1] - corner[1])
        k = np.argmin(d)
        assert d[k] < 1e-9 and speed[k] < 1e-6
    # The circle: after passing the start point at speed, radius 0.1 about the plane point exactly.
    t0 = run.t[path_k[0]]
    ends = np.cumsum([L / ee.speed + ramp for L in lengths])
    t_arc = t0 + ends[3] + ramp + (0.1 - ee.speed * ramp / 2) / ee.speed
    arc = run.t[path_k] > t_arc + DT
    np.testing.assert_allclose(np.hypot(uvw[arc, 0], uvw[arc, 1]), 0.1, atol=1e-12, rtol=0)
    k_pass = np.argmin(np.abs(run.t[path_k] - t_arc))
    assert speed[k_pass] == pytest.approx(ee.speed, rel=1e-9)
    # Force: 2 N throughout the path, normal = plane normal.
    assert np.all(run.force[path_k] == ee.force)
    np.testing.assert_array_equal(run.refs[path_k[0]].contact.normal_ned, P.normal_ned)
    # Vehicle = tool - R_z(yaw) posture during the whole step.
    step_k = run.window(step=5)
    offset = rz(0.0, ee.posture_frd)
    after_transfer = step_k[run.phase[step_k] != "transfer"]
    np.testing.assert_allclose(run.vp[after_transfer], run.tool[after_transfer] - offset, atol=POS_ATOL)
    assert np.all(run.ned[step_k]) and all(run.refs[k].ee_tracking for k in step_k)


def test_mission1_is_continuous_and_ends_done():
    run = Run(load_mission(MISSIONS / "mission1.yaml").mission)
    assert_continuous(run, v_max=0.5, a_max=1.0)
    assert_derivatives_consistent(run, accel_jumps=0)
    assert run.refs[-1].done and run.refs[-1].phase == "done" and run.refs[-1].step_index == 4
    assert np.all(~run.ned) and all(r.contact is None for r in run.refs)
    done = [r for r in run.refs if r.done]
    assert run.t[np.argmax([r.done for r in run.refs])] == 26.0  # tick 26000 * 1e-3 rounds to 26.0 exactly
    for r in done:  # references frozen once done
        np.testing.assert_array_equal(r.vehicle.p_ned, [1.0, 0.0, -1.5])
        np.testing.assert_array_equal(r.arm_frd.p_frd, [0.2, 0.0, 0.25])
        assert np.all(r.vehicle.v_ned == 0.0)


# ---------------------------------------------------------------------------------------
# Events
# ---------------------------------------------------------------------------------------
def test_contact_on_a_higher_surface_sets_the_path_height():
    mf = load_mission(MISSIONS / "mission2.yaml")
    ee = mf.mission.steps[5]
    run = Run(mf.mission, contact_plane=ee.plane, contact_w=0.012)  # the real table is 12 mm higher
    k = run.window(step=5, phase="path")
    w = ee.plane.coords(run.tool[k[0]])[2]
    assert 0.012 - 2 * ee.approach_speed * DT - 1e-9 <= w <= 0.012 + 1e-9  # stopped where contact was seen
    status_contact = [r for r in run.refs if r.phase == "contact"]
    assert status_contact and status_contact[0].contact.force_n == 0.0
    assert not run.seq.status().warnings
    assert_continuous(run, v_max=0.5, a_max=1.0, force_rate_max=2.0 * 1.875 / ee.force_ramp)


def test_no_contact_gives_a_warning_skips_the_path_and_retracts():
    mf = load_mission(MISSIONS / "mission2.yaml")
    ee = mf.mission.steps[5]
    run = Run(mf.mission, contact_plane=None)
    assert run.refs[-1].done
    phases = set(run.phase[run.window(step=5)])
    assert phases == {"transfer", "approach", "retract"}
    (warning,) = run.seq.status().warnings
    assert warning.startswith("steps[5] (ee_path): no contact within 0.05 m")
    k = run.window(step=5, phase="approach")
    assert ee.plane.coords(run.tool[k[-1] + 1])[2] == pytest.approx(-ee.search_depth, abs=1e-6)
    k = run.window(step=5, phase="retract")
    # (the next sample is already <= 1 ms into the following goto, which starts at rest: ~1e-11 m)
    assert ee.plane.coords(run.tool_ned[k[-1] + 1])[2] == pytest.approx(ee.standoff, abs=1e-9)
    assert all(r.contact is None for r in run.refs)
    assert_continuous(run, v_max=0.5, a_max=1.0)


def test_in_contact_outside_the_approach_is_ignored():
    plan = load_mission(MISSIONS / "mission1.yaml").mission
    a = Run(plan)
    seq = MissionSequencer(plan, StartState(np.zeros(3), 0.0, HANGING))
    refs = [seq.reference(k * DT, in_contact=True) for k in range(len(a.refs))]
    for r, s in zip(a.refs, refs):
        np.testing.assert_array_equal(r.vehicle.p_ned, s.vehicle.p_ned)
        assert s.contact is None


def test_tolerance_waits_for_the_vehicle_or_times_out():
    steps = [
        {"type": "goto", "position": [1.0, 0.0, -1.0], "speed": 0.5, "tolerance": 0.05, "timeout": 2.0},
        {"type": "hold", "duration": 1.0},
    ]
    plan = plan_of(steps, start="air")
    start = StartState(np.array([0.0, 0.0, -1.0]), 0.0, HANGING)
    T = 1.875 / 0.5
    # A vehicle that tracks the reference: the step ends at the first call after the profile.
    seq = MissionSequencer(plan, start)
    for k in range(int(T / DT) + 3):
        r = seq.reference(k * DT, vehicle_p_ned=np.array([1.0, 0.0, -1.0]) if k * DT >= T else np.zeros(3))
    assert r.step_type == "hold"
    assert T <= seq.status().step_start_s <= T + 2 * DT
    # A vehicle that never arrives (or no measurement): wait `timeout`, then a warning.
    for vp in (np.array([0.5, 0.0, -1.0]), None):
        seq = MissionSequencer(plan, start)
        seen_wait = False
        for k in range(int((T + 2.5) / DT)):
            r = seq.reference(k * DT, vehicle_p_ned=vp)
            seen_wait |= r.phase == "wait"
        assert seen_wait and r.step_type == "hold"
        assert seq.status().step_start_s == pytest.approx(T + 2.0, abs=1e-12)
        (w,) = seq.status().warnings
        assert w.startswith("steps[0] (goto): not within 0.05 m")


def test_after_the_retract_the_tool_waits_for_the_vehicle_before_it_goes_body_fixed():
    """A vehicle that sank when the contact let go keeps the tool world-fixed (phase settle) until
    it is back within release_tolerance; one that never gets there ends the wait after
    release_timeout with a warning. The next step only then holds the tool body-fixed."""
    plan = load_mission(MISSIONS / "mission2.yaml").mission
    start = StartState(np.zeros(3), 0.0, HANGING)

    def fly(sink_until_s):
        seq = MissionSequencer(plan, start)
        t_settle = t_next = p_meas = None
        released = False
        k = 0
        while t_next is None and k * DT < 200.0:
            t = k * DT
            r = seq.reference(t, in_contact=True, vehicle_p_ned=p_meas)
            if r.phase == "settle" and t_settle is None:
                t_settle = t
            if t_settle is not None:
                assert r.phase == "settle" or r.step_type == "goto"
                if r.phase == "settle":
                    assert r.ee is not None and r.arm_frd is None  # the tool stays world-fixed
                else:
                    t_next = t
            # the vehicle on its reference (one tick late), but 5 cm below it from the release
            # on until sink_until_s after the settle began
            released = released or r.phase == "release"
            sunk = released and (t_settle is None or t + DT - t_settle < sink_until_s)
            p_meas = r.vehicle.p_ned + (np.array((0.0, 0.0, 0.05)) if sunk else 0.0)
            k += 1
        return seq, t_settle, t_next

    seq, t0, t1 = fly(1.0)  # back after 1 s: the wait ends then, without a warning
    assert t0 is not None and 1.0 <= t1 - t0 <= 1.0 + 2 * DT and not seq.status().warnings
    seq, t0, t1 = fly(10.0)  # never back within the timeout (3 s)
    assert t1 - t0 == pytest.approx(3.0, abs=2 * DT)
    (w,) = seq.status().warnings
    assert "not within 0.01 m of its reference 3.0 s after the retract" in w


# ---------------------------------------------------------------------------------------
# Determinism, schedule, inputs
# ---------------------------------------------------------------------------------------
def test_deterministic_and_reset_reproduces():
    plan = load_mission(MISSIONS / "mission2.yaml").mission
    P = plan.steps[5].plane
    a = Run(plan, contact_plane=P, dt=2e-3)
    b = Run(plan, contact_plane=P, dt=2e-3)
    for name in ("vp", "vv", "va", "yaw", "tool", "tool_v", "tool_a", "force"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert any(a.in_contact)
    seq = a.seq
    seq.reset()  # replaying the same calls gives the same references
    replay = [seq.reference(a.t[k], in_contact=a.in_contact[k]) for k in range(len(a.refs))]
    assert [r.phase for r in replay] == list(a.phase)
    np.testing.assert_array_equal([r.vehicle.p_ned for r in replay], a.vp)
    np.testing.assert_array_equal([r.ee.p_ned if r.ee is not None else r.arm_frd.p_frd for r in replay], a.tool)


def test_schedule_does_not_depend_on_the_call_rate():
    plan = load_mission(MISSIONS / "mission1.yaml").mission

    def starts(dt):
        seq = MissionSequencer(plan, StartState(np.zeros(3), 0.0, HANGING))
        out, k = {}, 0
        while True:
            r = seq.reference(k * dt)
            out.setdefault(r.step_index, seq.status().step_start_s)
            if r.done:
                return out, seq.status().step_start_s
            k += 1

    # step starts are sums of step durations, not of call times: bit-identical
    assert starts(1e-3) == starts(7.3e-3) == starts(0.5)


def test_zero_hold_is_a_no_op_and_big_time_steps_skip_through_steps():
    plan = plan_of(
        [
            {"type": "takeoff", "altitude": 1.0, "duration": 2.0},
            {"type": "hold", "duration": 0.0},
            {"type": "hold", "duration": 1.0},
        ]
    )
    seq = MissionSequencer(plan, StartState(np.zeros(3), 0.0, HANGING))
    r = seq.reference(2.5)
    assert r.step_index == 2 and seq.status().step_start_s == 2.0  # 2 + 0 s: exact
    r = seq.reference(100.0)
    assert r.done and seq.status().step_start_s == 3.0  # 2 + 0 + 1 s: exact


def test_bad_inputs_are_rejected():
    plan = plan_of([{"type": "takeoff", "altitude": 1.0}])
    seq = MissionSequencer(plan, StartState(np.zeros(3), 0.0, HANGING))
    seq.reference(1.0)
    seq.reference(1.0)  # the same time again is fine
    with pytest.raises(ValueError, match="must not decrease"):
        seq.reference(0.5)
    with pytest.raises(ValueError, match="finite and >= 0"):
        seq.reference(float("nan"))
    with pytest.raises(ValueError, match="finite and >= 0"):
        MissionSequencer(plan, StartState(np.zeros(3), 0.0, HANGING)).reference(-1.0)
    with pytest.raises(ValueError, match="finite 3-vectors"):
        MissionSequencer(plan, StartState(np.zeros(2), 0.0, HANGING))
    with pytest.raises(ValueError, match="finite 3-vectors"):
        MissionSequencer(plan, StartState(np.zeros(3), 0.0, np.array([0.0, np.inf, 0.0])))
    with pytest.raises(ValueError, match="yaw must be finite"):
        MissionSequencer(plan, StartState(np.zeros(3), float("nan"), HANGING))


def test_ee_path_without_start_begins_under_the_tool():
    steps = [
        {"type": "arm_move", "target_frd": [0.15, 0.0, 0.25], "duration": 2.0},
        {
            "type": "ee_path",
            "plane": {"point": [0.0, 0.0, -1.0], "normal": [0.0, 0.0, -1.0]},
            "speed": 0.1,
            "force": 1.0,
            "segments": [{"line": {"by": [0.0, 0.1]}}],
        },
    ]
    plan = plan_of(steps, start="air")
    start = StartState(np.array([0.3, 0.2, -1.3]), 0.5, HANGING)
    run = Run(plan, start=start, contact_plane=plan.steps[1].plane)
    tool0 = start.p_ned + rz(0.5, [0.15, 0.0, 0.25])
    k = run.window(step=1, phase="path")
    uv0 = plan.steps[1].plane.coords(run.tool[k[0]])
    np.testing.assert_allclose(uv0[:2], tool0[:2], atol=1e-12)  # (u, v) = (north, east) for a floor
    uv1 = plan.steps[1].plane.coords(run.tool[k[-1] + 1])
    np.testing.assert_allclose(uv1[:2], tool0[:2] + [0.0, 0.1], atol=1e-12)
    # The transfer went straight down the normal.
    kt = run.window(step=1, phase="transfer")
    np.testing.assert_allclose(run.tool[kt][:, :2], np.tile(tool0[:2], (len(kt), 1)), atol=1e-12)
    assert_continuous(run, v_max=0.5, a_max=1.0, force_rate_max=1.0 * 1.875)
