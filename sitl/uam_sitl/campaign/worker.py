"""One campaign run in a worker process: a :class:`~.scenario.RunTask` in, one row out.

:func:`run_task` never raises: a run that raises becomes a row with ``status: error`` and
the traceback, one stopped by its wall-time limit ``status: timeout``. It is what the
local pool and Dask workers call (by reference, so a worker needs uam-fc installed, not
the campaign files). The run's documents are written to its folder as ``mission.yaml``
and ``controller.yaml``, so every run can be flown again on its own with ``uam-sitl``.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import socket
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

import yaml

from .scenario import RunTask

__all__ = ["run_task", "warm_up", "write_run_documents", "metrics_row", "ID_COLUMNS", "NONDETERMINISTIC"]

#: The columns every row starts with. ``failures``, ``sequencer_warnings`` and
#: ``sequencer_failures`` (the mission sequencer's, :class:`uam_fc.trajectory.SequencerFailure`
#: dicts: tasks not done as planned) are JSON lists as text, storable in any table.
ID_COLUMNS = (
    "run",
    "index",
    "grid",
    "variant",
    "seed",
    "status",
    "completed",
    "failure_kinds",
    "failures",
    "sequencer_warnings",
    "sequencer_failures",
    "error",
    "scenario_sha",
    "wall_time_s",
    "worker_host",
    "worker_pid",
)
#: Columns that depend on the machine and the moment, not on the scenario: left out when
#: two executors' rows are compared (everything else is bit-identical).
NONDETERMINISTIC = ("wall_time_s", "worker_host", "worker_pid", "real_time_factor", "loop_wall_time_s")
#: metrics.json keys not copied into a row (given elsewhere or not scalars).
_SKIP = {"failures", "completed", "seed", "phases", "sequencer_warnings", "sequencer_failures"}


def write_run_documents(task: RunTask, out_dir: Path) -> tuple[Path, Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    header = (
        f"# Run {task.run} of campaign {task.campaign!r} (draw {task.index}, variant {task.variant!r}, "
        f"plant seed {task.seed}), written by uam-campaign.\n"
    )
    mission = out_dir / "mission.yaml"
    mission.write_text(header + yaml.safe_dump(task.mission_doc, sort_keys=False, default_flow_style=None))
    controller = out_dir / "controller.yaml"
    controller.write_text(header + yaml.safe_dump(task.controller_doc, sort_keys=False, default_flow_style=None))
    return mission, controller


def _scalar(v: Any) -> Any:
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return v
    if isinstance(v, (int, float)):
        return float(v)
    return json.dumps(v, default=str)


def metrics_row(task: RunTask, metrics: dict | None, status: str, error: str | None, wall: float) -> dict:
    m = metrics or {}
    failures = list(m.get("failures") or [])
    if status == "error":
        failures.append({"kind": "exception", "t_s": None, "detail": (error or "").strip().splitlines()[-1:]})
    elif status == "timeout":
        failures.append(
            {
                "kind": "wall_time_limit",
                "t_s": m.get("sim_time_s"),
                "detail": f"stopped after {task.time_limit_s} s of wall time",
            }
        )
    row: dict[str, Any] = {
        "run": task.run,
        "index": task.index,
        "grid": task.grid,
        "variant": task.variant,
        "seed": task.seed,
        "status": status,
        "completed": bool(m.get("completed")) and status == "ok",
        "failure_kinds": ",".join(sorted({str(f.get("kind")) for f in failures})),
        "failures": json.dumps(failures, default=str),
        "sequencer_warnings": json.dumps(list(m.get("sequencer_warnings") or []), default=str),
        "sequencer_failures": json.dumps(list(m.get("sequencer_failures") or []), default=str),
        "error": error or "",
        "scenario_sha": task.scenario_sha,
        "wall_time_s": wall,
        "worker_host": socket.gethostname(),
        "worker_pid": os.getpid(),
        "ablation": task.ablation or m.get("ablation") or "",
    }
    for k, v in task.sampled.items():
        row[k] = _scalar(v)
    for k, v in m.items():
        if k in _SKIP or k in row:
            continue
        if k == "wall_time_s":
            k = "loop_wall_time_s"
        if isinstance(v, (dict, list)):
            continue
        row[k] = _scalar(v)
    for k, v in row.items():
        if isinstance(v, float) and not math.isfinite(v):
            row[k] = None
    return row


def _fly(task: RunTask, mission: Path, controller: Path, out_dir: Path) -> dict:
    if task.transport == "inproc":
        from ..runner import RunOptions, run_mission

        return run_mission(
            mission,
            RunOptions(
                seed=task.seed,
                ablation=task.ablation,
                out_dir=out_dir,
                engine=task.engine,
                controller_path=controller,
                progress=False,
                write_figures=task.figures,
                write_log=task.out_dir is not None,
                max_wall_s=task.time_limit_s,
            ),
        ).metrics
    from ..cli import build_parser
    from ..sitl_run import run_sitl

    argv = [
        str(mission),
        "--transport",
        "mavlink",
        "--seed",
        str(task.seed),
        "--controller",
        str(controller),
        "--engine",
        task.engine,
        "--quiet",
        "--no-gcs",
        "--timeout",
        str(task.time_limit_s),
    ]
    if task.ablation:
        argv += ["--ablation", task.ablation]
    if not task.figures:
        argv.append("--no-figures")
    metrics, _ = run_sitl(build_parser().parse_args(argv), out_dir)
    return metrics


def warm_up() -> None:
    """Import what a run needs (numpy, MuJoCo, the controller, the plant): a pool runs it
    when a worker starts, so no run's wall time carries the imports."""
    import mujoco  # noqa: F401

    from .. import runner  # noqa: F401


def run_task(task: RunTask) -> dict:
    """Fly ``task``; its row (never raises)."""
    t0 = time.perf_counter()
    keep = task.out_dir is not None
    out_dir = Path(task.out_dir) if keep else Path(tempfile.mkdtemp(prefix=f"uam-campaign-{task.run}-"))
    metrics, error, status = None, None, "ok"
    try:
        mission, controller = write_run_documents(task, out_dir)
        metrics = _fly(task, mission, controller, out_dir)
        if metrics.get("wall_time_limit"):
            status = "timeout"
    except Exception:  # a run that raises is a result of the campaign, not its end
        status, error = "error", traceback.format_exc()
    finally:
        if not keep:
            shutil.rmtree(out_dir, ignore_errors=True)
    return metrics_row(task, metrics, status, error, time.perf_counter() - t0)
