"""The thesis' two missions flown in-process (lockstep, seeded), asserting the issue's targets.

Each mission is flown once per module (fixtures) and its metrics checked against the
targets; the numbers are deterministic for the mission's seed.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from uam_sitl.runner import RunOptions, run_mission

from helpers import REPO

M1 = REPO / "config" / "missions" / "mission1.yaml"
M2 = REPO / "config" / "missions" / "mission2.yaml"


def _fly(path: Path, out: Path, **kw):
    return run_mission(path, RunOptions(out_dir=out, progress=False, **kw))


@pytest.fixture(scope="module")
def m1(tmp_path_factory):
    return _fly(M1, tmp_path_factory.mktemp("m1"))


@pytest.fixture(scope="module")
def m1_ablation(tmp_path_factory):
    return _fly(M1, tmp_path_factory.mktemp("m1n"), ablation="pd", write_figures=False)


@pytest.fixture(scope="module")
def m2(tmp_path_factory):
    return _fly(M2, tmp_path_factory.mktemp("m2"))


def test_mission1_completes_and_writes_outputs(m1):
    m = m1.metrics
    assert m["completed"] is True and m["sequencer_done"] is True and m["failures"] == []
    assert m["mission"] == "mission1" and m["transport"] == "inproc" and m["estimator"] is True
    on_disk = json.loads((m1.out_dir / "metrics.json").read_text())
    for key in (
        "mission",
        "transport",
        "estimator",
        "seed",
        "completed",
        "sequencer_done",
        "failures",
        "sim_time_s",
        "wall_time_s",
        "real_time_factor",
        "samples",
        "samples_expected",
        "pos_rms_error_m",
        "pos_max_error_m",
        "ee_rms_error_m",
        "ee_max_error_m",
        "ee_normal_offset_max_m",
        "hold_max_deviation_m",
        "disturbance_max_deviation_m",
        "contact_force_rms_error_n",
        "contact_impact_peak_n",
        "contact_force_max_n",
        "contact_loss_fraction",
        "torque_estimate_rmse_nm",
        "torque_step_error_0p5s_nm",
        "phases",
    ):
        assert key in on_disk, key
    assert on_disk["samples"] >= 0.99 * on_disk["samples_expected"]
    assert set(on_disk["phases"]) == {"move", "hold", "done"}
    for png in ("ee_position.png", "ee_path.png", "disturbance.png", "contact_force.png"):
        assert (m1.out_dir / png).stat().st_size > 10_000, png
    log = np.load(m1.out_dir / "log.npz")
    assert log["t"].size > 1000 and log["p_ned"].shape == (log["t"].size, 3)


def test_mission1_holds_position_against_the_tip_torque(m1):
    # Target: <= 5 mm from the start of the 0.3 N m step at the end effector on.
    assert m1.metrics["disturbance_max_deviation_m"] <= 0.005
    # and on every stationary-reference sample of the mission (the arm move included)
    assert m1.metrics["hold_max_deviation_m"] <= 0.005


def test_mission1_torque_estimate_tracks_the_step(m1):
    # Target: within 0.03 N m of the step disturbance 0.5 s after it starts.
    assert m1.metrics["torque_step_error_0p5s_nm"] <= 0.03
    log = m1.log
    k = int(np.searchsorted(log["t"], 17.5))
    # The step is about NED x; the vehicle is level, so about body x too.
    assert log["tau_true_frd"][k][0] == pytest.approx(0.3, abs=0.01)
    assert log["tau_est_frd"][k][0] == pytest.approx(log["tau_true_frd"][k][0], abs=0.03)


def test_mission1_without_estimator_is_at_least_ten_times_worse(m1, m1_ablation):
    a = m1_ablation.metrics
    assert a["completed"] is True, a["failures"]
    assert a["estimator"] is False
    # Scored on the same truth as the run with estimators (metrics.TORQUE_TRUTH): its estimate is zero.
    assert not np.any(m1_ablation.log["tau_est_total_frd"])
    assert a["torque_estimate_rmse_nm"] > m1.metrics["torque_estimate_rmse_nm"]
    assert a["disturbance_max_deviation_m"] >= 10.0 * m1.metrics["disturbance_max_deviation_m"]


def test_mission1_arm_reaches_forward(m1):
    log = m1.log
    k = int(np.searchsorted(log["t"], 16.0))
    tool_rel = log["ee_ned"][k] - log["p_ned"][k]
    # target_frd [0.2, 0, 0.25], the vehicle level with yaw 0: FRD ~ NED here
    np.testing.assert_allclose(tool_rel, [0.2, 0.0, 0.25], atol=0.01)


def test_mission2_traces_the_path_while_pressing(m2):
    m = m2.metrics
    assert m["completed"] is True and m["failures"] == []
    # 3-D over transfer, approach and retract too; in-plane only while pressing in contact
    assert m["ee_rms_error_m"] <= 0.005
    assert m["ee_max_error_m"] <= 0.02
    # The normal offset is the penetration the 2 N needs (2 N / 3000 N/m = 0.67 mm) plus how far
    # the reference ran past the surface before the touchdown was detected (the path's height
    # is where the approach stopped): approach_speed 0.02 m/s x at most 0.1 s of detection.
    assert m["ee_normal_offset_max_m"] < 2.0 / 3000.0 + 0.02 * 0.1
    assert m["contact_force_rms_error_n"] <= 0.3  # the touchdown and the ramps included
    assert m["contact_impact_peak_n"] <= 4.0  # under the contact limit of a 2 N step
    assert m["contact_loss_fraction"] == 0.0
    assert m["pos_rms_error_m"] <= 0.02
    for phase in ("transfer", "approach", "contact", "press", "dwell", "path", "release", "retract"):
        assert m["phases"][phase]["samples"] > 0, phase
        assert m["phases"][phase]["ee_max_error_m"] <= 0.02, phase
    assert not m["sequencer_warnings"], m["sequencer_warnings"]


def test_mission2_path_covers_square_and_circle(m2):
    log = m2.log
    pressing = log["pressing"].astype(bool)
    ee = log["ee_ned"][pressing]
    # The table centre is [1.0, 0.0]; the square has side 0.2 m, the circle radius 0.1 m.
    assert ee[:, 0].max() - ee[:, 0].min() == pytest.approx(0.2, abs=0.01)
    assert ee[:, 1].max() - ee[:, 1].min() == pytest.approx(0.2, abs=0.01)
    r = np.hypot(ee[:, 0] - 1.0, ee[:, 1] - 0.0)
    assert r.max() == pytest.approx(0.1 * np.sqrt(2.0), abs=0.01)  # the square's corners
    # On the table surface (z = -1.0) within the penetration the force needs (< 2 mm).
    assert np.all(np.abs(ee[:, 2] + 1.0) < 0.002)


def test_both_plant_engines_agree_on_a_closed_loop_manoeuvre(tmp_path):
    # Take-off and the start of the goto of mission 1 (no contact), flown by the real
    # controller on MuJoCo and on the RNEA-based CoupledModel + RK4.
    runs = {
        engine: run_mission(
            M1,
            RunOptions(out_dir=tmp_path / engine, engine=engine, progress=False, write_figures=False, max_time_s=7.0),
        )
        for engine in ("mujoco", "rk4")
    }
    a, b = runs["mujoco"].log, runs["rk4"].log
    assert a["t"].size == b["t"].size > 600
    moved = np.linalg.norm(a["p_ned"][-1] - a["p_ned"][0])
    assert moved > 1.4  # it really flew (1.5 m up and on its way north)
    assert np.max(np.linalg.norm(a["p_ned"] - b["p_ned"], axis=1)) < 1e-3
    assert np.max(np.abs(a["q_arm"] - b["q_arm"])) < 1e-3
    assert np.max(np.abs(a["motors"] - b["motors"])) < 1e-2


def test_tolerance_steps_end_when_the_vehicle_is_there(tmp_path):
    # The runner feeds the vehicle's estimated position to the sequencer, so a step with a
    # tolerance ends as soon as the vehicle is within it (not at its timeout).
    mission = tmp_path / "tol.yaml"
    mission.write_text(
        "mission:\n"
        f"  vehicle: {REPO / 'config' / 'vehicle.yaml'}\n"
        "  steps:\n"
        "    - {type: takeoff, altitude: 1.0, duration: 3.0, tolerance: 0.02, timeout: 5.0}\n"
        "    - {type: hold, duration: 1.0}\n"
        "world: {seed: 3}\n"
    )
    res = run_mission(mission, RunOptions(out_dir=tmp_path / "out", progress=False, write_figures=False))
    assert res.metrics["completed"] and not res.metrics["sequencer_warnings"]
    assert res.metrics["sim_time_s"] < 5.0  # 3 s profile + 1 s hold, no 5 s timeout
