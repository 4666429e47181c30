"""One campaign run in the worker, in this process: a run that raises is a row with its
traceback, a run past its wall-time limit a ``timeout`` row, and the store writes rows
that read back as they were (issue #14, items 3 and 4)."""

from __future__ import annotations

import copy
import dataclasses
import json
from pathlib import Path

import pyarrow.parquet as pq

from uam_sitl.campaign.scenario import build_tasks
from uam_sitl.campaign.spec import load_campaign
from uam_sitl.campaign.store import ResultStore
from uam_sitl.campaign.worker import ID_COLUMNS, NONDETERMINISTIC, metrics_row, run_task

DATA = Path(__file__).resolve().parent / "data" / "campaign"


def _task(**changes):
    task = build_tasks(load_campaign(DATA / "small.yaml"), [0])[0]
    return dataclasses.replace(task, **changes)


def test_a_run_that_raises_is_a_row_with_its_traceback():
    task = _task()
    doc = copy.deepcopy(task.mission_doc)
    doc["mission"]["steps"][1]["target_frd"] = [0.0, 0.0, 0.9]  # beyond the arm's 0.3 m reach
    row = run_task(dataclasses.replace(task, mission_doc=doc))
    assert row["status"] == "error" and row["completed"] is False
    assert "Traceback" in row["error"] and "target_frd" in row["error"]
    assert row["failure_kinds"] == "exception"
    assert set(ID_COLUMNS) <= set(row)
    assert row["sequencer_warnings"] == "[]" and row["sequencer_failures"] == "[]"  # no metrics, none known


def test_a_run_past_its_wall_time_limit_is_a_timeout_row():
    row = run_task(_task(time_limit_s=0.05))
    assert row["status"] == "timeout" and row["completed"] is False
    assert "wall_time_limit" in row["failure_kinds"].split(",")
    assert row["sim_time_s"] < 3.0  # stopped before the 3 s mission ended
    assert row["wall_time_limit"] is True


def test_a_kept_run_writes_its_documents_and_they_fly_to_the_same_row(tmp_path):
    task = _task(out_dir=str(tmp_path / "run"))
    row = run_task(task)
    assert row["status"] == "ok"
    for name in ("mission.yaml", "controller.yaml", "metrics.json", "log.npz"):
        assert (tmp_path / "run" / name).is_file(), name
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["disturbance_max_deviation_m"] == row["disturbance_max_deviation_m"]
    # a run not kept leaves nothing behind but its row
    again = run_task(dataclasses.replace(task, out_dir=None))
    assert {k: v for k, v in again.items() if k not in NONDETERMINISTIC} == {
        k: v for k, v in row.items() if k not in NONDETERMINISTIC
    }


def test_rows_read_back_as_written(tmp_path):
    store = ResultStore(tmp_path)
    rows = [
        {
            "run": 1,
            "index": 1,
            "grid": 0,
            "variant": "a",
            "seed": 8,
            "status": "ok",
            "completed": True,
            "x_m": 0.1 + 0.2,
            "vary.k": 3,
            "note": None,
        },
        {
            "run": 0,
            "index": 0,
            "grid": 0,
            "variant": "a",
            "seed": 7,
            "status": "error",
            "completed": False,
            "x_m": None,
            "vary.k": 2.5,
            "note": "n",
        },
    ]
    for r in rows:
        store.add(r)
    assert store.load() == {r["run"]: r for r in rows}  # JSON keeps floats exactly
    store.write_tables(list(store.load().values()))
    table = pq.read_table(tmp_path / "runs.parquet").to_pylist()
    assert [r["run"] for r in table] == [0, 1]
    assert table[1]["x_m"] == 0.1 + 0.2 and table[0]["x_m"] is None
    assert table[0]["vary.k"] == 2.5 and table[1]["vary.k"] == 3.0  # one column type: float
    assert not list(tmp_path.glob(".*"))  # no temporary file left


def test_the_row_holds_the_sequencer_warnings_and_failures(tmp_path):
    """metrics.json's ``sequencer_warnings`` and ``sequencer_failures`` lists are JSON text in
    the row (one string column each in runs.parquet), read back as they were."""
    task = _task()
    failure = {
        "kind": "contact_not_found",
        "t_s": 12.5,
        "step": 3,
        "detail": "steps[3] (ee_path): no contact within 0.05 m past the commanded plane",
    }
    warnings = [failure["detail"] + "; skipping the path and retracting", "steps[5] (goto): not within ..."]
    metrics = {"completed": True, "sim_time_s": 20.0, "sequencer_warnings": warnings, "sequencer_failures": [failure]}
    row = metrics_row(task, metrics, "ok", None, 1.0)
    assert json.loads(row["sequencer_warnings"]) == warnings and json.loads(row["sequencer_failures"]) == [failure]
    clean = dict(metrics_row(task, {"completed": True, "sim_time_s": 20.0}, "ok", None, 1.0), run=task.run + 1)
    assert clean["sequencer_warnings"] == "[]" and clean["sequencer_failures"] == "[]"
    store = ResultStore(tmp_path)
    store.write_tables([row, clean])
    table = pq.read_table(tmp_path / "runs.parquet").to_pylist()
    assert json.loads(table[0]["sequencer_failures"]) == [failure]
    assert json.loads(table[0]["sequencer_warnings"]) == warnings and table[1]["sequencer_failures"] == "[]"
