"""uam_sitl.metrics on synthetic logs: each definition of its docstring, each failure kind
with its time, the empty log; flight_log.merge_logs joins real-time logs by plant time;
uam_fc.mission_check refuses a body-fixed arm target out of reach; one short in-process run
carries the new log columns.

The synthetic logs are 100 Hz rows built column by column (``_log``), so every expected
value is written down from the definition, not recomputed by the code under test.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml
from tolerances import ulps

from uam_fc.config import ConfigError, load_vehicle
from uam_fc.flight_log import PRESSING_PHASES, ColumnLog, merge_logs
from uam_fc.mission import load_mission, mission_from_dict
from uam_fc.mission_check import check_mission_arm
from uam_sitl import metrics as M
from uam_sitl.metrics import compute_metrics
from uam_sitl.outputs import write_outputs
from uam_sitl.world import Disturbance, Ground, World

from helpers import REPO

DT = 0.01  # s, the controller's log period
HOVER = (0.0, 0.0, -1.0)
PLANE_N = (0.0, 0.0, -1.0)
# steps: 0 takeoff, 1 hold, 2 ee_path (force 2 N: contact limit 4 N), 3 ee_path (force 5 N: limit 10 N), 4 land
DOC = {
    "mission": {
        "name": "synthetic",
        "steps": [
            {"type": "takeoff", "altitude": 1.0, "duration": 2.0},
            {"type": "hold", "duration": 1.0},
            {
                "type": "ee_path",
                "plane": {"point": [0.0, 0.0, -0.5], "normal": list(PLANE_N)},
                "speed": 0.1,
                "force": 2.0,
                "segments": [{"line": {"by": [0.1, 0.0]}}],
            },
            {
                "type": "ee_path",
                "plane": {"point": [0.0, 0.0, -0.5], "normal": list(PLANE_N)},
                "speed": 0.1,
                "force": 5.0,
                "segments": [{"line": {"by": [0.1, 0.0]}}],
            },
            {"type": "land"},
        ],
    }
}
PLAN = mission_from_dict(DOC, "synthetic.yaml").mission
WORLD = World(ground=Ground(z_ned=0.0))


def _log(n: int, **cols) -> dict[str, np.ndarray]:
    """``n`` rows at 100 Hz: airborne in the hold step, on its reference, no contact, tool
    0.4 m below the CoM without a world-fixed reference; ``cols`` replace columns."""
    log = {
        "t": np.arange(n) * DT,
        "step_index": np.full(n, 1),
        "step_kind": np.zeros(n, dtype=int),
        "phase": np.full(n, "hold", dtype="<U16"),
        "airborne": np.ones(n, dtype=bool),
        "p_ned": np.tile(HOVER, (n, 1)),
        "p_ref_ned": np.tile(HOVER, (n, 1)),
        "ee_ned": np.tile((0.0, 0.0, -0.6), (n, 1)),
        "ee_ref_ned": np.full((n, 3), np.nan),
        "ee_tracking": np.zeros(n, dtype=bool),
        "contact_normal_ned": np.tile(PLANE_N, (n, 1)),
        "pressing": np.zeros(n, dtype=bool),
        "in_contact": np.zeros(n, dtype=bool),
        "contact_force_n": np.zeros(n),
        "contact_force_cmd_n": np.zeros(n),
        "ik_limited": np.zeros(n, dtype=bool),
        "tau_est_frd": np.zeros((n, 3)),
        "tau_true_frd": np.zeros((n, 3)),
        "tau_est_total_frd": np.zeros((n, 3)),
        "tau_nonrotor_true_frd": np.zeros((n, 3)),
    }
    for k, v in cols.items():
        log[k] = np.asarray(v)
    return log


def _metrics(log, world=WORLD, plan=PLAN):
    return compute_metrics(log, plan, world, sim_time_s=log["t"].size * DT, log_hz=1.0 / DT)


def _contact_step(log, rows, step, phases):
    """Mark ``rows`` as ee_path step ``step`` with the given phase names (one per row)."""
    log["step_index"][rows] = step
    log["phase"][rows] = phases
    log["pressing"][rows] = np.isin(phases, PRESSING_PHASES)


# ----------------------------------------------------------------------------------
# End-effector error
# ----------------------------------------------------------------------------------
def test_ee_error_is_3d_except_where_pressing_and_in_contact():
    n = 30
    log = _log(n)
    log["phase"][:] = "path"
    log["step_index"][:] = 2
    log["ee_tracking"][:] = True
    log["ee_ref_ned"] = np.tile((0.0, 0.0, -0.5), (n, 1))
    # 1 cm in-plane error and 4 mm along the normal (into the surface) on every sample
    log["ee_ned"] = np.tile((0.01, 0.0, -0.5 + 0.004), (n, 1))
    log["phase"][:10] = "transfer"  # not pressing: 3-D
    log["pressing"][10:] = True
    log["contact_force_n"][10:20] = 0.05  # pressing but not in contact (<= 0.1 N): 3-D
    log["contact_force_n"][20:] = 2.0  # pressing and in contact: in-plane only
    log["in_contact"][:] = True  # the geometric flag is not what decides
    m = _metrics(log)
    full = math.hypot(0.01, 0.004)
    assert m["ee_max_error_m"] == pytest.approx(full, rel=ulps(16))
    assert m["ee_rms_error_m"] == pytest.approx(math.sqrt((20 * full**2 + 10 * 0.01**2) / 30), rel=ulps(64))
    assert m["ee_normal_offset_max_m"] == pytest.approx(0.004, rel=ulps(1e4))  # 0.004 out of -0.5 + 0.004
    assert m["phases"]["transfer"]["ee_max_error_m"] == pytest.approx(full, rel=ulps(16))
    assert m["phases"]["path"]["samples"] == 20
    # A body-fixed tool target (ee_tracking off, reference NaN) is not an EE sample.
    log["ee_tracking"][:] = False
    m = _metrics(log)
    assert m["ee_rms_error_m"] is None and m["ee_normal_offset_max_m"] is None


# ----------------------------------------------------------------------------------
# Contact
# ----------------------------------------------------------------------------------
def _pressing_log():
    """ee_path step 2: approach 0-9 (touchdown at 7), contact 10-14, press 15-24, dwell
    25-29, path 30-59, release 60-69, retract 70-79; commanded 2 N from press on."""
    n = 80
    phases = (
        ["approach"] * 10
        + ["contact"] * 5
        + ["press"] * 10
        + ["dwell"] * 5
        + ["path"] * 30
        + ["release"] * 10
        + ["retract"] * 10
    )
    log = _log(n)
    _contact_step(log, slice(0, n), 2, phases)
    f = np.zeros(n)
    f[7:10] = 0.5  # touchdown during the approach
    f[10:15] = (3.5, 3.0, 1.0, 0.5, 0.3)  # the touchdown impact, commanded 0 N
    f[15:60] = 2.0
    f[40] = 3.8  # a spike on the path: the mission's maximum, not the impact
    f[45:48] = 0.1  # three path samples at the threshold: lost
    f[50] = 0.05  # and one below
    f[60:70] = 0.0  # released: not contact loss
    cmd = np.zeros(n)
    cmd[15:60] = 2.0
    log["contact_force_n"], log["contact_force_cmd_n"] = f, cmd
    log["in_contact"][:] = True  # geometric contact everywhere: ignored
    return log, f, cmd


def test_contact_metrics_from_touchdown_with_the_impact_and_loss_by_force():
    log, f, cmd = _pressing_log()
    m = _metrics(log)
    window = slice(10, 70)  # pressing samples (contact .. release) after the touchdown at 7
    err = f[window] - cmd[window]
    assert m["contact_force_rms_error_n"] == pytest.approx(math.sqrt(np.mean(err**2)), rel=ulps(64))
    assert m["contact_impact_peak_n"] == 3.5  # copied from the log
    assert m["contact_force_max_n"] == 3.8
    # loss: window samples outside release (10-59: 50) with F <= 0.1 N (45, 46, 47, 50)
    assert m["contact_loss_fraction"] == pytest.approx(4 / 50, rel=ulps(4))
    assert m["phases"]["contact"]["contact_force_rms_error_n"] == pytest.approx(
        math.sqrt(np.mean(f[10:15] ** 2)), rel=ulps(64)
    )
    assert m["phases"]["retract"]["contact_force_rms_error_n"] is None
    assert m["failures"] == []  # 3.8 N is under the 4 N limit of a 2 N step


def test_impact_window_starts_at_a_touchdown_in_the_approach():
    log, f, cmd = _pressing_log()
    f[8] = 3.9  # the hardest hit before the controller detected contact
    m = _metrics(log)
    assert m["contact_impact_peak_n"] == 3.9


def test_contact_metrics_are_null_without_pressing():
    m = _metrics(_log(50))
    assert m["contact_force_rms_error_n"] is None and m["contact_loss_fraction"] is None
    assert m["contact_impact_peak_n"] is None and m["contact_force_max_n"] == 0.0


# ----------------------------------------------------------------------------------
# Holds and disturbances
# ----------------------------------------------------------------------------------
def test_hold_counts_samples_after_one_stationary_second_and_disturbance_from_its_start():
    n = 600
    log = _log(n)
    p_ref = np.tile(HOVER, (n, 1))
    p_ref[:200, 0] = np.linspace(-1.0, 0.0, 200)  # moving for 2 s, stops at row 199 (t = 1.99 s)
    p_ref[200:400, 0] = 0.0
    p_ref[200:400, 1] = 1e-7 * np.arange(200) % 5e-7  # jitter far below 1e-6 m: still stationary
    p_ref[400:, 0] = np.linspace(0.005, 1.0, 200)  # moving again
    p = p_ref.copy()
    p[:200, 2] += 0.10  # moving: not a hold
    p[200:299, 2] += 0.05  # the first second after the stop: not yet a hold
    p[299:400, 2] += 0.002  # from 1 s after the stop on: a hold
    p[400:, 2] += 0.03
    p[350, 2] = HOVER[2] + 0.004
    log["p_ned"], log["p_ref_ned"] = p, p_ref
    log["airborne"][390:400] = False  # on the ground: not a hold even if stationary
    log["p_ned"][395, 2] = HOVER[2] + 0.2
    # stationary since row 199 (t = 1.99 s): rows from t = 2.99 s (299) on are holds
    assert _metrics(log)["hold_max_deviation_m"] == pytest.approx(0.004, rel=ulps(1e3))
    # arm motion in the hold (a tool reference moving) does not end it
    log["ee_ref_ned"] = np.tile((0.0, 0.0, -0.6), (n, 1)) + np.linspace(0.0, 0.1, n)[:, None]
    log["ee_tracking"][:] = True
    log["ee_ned"] = log["ee_ref_ned"].copy()
    m = _metrics(log)
    assert m["hold_max_deviation_m"] == pytest.approx(0.004, rel=ulps(1e3))
    assert m["disturbance_max_deviation_m"] is None
    # from the first disturbance start on, every sample counts (ground ones included)
    world = World(ground=Ground(z_ned=0.0), disturbances=(Disturbance(t_start=4.5), Disturbance(t_start=3.9)))
    m = _metrics(log, world)
    assert m["disturbance_max_deviation_m"] == pytest.approx(0.2, rel=ulps(1e3))


def test_hold_is_null_without_a_stationary_second():
    n = 150
    log = _log(n)
    log["p_ref_ned"] = np.tile(HOVER, (n, 1))
    log["p_ref_ned"][:, 0] = np.arange(n) * 2e-6
    assert _metrics(log)["hold_max_deviation_m"] is None


# ----------------------------------------------------------------------------------
# Torque
# ----------------------------------------------------------------------------------
def test_torque_scores_the_whole_estimate_against_the_non_rotor_truth():
    n = 100
    log = _log(n)
    log["tau_true_frd"][:, 0] = 0.3  # the environment-only pair is not what is scored
    log["tau_est_frd"][:, 0] = 0.7
    log["tau_nonrotor_true_frd"] = np.tile((0.3, 0.1, 0.0), (n, 1))  # arm reaction included
    log["tau_est_total_frd"] = np.tile((0.3, 0.0, 0.0), (n, 1))
    log["airborne"][:50] = False  # ground samples are not scored
    log["tau_est_total_frd"][:50, 1] = 5.0
    world = World(ground=Ground(z_ned=0.0), disturbances=(Disturbance(t_start=0.2),))
    m = _metrics(log, world)
    assert m["torque_estimate_rmse_nm"] == pytest.approx(0.1, rel=ulps(16))
    assert m["torque_step_error_0p5s_nm"] == pytest.approx(0.1, rel=ulps(16))  # row 70, airborne


# ----------------------------------------------------------------------------------
# Failures
# ----------------------------------------------------------------------------------
def _kinds(m) -> dict:
    return {f["kind"]: f["t_s"] for f in m["failures"]}


def test_a_clean_log_has_no_failure():
    assert _metrics(_log(300))["failures"] == []


def test_diverged_at_half_a_metre():
    log = _log(300)
    log["p_ned"][150:, 0] = 0.45  # under the threshold
    log["p_ned"][200:, 0] = 0.51
    log["p_ned"][250:, 0] = 0.9
    m = _metrics(log)
    # 0.45 m is no divergence, but past the mission's tracking limit (0.15 m by default)
    assert _kinds(m) == {
        "tracking_error": pytest.approx(1.5, abs=ulps(16, 2.0)),
        "diverged": pytest.approx(2.0, abs=ulps(16, 2.0)),
    }
    d = next(f for f in m["failures"] if f["kind"] == "diverged")
    assert "0.510 m > 0.5 m" in d["detail"]


def test_force_limit_depends_on_the_step():
    log = _log(300)
    log["contact_force_n"][20] = 1.9  # hold step: limit 2 N, under it
    log["step_index"][100:200], log["step_index"][200:] = 2, 3
    log["contact_force_n"][120] = 3.9  # 2 N step: limit max(4, 4) = 4 N
    log["contact_force_n"][220] = 9.9  # 5 N step: limit max(10, 7) = 10 N
    assert _metrics(log)["failures"] == []
    log["contact_force_n"][230] = 10.5
    log["contact_force_n"][150] = 4.2
    log["contact_force_n"][50] = 2.1
    m = _metrics(log)
    assert _kinds(m) == {"force_limit": pytest.approx(0.5, abs=ulps(16))}  # the first, once
    assert "2.10 N > limit 2.00 N in steps[1] (hold" in m["failures"][0]["detail"]


def test_ee_error_limit_while_pressing_normal_removed():
    log, f, _ = _pressing_log()
    log["ee_tracking"][:] = True
    log["ee_ref_ned"] = np.tile((0.0, 0.0, -0.5), (80, 1))
    log["ee_ned"] = log["ee_ref_ned"].copy()
    log["ee_ned"][30, 2] = -0.5 + 0.06  # 6 cm into the surface while in contact: the normal part is removed
    assert _metrics(log)["failures"] == []
    log["ee_ned"][40, 1] = 0.051  # 5.1 cm in-plane on the path
    assert _kinds(_metrics(log)) == {"ee_error_limit": pytest.approx(0.4, abs=ulps(16))}
    log["ee_ned"][5, 0] = 0.2  # 20 cm off during the approach: no pressing limit, but a tracking error
    assert _kinds(_metrics(log)) == {
        "tracking_error": pytest.approx(0.05, abs=ulps(16)),
        "ee_error_limit": pytest.approx(0.4, abs=ulps(16)),
    }


def test_arm_unreachable_from_the_true_tool_after_half_a_second_without_a_break():
    # the arm is told to hold the tool 0.4 m below the CoM (body-fixed); the controller's own
    # belief (ik_limited) is not what is judged, the plant's tool is
    log = _log(300, arm_ref_frd=np.tile((0.0, 0.0, 0.4), (300, 1)), q_wxyz=np.tile((1.0, 0.0, 0.0, 0.0), (300, 1)))
    log["ik_limited"][:] = True
    off = (0.0, 0.06, -0.6)  # 6 cm from the target (limit 5 cm)
    log["ee_ned"][10:60] = off  # 0.10 .. 0.59 s
    log["ee_ned"][100:140] = off
    log["ee_ned"][141:190] = off  # a break at 1.40 s restarts the count: 0.39 s, then 0.48 s
    m = _metrics(log)
    assert m["failures"] == [] and m["tool_target_error_max_m"] == pytest.approx(0.06)
    log["ee_ned"][200:262] = off  # from 2.00 s without a break: 0.5 s at 2.50, longer at 2.51
    m = _metrics(log)
    assert _kinds(m) == {"arm_unreachable": pytest.approx(2.51, abs=ulps(16, 4.0))}
    # rotated 90 deg about down: the same NED tool is 6 cm off along the other body axis
    log["q_wxyz"][:] = (np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4))
    assert _kinds(_metrics(log)) == {"arm_unreachable": pytest.approx(2.51, abs=ulps(16, 4.0))}


def test_ground_strike_after_take_off_outside_takeoff_and_land():
    n = 400
    log = _log(n)
    log["step_index"][:100], log["step_kind"][:100] = 0, 1  # takeoff: the hanging tool is below ground
    log["ee_ned"][:50, 2] = 0.4
    log["p_ned"][:20, 2] = log["p_ref_ned"][:20, 2] = 0.0
    log["step_index"][300:], log["step_kind"][300:] = 4, 2  # land: back on the ground
    log["p_ned"][350:, 2] = log["p_ref_ned"][350:, 2] = 0.0
    log["ee_ned"][350:, 2] = 0.4
    assert _metrics(log)["failures"] == []
    log["ee_ned"][250, 2] = 0.0  # the tool touches the ground in the hold
    m = _metrics(log)
    assert _kinds(m) == {"ground_strike": pytest.approx(2.5, abs=ulps(16, 4.0))}
    assert _metrics(log, World(ground=None))["failures"] == []  # free space: no ground
    # a mission that starts in the air is checked from its first sample
    air = mission_from_dict({"mission": {"start": "air", "steps": [{"type": "hold", "duration": 1.0}]}}).mission
    log = _log(100, step_index=np.zeros(100, dtype=int))
    log["ee_ned"][10, 2] = 0.01  # the tool, 1.01 m below the CoM
    assert _kinds(_metrics(log, plan=air)) == {"ground_strike": pytest.approx(0.1, abs=ulps(16))}


def test_non_finite_truth_and_every_failure_once_in_time_order():
    log = _log(300)
    log["v_ned"] = np.zeros((300, 3))
    log["v_ned"][280, 1] = np.inf
    log["p_ned"][200:, 0] = 0.6
    log["p_ned"][210:, 0] = 0.7
    log["contact_force_n"][100] = 2.5
    log["contact_force_n"][290] = 3.0
    m = _metrics(log)
    assert [f["kind"] for f in m["failures"]] == ["force_limit", "diverged", "tracking_error", "non_finite"]
    assert [f["t_s"] for f in m["failures"]] == pytest.approx([1.0, 2.0, 2.0, 2.8], abs=ulps(16, 4.0))
    assert "v_ned" in m["failures"][3]["detail"]
    assert json.dumps(m, allow_nan=False)  # JSON-ready: no NaN or inf leaks into metrics.json


def test_log_missing_samples_is_incomplete():
    log = _log(300)
    keep = np.ones(300, dtype=bool)
    keep[100:104] = False  # 4 of 300 missing (1.3 %), in one stretch
    short = {k: v[keep] for k, v in log.items()}
    m = compute_metrics(short, PLAN, WORLD, sim_time_s=3.0, log_hz=100.0)
    assert _kinds(m) == {"log_incomplete": pytest.approx(0.99, abs=ulps(16))}  # the gap after 0.99 s
    assert m["failures"][0]["detail"].startswith(
        "a gap of 0.050 s between rows (> 2 periods of 0.0100 s); 98.67 % of the log periods covered (< 99.5 %)"
    )
    keep[102:104] = True  # 2 missing in a row: 0.7 %, but a gap of three periods
    m = compute_metrics({k: v[keep] for k, v in log.items()}, PLAN, WORLD, sim_time_s=3.0, log_hz=100.0)
    assert _kinds(m) == {"log_incomplete": pytest.approx(0.99, abs=ulps(16))}
    keep[101] = True  # one row missing: a gap of two periods, 99.7 % covered
    m = compute_metrics({k: v[keep] for k, v in log.items()}, PLAN, WORLD, sim_time_s=3.0, log_hz=100.0)
    assert m["failures"] == [] and m["samples"] == 299 and m["samples_expected"] == 300.0
    assert m["log_max_gap_s"] == pytest.approx(0.02) and m["log_period_coverage"] == pytest.approx(299 / 300)


def test_an_empty_merged_log_is_a_failed_run_not_null_metrics(tmp_path):
    fc = _log(50)
    plant = {"t": np.arange(50) * DT + 100.0, "p_ned": np.zeros((50, 3))}  # another clock: nothing joins
    merged = merge_logs(fc, plant)
    assert merged["t"].size == 0
    mf = mission_from_dict(DOC, "synthetic.yaml")
    head = {"mission": "synthetic", "sim_time_s": 0.5}
    m = write_outputs(merged, mf, WORLD, tmp_path, head, sequencer_done=True, log_hz=100.0, figures=True)
    assert m["completed"] is False and m["sequencer_done"] is True
    assert m["failures"] == [{"kind": "log_incomplete", "t_s": 0.0, "detail": "empty log: 0 samples of 50 expected"}]
    assert json.loads((tmp_path / "metrics.json").read_text())["failures"][0]["kind"] == "log_incomplete"
    assert not list(tmp_path.glob("*.png"))  # nothing to draw


def test_completed_needs_the_sequencer_and_no_failure(tmp_path):
    mf = mission_from_dict(DOC, "synthetic.yaml")
    log = _log(100)
    head = {"sim_time_s": 1.0}
    assert write_outputs(log, mf, WORLD, tmp_path, head, sequencer_done=True, log_hz=100.0, figures=False)["completed"]
    assert not write_outputs(log, mf, WORLD, tmp_path, head, sequencer_done=False, log_hz=100.0, figures=False)[
        "completed"
    ]
    log["contact_force_n"][50] = 250.0  # the surface hit at 250 N
    m = write_outputs(log, mf, WORLD, tmp_path, head, sequencer_done=True, log_hz=100.0, figures=False)
    assert m["completed"] is False and [f["kind"] for f in m["failures"]] == ["force_limit"]


def test_uam_sitl_exits_1_when_a_failure_was_recorded(monkeypatch, tmp_path, capsys):
    from uam_sitl import cli, runner

    def fake_run(path, opts):
        metrics = {"completed": False, "failures": [{"kind": "force_limit", "t_s": 1.0, "detail": "x"}]}
        return runner.RunResult(metrics, tmp_path, {})

    monkeypatch.setattr(runner, "run_mission", fake_run)
    assert cli.main(["x.yaml", "--transport", "inproc", "--no-figures", "--quiet", "--out", str(tmp_path)]) == 1
    assert json.loads(capsys.readouterr().out.split("\nmetrics:")[0])["failures"][0]["kind"] == "force_limit"


# ----------------------------------------------------------------------------------
# Merging by plant time
# ----------------------------------------------------------------------------------
def test_merge_by_t_plant_joins_every_jittered_row_to_its_plant_row():
    rng = np.random.default_rng(4)
    n = 500
    k = np.arange(n)
    # The controller's clock runs 123.4 s ahead of the plant's; the newest sample it saw is
    # up to 4.9 ms off the 10 ms grid either way, in whole microseconds as the links carry it.
    t_plant = np.round((k * DT + rng.uniform(-0.0049, 0.0049, n)) * 1e6) * 1e-6
    t_plant[0] = 0.0
    fc = {
        "t": k * DT + 123.4 + rng.uniform(0.0, 1e-3, n),
        "t_plant": t_plant,
        "phase": np.full(n, "hold"),
        "p_ref_ned": np.zeros((n, 3)),
    }
    plant = {"t": np.arange(n + 1) * DT, "p_ned": np.arange(3 * (n + 1), dtype=float).reshape(n + 1, 3)}
    merged = merge_logs(fc, plant)
    assert merged["t"].size == n  # every row joins
    np.testing.assert_array_equal(merged["t"], plant["t"][:n])  # each to its own plant row
    np.testing.assert_array_equal(merged["p_ned"], plant["p_ned"][:n])
    np.testing.assert_array_equal(merged["t_fc"], fc["t"])
    assert merged["phase"].dtype.kind == "U"
    # rows before or after the plant's log, or without a stamp, do not join
    fc["t_plant"] = t_plant.copy()
    fc["t_plant"][[0, 7, 9]] = (-0.0051, math.nan, (n + 1) * DT)
    merged = merge_logs(fc, plant)
    assert merged["t"].size == n - 3 and not np.isin([0, 7, 9], np.round(merged["t"] / DT)).any()
    # nor rows more than half the plant log period from the nearest plant row (a 20 ms plant log)
    fc["t_plant"] = k * DT
    merged = merge_logs(fc, {"t": plant["t"][::2], "p_ned": plant["p_ned"][::2]}, plant_period_s=0.01)
    np.testing.assert_array_equal(merged["t_fc"], fc["t"][::2])
    # a log without t_plant (in lockstep the clocks are one) joins on t
    lockstep = merge_logs({"t": k * DT, "x": k}, plant)
    assert lockstep["t"].size == n and np.array_equal(lockstep["x"], k)


def test_string_phase_column_saves_without_pickle(tmp_path):
    log = ColumnLog()
    for phase in ("hold", "transfer", "contact"):
        log.add({"t": 0.0, "phase": phase, "p_ned": (0.0, 1.0, 2.0)})
    log.save(tmp_path / "log.npz")
    with np.load(tmp_path / "log.npz", allow_pickle=False) as z:
        assert z["phase"].tolist() == ["hold", "transfer", "contact"] and z["phase"].dtype.kind == "U"


# ----------------------------------------------------------------------------------
# Reach check at load
# ----------------------------------------------------------------------------------
def test_body_fixed_arm_target_out_of_reach_is_refused_at_load(tmp_path):
    vp = load_vehicle(REPO / "config" / "vehicle.yaml")
    for name in ("mission1", "mission2"):
        check_mission_arm(load_mission(REPO / "config" / "missions" / f"{name}.yaml"), vp.arm)
    doc = yaml.safe_load((REPO / "config" / "missions" / "mission1.yaml").read_text())
    doc["mission"]["vehicle"] = str(REPO / "config" / "vehicle.yaml")
    doc["mission"]["steps"][3]["target_frd"] = [2.0, 0.0, 0.0]
    path = tmp_path / "far.yaml"
    path.write_text(yaml.safe_dump(doc))
    where = r"far\.yaml: mission\.steps\[3\] \(arm_move\)\.target_frd: .*reach of 0\.300 m"
    with pytest.raises(ConfigError, match=where):
        check_mission_arm(load_mission(path), vp.arm)
    from uam_sitl.runner import RunOptions, run_mission

    with pytest.raises(ConfigError, match=r"steps\[3\] \(arm_move\)\.target_frd"):  # before anything flies
        run_mission(path, RunOptions(out_dir=tmp_path / "out", progress=False, write_figures=False))
    assert not (tmp_path / "out").exists()
    from uam_fc.onboard.cli import main as fc_main

    assert fc_main(["--mission", str(path), "--no-gcs"]) == 2  # uam-fc: a configuration error


# ----------------------------------------------------------------------------------
# The in-process runner's log
# ----------------------------------------------------------------------------------
def test_in_process_run_logs_plant_time_phase_and_total_torque_estimate(tmp_path):
    from uam_sitl.runner import RunOptions, run_mission

    res = run_mission(
        REPO / "config" / "missions" / "mission1.yaml",
        RunOptions(out_dir=tmp_path, progress=False, write_figures=False, max_time_s=2.0),
    )
    log, m = res.log, res.metrics
    assert np.array_equal(log["t_plant"], log["t"])  # one clock in process
    assert log["phase"].dtype.kind == "U" and set(log["phase"]) == {"move"}
    total = log["tau_hat_frd"] + log["tau_ff_frd"]  # the same float additions as the row's
    assert np.array_equal(log["tau_est_total_frd"], total) and np.abs(total).max() > 0.0
    # stopped early: not completed, though nothing failed
    assert m["sequencer_done"] is False and m["completed"] is False and m["failures"] == []
    assert m["samples"] == log["t"].size >= 0.99 * m["samples_expected"]
    assert m["phases"]["move"]["samples"] == log["t"].size
    assert M.DIVERGED_M == 0.5 and M.EE_ERROR_LIMIT_M == 0.05 and M.ARM_UNREACHABLE_S == 0.5
