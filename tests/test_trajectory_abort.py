"""uam_fc.trajectory: a contact guard abort (let go, retract, skip, on_abort) and the slowed
path of a yaw-limited vehicle; the commander's STATUSTEXT on an abort."""

from __future__ import annotations

import numpy as np
import pytest

from uam_fc.commander import ArmRequest, Commander, NavInput, StartMission
from uam_fc.control.params import controller_from_dict
from uam_fc.mission import mission_from_dict
from uam_fc.trajectory import ABORT_RAMP_S, MissionSequencer, StartState

TOOL = np.array([0.15, 0.0, 0.25])
EE_PATH = {
    "type": "ee_path",
    "plane": {"point": [1.0, 0.0, -1.0], "normal": [0.0, 0.0, -1.0]},
    "start": [-0.1, 0.0],
    "speed": 0.1,
    "force": 2.0,
    "posture_frd": TOOL.tolist(),
    "segments": [{"line": {"to": [0.1, 0.0]}}],
}


def _plan(on_abort=None, after=({"type": "hold", "duration": 1.0},)):
    step = dict(EE_PATH)
    if on_abort is not None:
        step["on_abort"] = on_abort
    return mission_from_dict({"mission": {"name": "t", "start": "air", "steps": [step, *after]}}).mission


def _fly(seq, t0, t1, dt=0.01, **kw):
    """Sample from t0 to t1; contact is reported once the tool reference is on the plane."""
    refs, t = [], t0
    while t <= t1 + 1e-9:
        last = refs[-1] if refs else None
        touching = last is not None and last.ee is not None and last.ee.p_ned[2] >= -1.0
        refs.append(seq.reference(t, in_contact=touching, vehicle_p_ned=None, **kw))
        t = round(t + dt, 9)
    return refs


def _start():
    return StartState(np.array([0.75, 0.0, -1.32]), 0.0, TOOL)


def _to_path(seq):
    refs = _fly(seq, 0.0, 60.0)
    k = next(i for i, r in enumerate(refs) if r.phase == "path")
    return refs, k * 0.01


def test_task_names_the_step_and_its_force_for_the_whole_step():
    seq = MissionSequencer(_plan(), _start())
    refs = _fly(seq, 0.0, 40.0)
    in_step = [r for r in refs if r.step_index == 0 and not r.done]
    assert all(r.task is not None and r.task.step == 0 and r.task.force_n == 2.0 for r in in_step)
    assert all(r.task is None for r in refs if r.step_index == 1)


def test_abort_lets_go_retracts_skips_and_continues():
    seq = MissionSequencer(_plan(), _start())
    refs, t_path = _to_path(MissionSequencer(_plan(), _start()))
    _fly(seq, 0.0, t_path + 0.5)
    t_abort = t_path + 0.51
    r = seq.reference(t_abort, abort=(0, "force"))
    assert r.phase == "abort" and r.contact is not None and r.contact.force_n == pytest.approx(2.0)
    p_abort = np.array(r.ee.p_ned)
    later = _fly(seq, t_abort + 0.01, t_abort + 30.0)
    phases = [x.phase for x in later]
    # the force ramps to 0 in ABORT_RAMP_S where the tool is, then it retracts along the normal
    abort = [x for x in later if x.phase == "abort"]
    assert abort[-1].t_s <= t_abort + ABORT_RAMP_S + 1e-9
    assert all(np.allclose(x.ee.p_ned, p_abort) for x in abort)
    assert "retract" in phases and "path" not in phases
    retract = [x for x in later if x.phase == "retract"]
    assert retract[-1].ee.p_ned[2] == pytest.approx(-1.0 - 0.03, abs=1e-3)  # the standoff (no contact set)
    assert all(x.contact is None for x in retract)
    assert later[-1].step_index == 1 or later[-1].done  # the next step: the path was skipped
    st = seq.status()
    assert st.aborts == ((t_abort, 0, "force"),)
    assert any("contact guard tripped (force)" in w for w in st.warnings)
    # a second abort of the same step, or one naming another step, changes nothing
    before = seq.status().aborts
    seq.reference(later[-1].t_s + 0.01, abort=(0, "tilt"))
    assert seq.status().aborts == before


