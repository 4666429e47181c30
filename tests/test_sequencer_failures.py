"""No mission task is skipped in silence: the sequencer's structured failures.

Checked: an ``ee_path`` approach that never reports contact is exactly one
``contact_not_found`` failure (step and searched depth in its detail, at the approach's end),
the references going on as before; a ``goto`` tolerance never reached and an ``ee_path``
settle that runs out are ``timeout`` failures unless the step says ``on_timeout: continue``
(then only the warning); the mission loader's ``on_timeout`` key (default, choices, errors
naming the file and key); the commander keeps the failures of a plan it flew."""

from __future__ import annotations

import json

import numpy as np
import pytest

from uam_fc.commander import ArmRequest, Commander, Mode, NavInput, Result, SetMode
from uam_fc.config import ConfigError
from uam_fc.control.params import CommanderParams
from uam_fc.mission import (
    DEFAULTS,
    GotoStep,
    HoldStep,
    LandStep,
    MissionPlan,
    TakeoffStep,
    load_mission,
    mission_from_dict,
)
from uam_fc.trajectory import MissionSequencer, SequencerFailure, StartState

HANGING = np.array([0.0, 0.0, 0.41])  # tool FRD of the default arm at q = 0
START = StartState(np.array([0.0, 0.0, -1.0]), 0.0, HANGING)  # hovering, the tool 0.59 m up
DT = 0.01


def plan_of(steps):
    return mission_from_dict({"mission": {"name": "t", "start": "air", "steps": steps}}).mission


def ee_path(**extra):
    """A short line on a floor 0.1 m below the hanging tool (NED z = -0.49)."""
    step = {
        "type": "ee_path",
        "plane": {"point": [0.0, 0.0, -0.49], "normal": [0.0, 0.0, -1.0]},
        "start": [0.0, 0.0],
        "segments": [{"line": {"by": [0.05, 0.0]}}],
        "speed": 0.05,
        "force": 1.0,
        "force_ramp": 0.2,
        "settle": 0.1,
        "release_timeout": 0.5,
    }
    step.update(extra)
    return step


def fly(plan, *, in_contact=False, vehicle=None, t_max=120.0):
    """Run the sequencer to its end at DT; ``vehicle(ref)`` the measured position fed back
    (None: no measurement). Returns the sequencer and the references."""
    seq = MissionSequencer(plan, START)
    refs, vp, k = [], None, 0
    while k * DT <= t_max:
        ref = seq.reference(k * DT, in_contact=in_contact, vehicle_p_ned=vp)
        refs.append(ref)
        if ref.done:
            break
        vp = vehicle(ref) if vehicle is not None else None
        k += 1
    assert refs[-1].done
    return seq, refs


# -- contact_not_found ------------------------------------------------------------------------
def test_an_approach_that_never_touches_is_one_contact_not_found_failure():
    plan = plan_of([{"type": "hold", "duration": 0.5}, ee_path(search_depth=0.04), {"type": "hold", "duration": 0.5}])
    seq, refs = fly(plan)
    st = seq.status()
    (f,) = st.failures
    assert isinstance(f, SequencerFailure)
    assert (f.kind, f.step) == ("contact_not_found", 1)
    assert "steps[1] (ee_path)" in f.detail and "0.04 m" in f.detail
    # decided when the approach ran out, at the exact end of its profile
    approach = [r.t_s for r in refs if r.step_index == 1 and r.phase == "approach"]
    retract = [r.t_s for r in refs if r.step_index == 1 and r.phase == "retract"]
    assert approach[-1] < f.t_s <= retract[0]
    # the warning is still there, and the mission goes on as before: retract, then the next step
    (w,) = st.warnings
    assert w.startswith(f.detail) and "skipping the path and retracting" in w
    assert {r.phase for r in refs if r.step_index == 1} == {"transfer", "approach", "retract"}
    assert refs[-1].step_index == 2
    d = f.to_dict()
    assert d == {"kind": "contact_not_found", "t_s": f.t_s, "step": 1, "detail": f.detail}
    assert json.loads(json.dumps(d)) == d


def test_an_approach_that_touches_is_no_failure():
    seq, _ = fly(plan_of([ee_path()]), in_contact=True)
    assert seq.status().failures == () and seq.status().warnings == ()


# -- timeout ------------------------------------------------------------------------------------
def goto(**extra):
    return {"type": "goto", "position": [0.5, 0.0, -1.0], "speed": 0.5, "tolerance": 0.05, "timeout": 1.0, **extra}


def never_there(ref):
    return np.array(ref.vehicle.p_ned) + (0.0, 0.2, 0.0)  # 0.2 m east of the reference, always


@pytest.mark.parametrize("extra", [{}, {"on_timeout": "fail"}])
def test_a_tolerance_never_reached_is_a_timeout_failure(extra):
    plan = plan_of([{"type": "hold", "duration": 0.2}, goto(**extra), {"type": "hold", "duration": 0.2}])
    seq, refs = fly(plan, vehicle=never_there)
    (f,) = seq.status().failures
    (w,) = seq.status().warnings
    assert (f.kind, f.step) == ("timeout", 1)
    assert f.detail.startswith("steps[1] (goto): not within 0.05 m of [0.5, 0.0, -1.0]")
    assert w.startswith(f.detail)
    waits = [r.t_s for r in refs if r.phase == "wait"]
    assert f.t_s == pytest.approx(waits[0] + 1.0, abs=DT)  # the timeout after the profile ended


