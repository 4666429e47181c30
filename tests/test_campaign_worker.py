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
from uam_sitl.campaign.worker import ID_COLUMNS, NONDETERMINISTIC, run_task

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
    assert {k: v for k, v in again.items() if k not in NONDETERMINISTIC} == \
        {k: v for k, v in row.items() if k not in NONDETERMINISTIC}


def test_rows_read_back_as_written(tmp_path):
    store = ResultStore(tmp_path)
    rows = [{"run": 1, "index": 1, "grid": 0, "variant": "a", "seed": 8, "status": "ok", "completed": True,
             "x_m": 0.1 + 0.2, "vary.k": 3, "note": None},
            {"run": 0, "index": 0, "grid": 0, "variant": "a", "seed": 7, "status": "error", "completed": False,
             "x_m": None, "vary.k": 2.5, "note": "n"}]
    for r in rows:
        store.add(r)
    assert store.load() == {r["run"]: r for r in rows}  # JSON keeps floats exactly
    store.write_tables(list(store.load().values()))
    table = pq.read_table(tmp_path / "runs.parquet").to_pylist()
    assert [r["run"] for r in table] == [0, 1]
    assert table[1]["x_m"] == 0.1 + 0.2 and table[0]["x_m"] is None
    assert table[0]["vary.k"] == 2.5 and table[1]["vary.k"] == 3.0  # one column type: float
    assert not list(tmp_path.glob(".*"))  # no temporary file left
