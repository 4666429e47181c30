"""A campaign's summary: success rate with its Wilson interval, metric statistics, per-variant
tables, the ``pass:`` criteria and the worst runs with the commands that replay them.

Input: the campaign's rows (one dict per run, the schema of ``runs.parquet``; see
``campaign_format``): ``run``, ``index``, ``grid``, ``variant``, ``seed``, ``status``,
``completed``, ``failure_kinds``, ``failures``, ``sequencer_warnings``, ``sequencer_failures``
(JSON lists as text), ``wall_time_s``, ``worker_host``,
``worker_pid``, ``vary.<name>`` and every scalar metric under its own name.

Definitions
-----------
* *success*: ``status == "ok"`` and ``completed``. Error and timeout rows are failures.
* *metric columns*: every key that is not one of the row schema's own columns
  (:data:`NON_METRIC_COLUMNS`) and not ``vary.*``, whose values are all numbers (bools and
  strings excluded) and at least one finite. A metric's statistics are over every row with a
  finite value, failed runs included (a failed run's error counts against the campaign);
  ``n`` says how many.
* *percentiles*: ``numpy.percentile(values, q, method="linear")`` over the finite values;
  ``median`` is ``p50``.
* *Wilson interval*: the 95 % Wilson score interval of the success count,
  :func:`wilson_interval`.
* *worst K*: failed runs (not a success, whatever the status) first, then successes; within
  each group the largest ``rank_by`` value first (rows without one last), ties by run id.

The rows are read by :mod:`.rows`, the ``pass:`` criteria parsed and evaluated by
:mod:`.criteria`, ``summary.md`` written by :mod:`.summary_markdown`; this module computes
the summary and writes both files. Only :func:`write_summary` does I/O.
"""

from __future__ import annotations

import json
import math
import numbers
import shlex
from pathlib import Path
from typing import Any

import numpy as np

from .criteria import OPS, STATS, Criterion, main_metrics, parse_criterion
from .rows import (
    NON_METRIC_COLUMNS,
    PERCENTILE_METHOD,
    _error_line,
    _finite,
    _kinds,
    _num,
    _plain,
    _run_id,
    _truthy,
    failures_of,
    is_success,
    metric_columns,
    percentile,
    variant_of,
    vary_columns,
)
from .summary_markdown import metric_unit, render_markdown

__all__ = [
    "wilson_interval",
    "Criterion",
    "parse_criterion",
    "summarize",
    "replay_commands",
    "write_summary",
    "render_markdown",
    "metric_columns",
    "vary_columns",
    "is_success",
    "variant_of",
    "main_metrics",
    "metric_unit",
    "NON_METRIC_COLUMNS",
    "STATS",
    "OPS",
    "DEFAULT_METRICS",
    "PERCENTILE_METHOD",
    "percentile",
    "failures_of",
]

#: z of the two-sided 95 % normal quantile, Phi^-1(0.975).
Z95 = 1.959963984540054
#: Metrics shown (figures, per-variant table) when neither the criteria nor rank_by name any.
DEFAULT_METRICS = (
    "ee_rms_error_m",
    "hold_max_deviation_m",
    "contact_force_rms_error_n",
    "contact_impact_peak_n",
    "pos_rms_error_m",
    "torque_estimate_rmse_nm",
)