def test_on_timeout_continue_leaves_only_the_warning():
    plan = plan_of([goto(on_timeout="continue"), {"type": "hold", "duration": 0.2}])
    seq, refs = fly(plan, vehicle=never_there)
    assert seq.status().failures == ()
    (w,) = seq.status().warnings
    assert w.startswith("steps[0] (goto): not within 0.05 m")
    # the references are those of the default (fail) step
    _, refs_fail = fly(plan_of([goto(), {"type": "hold", "duration": 0.2}]), vehicle=never_there)
    assert [(r.t_s, r.phase, r.step_index) for r in refs] == [(r.t_s, r.phase, r.step_index) for r in refs_fail]


def test_a_tolerance_reached_is_no_failure():
    seq, _ = fly(plan_of([goto()]), vehicle=lambda ref: ref.vehicle.p_ned)
    assert seq.status().failures == () and seq.status().warnings == ()


@pytest.mark.parametrize("on_timeout, failures", [("fail", 1), ("continue", 0)])
def test_an_ee_path_settle_that_runs_out(on_timeout, failures):
    plan = plan_of([ee_path(on_timeout=on_timeout)])
    seq, _ = fly(plan, in_contact=True, vehicle=never_there)
    (w,) = seq.status().warnings
    assert "not within 0.01 m of its reference 0.5 s after the retract" in w
    assert len(seq.status().failures) == failures
    for f in seq.status().failures:
        assert f.kind == "timeout" and f.step == 0 and f.detail.startswith("steps[0] (ee_path): vehicle not within")


# -- the mission key ------------------------------------------------------------------------------
def test_on_timeout_defaults_to_fail_on_every_step_with_a_timeout():
    plan = mission_from_dict(
        {
            "mission": {
                "start": "ground",
                "steps": [{"type": "takeoff", "altitude": 1.0}, goto(), ee_path(), {"type": "land"}],
            }
        }
    ).mission
    assert DEFAULTS["settle.on_timeout"] == "fail"
    assert [s.on_timeout for s in plan.steps] == ["fail"] * 4
    plan = mission_from_dict(
        {
            "mission": {
                "start": "ground",
                "steps": [
                    {"type": "takeoff", "altitude": 1.0, "on_timeout": "continue"},
                    goto(on_timeout="continue"),
                    ee_path(on_timeout="continue"),
                    {"type": "land", "on_timeout": "continue"},
                ],
            }
        }
    ).mission
    assert [s.on_timeout for s in plan.steps] == ["continue"] * 4
    # constructors without it (the commander's, the GCS mission's) keep the default
    assert TakeoffStep(1.0, 0.5, None, 1.0, None, 10.0).on_timeout == "fail"
    assert LandStep(0.3, None, 1.0, None, None, 10.0).on_timeout == "fail"


@pytest.mark.parametrize(
    "step, where",
    [
        (goto(on_timeout="maybe"), "mission.steps[0] (goto).on_timeout"),
        (ee_path(on_timeout="maybe"), "mission.steps[0] (ee_path).on_timeout"),
        ({"type": "land", "ground_z": 0.0, "on_timeout": True}, "mission.steps[0] (land).on_timeout"),
    ],
)
def test_a_bad_on_timeout_is_refused_naming_the_file_and_key(tmp_path, step, where):
    path = tmp_path / "m.yaml"
    path.write_text(json.dumps({"mission": {"start": "air", "steps": [step]}}))  # JSON is YAML
    with pytest.raises(ConfigError) as exc:
        load_mission(path)
    msg = str(exc.value)
    assert msg.startswith(f"{path}: {where}: "), msg
    if step.get("on_timeout") == "maybe":
        assert "must be one of fail, continue; got 'maybe'" in msg


# -- the commander keeps them ------------------------------------------------------------------------
def test_the_commander_keeps_the_failures_of_the_plan_it_flew():
    """A vehicle whose position estimate reads 0.2 m east of where it flies never gets within
    the goto's tolerance: the finished mission leaves its failure with the commander."""
    steps = (
        TakeoffStep(1.0, 1.0, None, 1.0, None, 10.0),
        GotoStep(np.array((1.0, 0.0, -1.0)), None, 1.0, None, 1.0, 1.0, 0.05, 1.0),
        HoldStep(0.2),
    )
    cm = Commander(CommanderParams())
    cm.set_mission(MissionPlan("m", "", "ground", None, steps))
    p, t, wall = np.zeros(3), 0.0, 100.0

    def nav():
        return NavInput(tuple(p + (0.0, 0.2, 0.0)), (0.0, 0.0, 0.0), 0.0)

    assert cm.request(SetMode(Mode.MISSION), t, wall, nav()).result is Result.ACCEPTED
    cm.request(ArmRequest(), t, wall, nav())
    while not cm.mission_done and t < 30.0:
        sp, _ = cm.update(t, wall, nav())
        p = np.array(sp.vehicle.p_ned, dtype=float)
        p[2] = min(p[2], 0.0)
        t, wall = t + DT, wall + DT
    assert cm.mission_done
    (f,) = cm.failures
    assert (f.kind, f.step) == ("timeout", 1) and f.detail.startswith("steps[1] (goto): not within 0.05 m")
    assert cm.live_failures() == []  # the plan is over: nothing live
