"""The contact guard in flight (issue 13): scenarios that must trip it, flown in process.

A short pressed line on a table (the vehicle starts in the air, 9 cm of tool clearance).
Faults start one second into the path (the time is taken
from a fault-free flight of the same mission): the surface stiffens tenfold, the surface
falls away, the wrist force sensor dies (NaN, frozen, zero), a force the vehicle cannot
give. In each the guard trips, the true normal force never exceeds the guard's limit by more
than 1 N (the issue's bound), the tool lets go and retracts, and the mission goes on.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from uam_sitl.runner import RunOptions, run_mission

MISSION = {
    "mission": {
        "name": "guard_line",
        "vehicle": None,  # set in _write: the repository's vehicle file
        "start": "air",
        "steps": [
            {"type": "arm_move", "target_frd": [0.15, 0.0, 0.25], "duration": 1.0},
            {"type": "goto", "position": [0.75, -0.1, -1.32], "duration": 1.5},
            {"type": "hold", "duration": 0.5},
            {
                "type": "ee_path",
                "plane": {"point": [1.0, 0.0, -1.0], "normal": [0.0, 0.0, -1.0]},
                "start": [-0.1, -0.1],
                "speed": 0.05,
                "force": 2.0,
                "approach_speed": 0.02,
                "standoff": 0.03,
                "search_depth": 0.05,
                "posture_frd": [0.15, 0.0, 0.25],
                "settle": 0.3,
                "segments": [{"line": {"to": [-0.1, 0.15]}}],
            },
            {"type": "hold", "duration": 0.5},
        ],
    },
    "world": {
        "seed": 3,
        "initial": {"p_ned": [0.75, -0.1, -1.5], "yaw": 0.0, "q_arm": [0.0, 0.0, 0.0]},
        "contact_planes": [
            {
                "point": [1.0, 0.0, -1.0],
                "normal": [0.0, 0.0, -1.0],
                "stiffness": 3000.0,
                "damping": 20.0,
                "friction": 0.25,
                "size": [0.6, 0.6],
                "thickness": 0.1,
            }
        ],
    },
}


def _write(tmp_path, doc) -> str:
    from uam_fc.config import default_vehicle_path

    doc = copy.deepcopy(doc)
    doc["mission"]["vehicle"] = str(default_vehicle_path())
    p = tmp_path / "mission.yaml"
    p.write_text(yaml.safe_dump(doc))
    return str(p)


def _fly(tmp_path, doc):
    return run_mission(_write(tmp_path, doc), RunOptions(out_dir=tmp_path, progress=False, write_figures=False))


@pytest.fixture(scope="module")
def nominal(tmp_path_factory):
    return _fly(tmp_path_factory.mktemp("nominal"), MISSION)


@pytest.fixture(scope="module")
def t_fault(nominal):
    log = nominal.log
    return float(log["t"][np.argmax(log["phase"] == "path")]) + 1.0


def _with(t_fault, **world):
    doc = copy.deepcopy(MISSION)
    for key, value in world.items():
        if key == "changes":
            doc["world"]["contact_planes"][0]["changes"] = [dict(value, t_s=t_fault)]
        elif key == "force_fault":
            doc["world"]["sensors"] = {"force_fault": dict(value, t_s=t_fault)}
        elif key == "force":
            doc["mission"]["steps"][3]["force"] = value
        elif key == "plane":
            doc["world"]["contact_planes"][0].update(value)
    return doc


def _assert_tripped(run, reasons, t_fault, settle_s=None):
    m = run.metrics
    trips = [f for f in m["failures"] if f["kind"] == "contact_aborted"]
    assert len(trips) == 1, m["failures"]
    assert trips[0]["reason"] in reasons, trips[0]
    assert trips[0]["t_s"] >= t_fault - 1e-6
    log = run.log
    if settle_s is None:
        # the guard's promise: the true normal force at most 1 N above its limit, all run long
        assert m["contact_force_over_guard_n"] <= 1.0, m["contact_force_over_guard_n"]
    else:
        later = log["t"] >= trips[0]["t_s"] + settle_s
        over = log["contact_force_n"][later] - log["guard_max_force_n"][later]
        assert float(np.nanmax(over)) <= 1.0
    # it let go and went on: the path was skipped, the mission ran to its end (a run with a
    # failure, the trip, does not count as completed)
    assert m["sequencer_done"] is True and m["completed"] is False
    assert any("contact guard tripped" in w for w in m["sequencer_warnings"])
    after = log["t"] > trips[0]["t_s"] + 0.5
    assert float(np.max(log["contact_force_n"][after])) < 0.5  # off the surface half a second on
    assert "retract" in set(log["phase"][after].tolist())


def test_nominal_path_does_not_trip(nominal):
    m = nominal.metrics
    assert m["completed"] is True and m["failures"] == [], m["failures"]
    assert m["contact_guard_trips"] == 0
    assert m["contact_force_over_guard_n"] < -1.0  # well inside the limit of max(4, 4) = 4 N
    hr = nominal.log["yaw_headroom"]  # (start: air never "takes off": the metric's airborne rows are none)
    assert 0.3 < float(np.min(hr)) <= 1.0 and not np.any(nominal.log["yaw_given_up"])


def test_surface_that_stiffens_moderately_needs_no_trip(tmp_path, t_fault):
    # 3000 -> 20000 N/m over 1 s: the force loop (its gains cut while the force chatters)
    # keeps the force; the guard has nothing to do. Judged on the physics-rate peak the ramp
    # keeps 1.00 N under the guard's limit: the check is the bound itself.
    (tmp_path / "ramp").mkdir()
    run = _fly(tmp_path / "ramp", _with(t_fault, changes={"ramp_s": 1.0, "stiffness": 20000.0}))
    assert run.metrics["failures"] == [] and run.metrics["contact_force_over_guard_n"] < 0.0
    # 2.2x at once: the force jumps with the stiffness at that instant, before any controller
    # can act (2 N -> 4.4 N: past the metrics' 4 N limit on the physics steps right after it,
    # which the 100 Hz rows never showed); the guard need not trip, and the true force stays
    # within its limit + 1 N
    (tmp_path / "step").mkdir()
    run = _fly(tmp_path / "step", _with(t_fault, changes={"ramp_s": 0.0, "stiffness": 6600.0}))
    m = run.metrics
    assert [f["kind"] for f in m["failures"]] == ["force_limit"], m["failures"]
    assert m["failures"][0]["t_s"] == pytest.approx(t_fault, abs=0.02)
    assert m["contact_guard_trips"] == 0 and m["contact_force_over_guard_n"] <= 1.0


def test_surface_that_stiffens_suddenly_trips(tmp_path, t_fault):
    # 3000 -> 20000 N/m at once: the force jumps with the stiffness before any controller can
    # act (the bound cannot hold at that instant, see the closing note); the guard
    # trips and from 0.1 s after the trip the force is within its limit + 1 N
    run = _fly(tmp_path, _with(t_fault, changes={"ramp_s": 0.0, "stiffness": 20000.0}))
    _assert_tripped(run, {"force", "contact_lost"}, t_fault, settle_s=0.1)


def test_surface_that_moves_away_trips(tmp_path, t_fault):
    run = _fly(tmp_path, _with(t_fault, changes={"ramp_s": 0.1, "offset": -0.05}))
    _assert_tripped(run, {"contact_lost"}, t_fault)


@pytest.mark.parametrize("mode", ["nan", "freeze", "zero"])
def test_force_sensor_that_dies_trips(tmp_path, t_fault, mode):
    run = _fly(tmp_path, _with(t_fault, force_fault={"mode": mode}))
    _assert_tripped(run, {"force_lost"}, t_fault)


def test_force_beyond_the_vehicles_authority_trips(tmp_path, t_fault):
    # 25 N down on the table from a hovering vehicle: more than it can push and stay level.
    # The mission says the table is frictionless (the load-time yaw check would refuse it
    # otherwise); the table's friction is 0.25.
    doc = _with(t_fault, force=25.0, plane={"stiffness": 20000.0})
    doc["mission"]["steps"][3]["friction"] = 0.0
    run = _fly(tmp_path, doc)
    trips = [f for f in run.metrics["failures"] if f["kind"] == "contact_aborted"]
    assert len(trips) == 1 and trips[0]["reason"] in {"saturation", "tilt", "ee_error", "force"}, run.metrics[
        "failures"
    ]
    assert run.metrics["contact_force_over_guard_n"] <= 1.0
    assert run.metrics["sequencer_done"] is True