def test_abort_naming_another_step_is_ignored():
    seq = MissionSequencer(_plan(), _start())
    _fly(seq, 0.0, 5.0)
    assert seq.reference(5.01, abort=(3, "force")).phase != "abort"


def test_on_abort_hold_holds_for_ever_and_land_lands():
    refs, t_path = _to_path(MissionSequencer(_plan(), _start()))
    hold = MissionSequencer(_plan("hold"), _start())
    _fly(hold, 0.0, t_path)
    hold.reference(t_path + 0.01, abort=(0, "ee_error"))
    tail = _fly(hold, t_path + 0.02, t_path + 120.0, dt=0.1)
    assert tail[-1].phase == "aborted" and not tail[-1].done and tail[-1].step_index == 0

    land = MissionSequencer(
        _plan("land", after=({"type": "goto", "position": [0.0, 0.0, -2.0]},)),
        StartState(np.array([0.75, 0.0, -1.32]), 0.0, TOOL),
    )
    _fly(land, 0.0, t_path)
    land.reference(t_path + 0.01, abort=(0, "force_lost"))
    tail = _fly(land, t_path + 0.02, t_path + 120.0, dt=0.05)
    kinds = [r.step_type for r in tail]
    assert "land" in kinds and tail[-1].done
    # it lands where it is (start: air, no takeoff: the ground the start stood over is z = -1.32)
    assert all(r.vehicle.p_ned[0] == pytest.approx(tail[0].vehicle.p_ned[0]) for r in tail if r.step_type == "land")


def test_path_rate_slows_and_stops_the_path_and_rate_one_changes_nothing():
    plan = _plan()
    ref_run = _fly(MissionSequencer(plan, _start()), 0.0, 40.0)
    same = _fly(MissionSequencer(plan, _start()), 0.0, 40.0, path_rate=1.0)
    assert all(np.array_equal(a.ee.p_ned, b.ee.p_ned) and a.phase == b.phase for a, b in zip(ref_run, same))
    _, t_path = _to_path(MissionSequencer(plan, _start()))
    seq = MissionSequencer(plan, _start())
    _fly(seq, 0.0, t_path + 1.0)
    p0 = np.array(seq.reference(t_path + 1.0).ee.p_ned)
    stopped = _fly(seq, t_path + 1.01, t_path + 3.0, path_rate=0.0)
    assert all(np.array_equal(r.ee.p_ned, p0) and not np.any(r.ee.v_ned) for r in stopped)
    half = _fly(seq, t_path + 3.01, t_path + 3.5, path_rate=0.5)
    full = _fly(MissionSequencer(plan, _start()), 0.0, t_path + 1.5)[-1]
    v_half, v_full = np.linalg.norm(half[-1].ee.v_ned), np.linalg.norm(full.ee.v_ned)
    assert v_half == pytest.approx(0.5 * v_full, rel=0.2)
    assert np.linalg.norm(np.array(half[-1].ee.p_ned) - p0) < 0.5 * 0.1 * 0.5 + 1e-3  # half speed at most


def test_commander_reports_an_abort_on_the_ground_station_link():
    cp = controller_from_dict({}).commander
    plan = _plan()
    cm = Commander(cp, mission=plan)
    nav = NavInput((0.75, 0.0, -1.32), (0.0, 0.0, 0.0), 0.0, tool_frd=tuple(TOOL), in_contact=True)
    cm.request(ArmRequest(force=True), 0.0, 0.0, nav)
    cm.request(StartMission(), 0.0, 0.0, nav)
    t = 0.0
    while t < 4.0:  # into the path (contact is reported at once)
        _, ref = cm.update(t, t, nav)
        t = round(t + 0.01, 9)
    assert ref.phase == "path"
    cm.take_events()
    tripped = NavInput(nav.p_ned, nav.v_ned, 0.0, tool_frd=tuple(TOOL), in_contact=True, guard_abort=(0, "tilt"))
    _, ref = cm.update(t, t, tripped)
    assert ref.phase == "abort"
    texts = [e for e in cm.take_events() if e.kind == "statustext"]
    assert len(texts) == 1 and texts[0].severity == "warning"
    assert "Contact aborted (vehicle tilt above the bound)" in texts[0].text
    cm.update(t + 0.01, t + 0.01, tripped)  # the same trip again: no second message
    assert not [e for e in cm.take_events() if e.kind == "statustext"]