# -- Wilson interval ------------------------------------------------------------------------
def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of ``k`` successes in ``n`` trials (95 % for the default z)::

        p = k / n,  c = (p + z^2 / 2n) / (1 + z^2 / n),
        h = z / (1 + z^2 / n) * sqrt(p (1 - p) / n + z^2 / 4n^2),  [c - h, c + h]

    The bounds at ``k = 0`` and ``k = n`` are exactly 0 and 1 (where the formula gives them
    up to rounding). ``n = 0``: ``(0.0, 1.0)``, nothing is known. ValueError unless
    ``0 <= k <= n``."""
    k, n = int(k), int(n)
    if n < 0 or not 0 <= k <= n:
        raise ValueError(f"wilson_interval: needs 0 <= k <= n, got k={k}, n={n}")
    if n == 0:
        return 0.0, 1.0
    p = k / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2.0 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n))
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return lo, hi


# -- statistics ----------------------------------------------------------------------------
def _stats(rows: list[dict], metric: str) -> dict:
    vals = _finite(rows, metric)
    if not vals:
        return {"median": None, "p95": None, "max": None, "n": 0}
    return {"median": percentile(vals, 50.0), "p95": percentile(vals, 95.0), "max": max(vals), "n": len(vals)}


def _counts(rows: list[dict]) -> tuple[dict, dict]:
    status = {"ok": 0, "error": 0, "timeout": 0}
    kinds: dict[str, int] = {}
    for r in rows:
        s = str(r.get("status"))
        status[s] = status.get(s, 0) + 1
        for k in _kinds(r):
            kinds[k] = kinds.get(k, 0) + 1
    kinds = dict(sorted(kinds.items(), key=lambda kv: (-kv[1], kv[0])))
    return status, kinds


def _success_block(rows: list[dict]) -> dict:
    n = len(rows)
    ns = sum(is_success(r) for r in rows)
    lo, hi = wilson_interval(ns, n)
    return {
        "n": n,
        "n_ok": sum(r.get("status") == "ok" for r in rows),
        "n_success": ns,
        "success_rate": ns / n if n else None,
        "wilson95": [lo, hi],
    }


# -- the summary -------------------------------------------------------------------------------
def _worst(rows: list[dict], rank_by: str | None, keep_worst: int) -> list[dict]:
    def key(r: dict) -> tuple:
        v = _num(r.get(rank_by)) if rank_by else None
        return (is_success(r), v is None, -(v if v is not None else 0.0), _run_id(r))

    return sorted(rows, key=key)[: max(0, int(keep_worst))]


def summarize(
    rows: list[dict], *, criteria: list[Criterion], rank_by: str | None, keep_worst: int, campaign: dict
) -> dict:
    """The content of ``summary.json`` (module doc for the definitions).

    ``campaign``: what the runner knows of the campaign (``name``, ``file``, ``runs_total``,
    ``seed``, ...), copied as is; its ``file`` and ``out`` (the output folder) make the replay
    commands (placeholders ``CAMPAIGN.yaml`` and ``OUT`` when absent).

    Keys: ``campaign``, ``n``, ``n_ok``, ``n_success``, ``n_failed``, ``success_rate`` (None
    without rows), ``wilson95`` [lo, hi], ``status`` {status: runs}, ``failure_kinds`` {kind:
    runs, most frequent first}, ``metrics`` {name: {median, p95, max, n}}, ``variants``
    {variant: {n, n_ok, n_success, success_rate, wilson95, status, failure_kinds, metrics}} in
    the order of their first run, ``key_metrics`` (those the tables and figures show first),
    ``pass`` [{text, value, holds, note}], ``passed``, ``rank_by``, ``worst`` [{run, index,
    grid, variant, seed, status, completed, failure_kinds, failures, error, rank_value, vary,
    replay}], ``cost`` {wall_time_total_s, wall_time_median_s, wall_time_max_s, n},
    ``percentiles`` (the method) and ``notes`` (what could not be evaluated, and why)."""
    rows = sorted(rows, key=_run_id)
    metrics = metric_columns(rows)
    notes: list[str] = []
    out: dict[str, Any] = {"campaign": campaign}
    out.update(_success_block(rows))
    out["n_failed"] = out["n"] - out["n_success"]
    out["status"], out["failure_kinds"] = _counts(rows)
    out["metrics"] = {m: _stats(rows, m) for m in metrics}

    variants: dict[str, list[dict]] = {}
    for r in rows:
        variants.setdefault(variant_of(r), []).append(r)
    out["variants"] = {}
    for name, vrows in variants.items():
        block = _success_block(vrows)
        block["status"], block["failure_kinds"] = _counts(vrows)
        block["metrics"] = {m: _stats(vrows, m) for m in metrics}
        out["variants"][name] = block

    key = [m for m in main_metrics(criteria, rank_by) if m in out["metrics"]]
    out["key_metrics"] = key or [m for m in DEFAULT_METRICS if m in out["metrics"]] or metrics[:4]

    results = []
    for c in criteria:
        holds, value = c.evaluate(rows)
        note = c.explain(rows)
        if note:
            notes.append(f"pass criterion {c.text!r} does not hold: {note}")
        results.append({"text": c.text, "value": _plain(value), "holds": holds, "note": note})
    out["pass"] = results
    out["passed"] = all(r["holds"] for r in results)

    out["rank_by"] = rank_by
    if rank_by and rows and rank_by not in out["metrics"]:
        notes.append(f"rank_by {rank_by!r}: no run has a finite value of it; worst runs ordered by failure and run id")
    camp_file = str(campaign.get("file") or "CAMPAIGN.yaml")
    camp_out = str(campaign.get("out") or "OUT")
    vcols = vary_columns(rows)
    worst = []
    for r in _worst(rows, rank_by, keep_worst):
        worst.append(
            {
                "run": _plain(r.get("run")),
                "index": _plain(r.get("index")),
                "grid": _plain(r.get("grid")),
                "variant": variant_of(r),
                "seed": _plain(r.get("seed")),
                "status": r.get("status"),
                "completed": _truthy(r.get("completed")),
                "success": is_success(r),
                "failure_kinds": _kinds(r),
                "failures": failures_of(r),
                "error": _error_line(r),
                "rank_value": _plain(r.get(rank_by)) if rank_by else None,
                "vary": {c[len("vary.") :]: _plain(r.get(c)) for c in vcols if c in r},
                "replay": replay_commands(camp_file, r, camp_out),
            }
        )
    out["worst"] = worst

    walls = _finite(rows, "wall_time_s")
    out["cost"] = {
        "wall_time_total_s": float(sum(walls)) if walls else 0.0,
        "wall_time_median_s": percentile(walls, 50.0) if walls else None,
        "wall_time_max_s": max(walls) if walls else None,
        "n": len(walls),
    }
    out["percentiles"] = f'numpy.percentile(values, q, method="{PERCENTILE_METHOD}") over the finite values'
    out["notes"] = notes
    return out


def replay_commands(campaign_file: str, row: dict, out_dir: str) -> list[str]:
    """The commands that fly ``row``'s run again.

    1. ``uam-campaign FILE --only RUN --keep all --out OUT/replay-RUN``: the campaign draws the
       same scenario again from its seed and run index (always available).
    2. ``uam-sitl OUT/runs/RUN/mission.yaml --transport inproc --seed SEED [--ablation A]
       --controller OUT/runs/RUN/controller.yaml``: the run's written documents flown
       directly. Only when the row says which ablation preset it flew
       (``row.get("ablation")``, from its metrics.json, a non-empty string): without it the
       run's switches are not known to be reproducible from these files (error and timeout
       rows have no metrics at all). The run folder exists only for kept runs."""
    run = row.get("run")
    run = int(run) if _num(run) is not None else run
    out = str(out_dir).rstrip("/") or "."
    q = shlex.quote
    cmds = [f"uam-campaign {q(str(campaign_file))} --only {run} --keep all --out {q(f'{out}/replay-{run}')}"]
    ablation = row.get("ablation")
    if isinstance(ablation, str) and ablation:
        seed = row.get("seed")
        seed = int(seed) if _num(seed) is not None else seed
        run_dir = f"{out}/runs/{run}"
        cmds.append(
            f"uam-sitl {q(run_dir + '/mission.yaml')} --transport inproc --seed {seed} "
            f"--ablation {q(ablation)} --controller {q(run_dir + '/controller.yaml')}"
        )
    return cmds


# -- writing -------------------------------------------------------------------------------------
def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return [_jsonable(x) for x in v.tolist()]
    if isinstance(v, Path):
        return str(v)
    if v is None or isinstance(v, str):
        return v
    if isinstance(v, (numbers.Real, np.bool_)):
        return _plain(v)
    return str(v)


def write_summary(out_dir: Path, summary: dict) -> None:
    """``summary.json`` (``json.dumps(indent=1)``, NaN and inf as null, numpy scalars as
    numbers, paths as strings) and ``summary.md`` (:func:`render_markdown`) into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "summary.json").write_text(json.dumps(_jsonable(summary), indent=1, allow_nan=False) + "\n")
    (out_dir / "summary.md").write_text(render_markdown(summary))
