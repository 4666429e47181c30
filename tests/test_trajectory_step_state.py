"""uam_fc.trajectory.step_states: the state each step starts from, read from the plan alone.

Checked against the sequencer itself: a plan is flown (contact reported once the tool
reference reaches the plane, the vehicle measured at its reference) and, at each step's first
instant, its reference is compared with the step's state: vehicle position and yaw the same
floats where the state knows them, the body-fixed tool the same floats where the reference
holds it body-fixed and nothing but the plan set it, equal to rounding where the reference
holds it in NED or an ee_path left it (and where the first instant the sequencer gives is an
ulp of time past the start). Then the rules one by one: the ground of takeoff and land,
world-fixed arm targets, ee_path headings, and what an ee_path leaves unknown."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tolerances import ulps

from uam_fc.contact_plan import task_heading
from uam_fc.mission import EePathStep, load_mission, mission_from_dict
from uam_fc.trajectory import MissionSequencer, StartState, StepState, step_states

from helpers import REPO as REPO_ROOT

MISSIONS = REPO_ROOT / "config" / "missions"
HANGING = np.array([0.0, 0.0, 0.41])  # tool FRD of the default arm at q = 0
POSTURE = [0.15, 0.0, 0.25]
DT = 0.01
TOOL_ATOL = ulps(64, 2.0)  # a tool turned into NED and back, a few metres from the origin


def plan_of(steps, start="ground"):
    return mission_from_dict({"mission": {"name": "t", "start": start, "steps": steps}}).mission


def rz(yaw, x):
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.asarray(x, dtype=float)


def tilted(tilt, azimuth):
    """Unit normal (NED, out of the surface) of a plane tilted ``tilt`` rad towards ``azimuth``."""
    return [math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth), -math.cos(tilt)]


def ee_path(normal, point=(1.0, 0.0, -1.0), **extra):
    d = {
        "type": "ee_path",
        "plane": {"point": list(point), "normal": list(normal)},
        "start": [-0.05, 0.0],
        "speed": 0.1,
        "force": 2.0,
        "posture_frd": POSTURE,
        "segments": [{"line": {"to": [0.05, 0.0]}}],
    }
    d.update(extra)
    return {k: v for k, v in d.items() if v is not None}


def _fly(plan, start, extra_times=()):
    """Fly ``plan`` at ``DT`` plus ``extra_times``; ``{step index: (start time, reference)}``
    of each step at the first call at or after its start."""
    seq = MissionSequencer(plan, start)
    times = sorted({round(k * DT, 9) for k in range(int(300.0 / DT))} | set(extra_times))
    seen, prev = {}, None
    for t in times:
        in_contact = False
        if prev is not None and prev.ee is not None and not prev.done:
            step = plan.steps[prev.step_index]
            in_contact = isinstance(step, EePathStep) and step.plane.coords(prev.ee.p_ned)[2] <= 0.0
        vp = None if prev is None else prev.vehicle.p_ned
        ref = seq.reference(t, in_contact=in_contact, vehicle_p_ned=vp)
        if not ref.done and ref.step_index not in seen:
            seen[ref.step_index] = (seq.status().step_start_s, ref)
        prev = ref
        if ref.done:
            break
    assert ref.done, "the plan did not finish"
    return seen


def sequencer_step_starts(plan, start):
    """The sequencer's reference at the first instant of each step it flies: a second run
    with calls added at the start times the first one found (the schedule does not change).
    ``{step index: (reference, exact)}``; ``exact``: sampled at the start time itself. A step
    that a time-based one before it hands over to can start one rounding later than
    ``t0 + duration`` (the time it ends at, which its own test ``t - t0 >= duration`` may
    miss); then it is sampled an ulp of time into it, so its moving references are off by
    less than a rounding."""
    first = _fly(plan, start)
    starts = {i: t for i, (t, _) in first.items()}
    extra = set(starts.values()) | {math.nextafter(t, math.inf) for t in starts.values()}
    second = _fly(plan, start, extra_times=extra)
    assert {i: t for i, (t, _) in second.items()} == starts
    out = {}
    for i, (t, ref) in second.items():
        assert ref.t_s in (t, math.nextafter(t, math.inf))
        out[i] = (ref, ref.t_s == t)
    return out


def assert_matches_sequencer(plan, start):
    """Each step's state against the sequencer's reference at the step's start; returns the
    states and the number of steps compared exactly."""
    states = step_states(plan, start)
    assert len(states) == len(plan.steps)
    refs = sequencer_step_starts(plan, start)
    assert set(refs) == set(range(len(plan.steps)))
    exact_count = 0
    for i, (ref, at_start) in refs.items():
        st, where = states[i], f"steps[{i}] ({plan.steps[i].type})"
        p, yaw = tuple(float(x) for x in ref.vehicle.p_ned), float(ref.vehicle.yaw)
        after_ee_path = any(isinstance(s, EePathStep) for s in plan.steps[:i])
        exact = at_start and not after_ee_path  # an ee_path's posture is known to rounding
        exact_count += exact
        if st.p_ned is not None:
            if at_start:
                assert st.p_ned == p, where
            else:
                np.testing.assert_allclose(st.p_ned, p, rtol=0.0, atol=TOOL_ATOL, err_msg=where)
        if st.yaw is not None:  # exact: every posture an ee_path here turns by is the plan's own
            if at_start:
                assert st.yaw == yaw, where
            else:
                assert st.yaw == pytest.approx(yaw, abs=1e-12), where
        if st.tool_frd is None:
            continue
        if exact and ref.arm_frd is not None:
            assert st.tool_frd == tuple(float(x) for x in ref.arm_frd.p_frd), where
        else:
            body = ref.arm_frd.p_frd if ref.arm_frd is not None else rz(-yaw, ref.ee.p_ned - ref.vehicle.p_ned)
            np.testing.assert_allclose(st.tool_frd, body, rtol=0.0, atol=TOOL_ATOL, err_msg=where)
    return states, exact_count


# ----------------------------------------------------------------------------------
# Against the sequencer
# ----------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["mission1", "mission2"])
@pytest.mark.parametrize(
    "start",
    [StartState(np.zeros(3), 0.0, HANGING), StartState(np.array([0.1, -0.2, 0.05]), 2.5, np.array([0.05, 0.01, 0.4]))],
    ids=["file-start", "moved-start"],
)
def test_shipped_missions_start_each_step_where_the_sequencer_does(name, start):
    plan = load_mission(MISSIONS / f"{name}.yaml").mission
    states, exact = assert_matches_sequencer(plan, start)
    assert exact >= 3
    if name == "mission2":  # the goto after the ee_path: where the path left the vehicle is not known
        i = next(k for k, s in enumerate(plan.steps) if isinstance(s, EePathStep))
        assert states[i].p_ned is not None and states[i + 1].p_ned is None and states[i + 2].p_ned is not None
        np.testing.assert_allclose(states[i + 1].tool_frd, POSTURE, atol=0.0)


def _world_fixed_and_tilted():
    return plan_of(
        [
            {"type": "takeoff", "altitude": 1.5, "speed": 0.5, "tolerance": 0.05},
            {"type": "goto", "position": [0.6, 0.2, -1.5], "yaw": 0.5},
            {"type": "arm_move", "target_ned": [0.8, 0.3, -1.2], "speed": 0.2},
            {"type": "hold", "duration": 0.5},
            {"type": "goto", "position": [0.55, 0.1, -1.35]},  # carries the world-fixed tool body-fixed
            ee_path(tilted(0.4, 0.3)),  # heading from task_heading
            {"type": "goto", "position": [0.0, 0.0, -1.5], "yaw": -2.0},
            {"type": "land", "speed": 0.3},
            {"type": "takeoff", "altitude": 0.5},  # only a takeoff follows a land
        ]
    )


def _headings_and_postures():
    return plan_of(
        [
            {"type": "takeoff", "altitude": 1.4},
            {"type": "goto", "position": [0.7, 0.0, -1.4], "yaw": 3.0},
            {"type": "arm_move", "target_frd": POSTURE, "duration": 1.0},
            ee_path([0.0, 0.0, -1.0], yaw=4.0, posture_frd=None),  # its own yaw (wrapped), the posture it has
            {"type": "arm_move", "target_frd": [0.12, 0.03, 0.28], "duration": 1.0},
            ee_path(tilted(0.5, -2.0), posture_frd=None),  # a turn to task_heading of the posture it has
            ee_path([0.0, 0.0, -1.0], start=None, segments=[{"line": {"by": [0.03, 0.0]}}]),  # from where the tool is
            {"type": "goto", "position": [0.2, 0.1, -1.0]},
            {"type": "land", "ground_z": 0.1},
        ]
    )


def _in_the_air():
    return plan_of(
        [
            {"type": "hold", "duration": 0.5},
            {"type": "arm_move", "target_ned": [1.1, 2.0, -2.6]},
            {"type": "goto", "position": [1.0, 2.5, -3.0], "yaw": -3.1},
            {"type": "land", "ground_z": 0.5},
            {"type": "takeoff", "altitude": 0.5},
        ],
        start="air",
    )


@pytest.mark.parametrize(
    "make, start",
    [
        (_world_fixed_and_tilted, StartState(np.zeros(3), 0.0, HANGING)),
        (_headings_and_postures, StartState(np.array([0.0, 0.0, 0.2]), -0.4, HANGING)),
        (_in_the_air, StartState(np.array([1.0, 2.0, -3.0]), 6.0, np.array([0.1, 0.0, 0.3]))),
    ],
    ids=["world-fixed-and-tilted", "headings-and-postures", "in-the-air"],
)
def test_plans_start_each_step_where_the_sequencer_does(make, start):
    plan = make()
    _, exact = assert_matches_sequencer(plan, start)
    assert exact >= 3


# ----------------------------------------------------------------------------------
# The rules
# ----------------------------------------------------------------------------------
def test_start_is_taken_as_the_sequencer_takes_it():
    plan = plan_of([{"type": "hold", "duration": 1.0}], start="air")
    (st,) = step_states(plan, StartState(np.array([1, 2, -3]), 7.0, np.array([0.1, 0.0, 0.3])))
    assert st == StepState((1.0, 2.0, -3.0), math.remainder(7.0, 2.0 * math.pi), (0.1, 0.0, 0.3))
    p, yaw, tool = st  # unpacks as (vehicle, yaw, body-fixed tool)
    assert all(type(x) is float for x in (*p, yaw, *tool))


def test_plan_or_its_steps():
    plan = _world_fixed_and_tilted()
    start = StartState(np.zeros(3), 0.3, HANGING)
    assert step_states(plan, start) == step_states(plan.steps, start) == step_states(list(plan.steps), start)


def test_takeoff_makes_its_height_the_ground_a_land_returns_to():
    start = StartState(np.array([0.0, 0.0, 0.3]), 0.0, HANGING)
    steps = [
        {"type": "takeoff", "altitude": 1.0},
        {"type": "goto", "position": [1.0, -1.0, -1.5], "yaw": 1.0},
        {"type": "land"},
        {"type": "takeoff", "altitude": 0.5},
        {"type": "land", "ground_z": -0.2},
        {"type": "takeoff", "altitude": 0.5},
    ]
    s = step_states(plan_of(steps), start)
    assert s[1].p_ned == (0.0, 0.0, 0.3 - 1.0)
    assert s[3].p_ned == (1.0, -1.0, 0.3) and s[3].yaw == 1.0  # the land went back to the start's height
    assert s[4].p_ned == (1.0, -1.0, 0.3 - 0.5)
    assert s[5].p_ned == (1.0, -1.0, -0.2)  # a land's own ground_z wins
    # start in the air: a land without a takeoff needs its ground_z (the loader's rule); it is kept
    s = step_states(
        plan_of([{"type": "land", "ground_z": 0.0}, {"type": "takeoff", "altitude": 1.0}], start="air"),
        StartState(np.array([0.5, 0.5, -2.0]), 0.0, HANGING),
    )
    assert s[1].p_ned == (0.5, 0.5, 0.0)


def test_after_an_ee_path_the_vehicle_is_not_known_until_a_goto():
    start = StartState(np.zeros(3), 0.0, HANGING)
    steps = [
        {"type": "takeoff", "altitude": 1.4},
        {"type": "goto", "position": [0.75, 0.0, -1.32]},
        ee_path([0.0, 0.0, -1.0]),
        {"type": "hold", "duration": 1.0},
        {"type": "land"},  # north and east are where the path left the vehicle
        {"type": "takeoff", "altitude": 1.0},  # from a ground taken where that is
        {"type": "goto", "position": [0.0, 0.0, -1.0]},
        {"type": "land"},
        {"type": "takeoff", "altitude": 1.0},
    ]
    s = step_states(plan_of(steps), start)
    assert [x.p_ned is None for x in s] == [False, False, False, True, True, True, True, False, True]
    assert all(x.yaw == 0.0 and x.tool_frd is not None for x in s)
    assert s[3].tool_frd == tuple(POSTURE)  # the posture the path kept
    assert s[6].tool_frd == tuple(POSTURE)


def test_a_world_fixed_arm_target_is_body_fixed_once_the_vehicle_moves():
    start = StartState(np.zeros(3), 0.0, HANGING)
    target = [0.8, 0.3, -1.2]
    steps = [
        {"type": "takeoff", "altitude": 1.5},
        {"type": "goto", "position": [0.6, 0.2, -1.5], "yaw": 0.5},
        {"type": "arm_move", "target_ned": target},
        {"type": "hold", "duration": 1.0},
        {"type": "goto", "position": [0.0, 0.0, -1.5], "yaw": -1.0},
        {"type": "hold", "duration": 1.0},
    ]
    s = step_states(plan_of(steps), start)
    body = rz(-0.5, np.array(target) - np.array([0.6, 0.2, -1.5]))
    for k in (3, 4, 5):  # held in the world until the goto, then carried at that posture
        np.testing.assert_allclose(s[k].tool_frd, body, rtol=0.0, atol=ulps(8, 2.0))
    assert s[3].tool_frd == s[4].tool_frd == s[5].tool_frd
    assert s[5].p_ned == (0.0, 0.0, -1.5) and s[5].yaw == -1.0


def test_what_depends_on_an_unknown_vehicle_is_unknown():
    start = StartState(np.zeros(3), 0.2, HANGING)
    steps = [
        {"type": "takeoff", "altitude": 1.4},
        {"type": "goto", "position": [0.75, 0.0, -1.32]},
        ee_path([0.0, 0.0, -1.0]),
        {"type": "arm_move", "target_ned": [1.0, 0.0, -1.1]},  # where the vehicle is not known
        {"type": "goto", "position": [0.75, 0.0, -1.5]},
        ee_path(tilted(0.5, 1.0), posture_frd=None),  # a heading from an unknown posture
        ee_path(tilted(0.5, 1.0), posture_frd=None, yaw=1.0),  # its own yaw
        ee_path(tilted(0.5, 1.0)),  # and a posture again
        {"type": "hold", "duration": 1.0},
    ]
    s = step_states(plan_of(steps), start)
    assert s[3].tool_frd == tuple(POSTURE) and s[3].yaw == 0.2
    assert s[4].tool_frd is None and s[5].tool_frd is None
    assert s[5].p_ned == (0.75, 0.0, -1.5)
    assert s[6].yaw is None and s[6].tool_frd is None and s[6].p_ned is None
    assert s[7].yaw == 1.0 and s[7].tool_frd is None
    expected = task_heading(tilted(0.5, 1.0), POSTURE, 1.0)
    assert s[8] == StepState(None, expected, tuple(POSTURE))


def test_ee_path_heading_is_the_steps_or_the_task_heading():
    start = StartState(np.zeros(3), 0.3, HANGING)
    pre = [{"type": "takeoff", "altitude": 1.4}, {"type": "arm_move", "target_frd": POSTURE, "duration": 1.0}]
    level = step_states(plan_of(pre + [ee_path([0.0, 0.0, -1.0]), {"type": "hold", "duration": 1.0}]), start)
    assert level[3].yaw == 0.3  # a level plane keeps the heading
    own = step_states(plan_of(pre + [ee_path([0.0, 0.0, -1.0], yaw=4.0), {"type": "hold", "duration": 1.0}]), start)
    assert own[3].yaw == math.remainder(4.0, 2.0 * math.pi)
    n = tilted(0.4, 2.0)
    slope = step_states(plan_of(pre + [ee_path(n), {"type": "hold", "duration": 1.0}]), start)
    assert slope[3].yaw == task_heading(n, POSTURE, 0.3) != 0.3
