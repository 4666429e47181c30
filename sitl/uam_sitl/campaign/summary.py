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

Only :func:`write_summary` does I/O.
"""

from __future__ import annotations

import json
import math
import numbers
import re
import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uam_fc.config import ConfigError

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
#: numpy.percentile's method for every percentile here.
PERCENTILE_METHOD = "linear"
#: Row-schema columns that are never metrics (``wall_time_s`` is reported under ``cost``);
#: ``vary.*`` columns are excluded too.
NON_METRIC_COLUMNS = frozenset({
    "run", "index", "grid", "variant", "seed", "status", "completed", "failure_kinds", "failures", "error",
    "wall_time_s", "worker_host", "worker_pid", "sequencer_warnings", "sequencer_failures",
})
#: ``STAT(metric)`` statistics of a criterion.
STATS = ("median", "mean", "p50", "p90", "p95", "p99", "max", "min", "count")
OPS = {"<=": lambda a, b: a <= b, "<": lambda a, b: a < b, ">=": lambda a, b: a >= b,
       ">": lambda a, b: a > b, "==": lambda a, b: a == b}
#: Metrics shown (figures, per-variant table) when neither the criteria nor rank_by name any.
DEFAULT_METRICS = ("ee_rms_error_m", "hold_max_deviation_m", "contact_force_rms_error_n", "contact_impact_peak_n",
                   "pos_rms_error_m", "torque_estimate_rmse_nm")
#: Statuses that count under ``count(...)`` besides the failure kinds.
_COUNTED_STATUSES = ("error", "timeout")

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_NAME = r"[A-Za-z_][A-Za-z0-9_.]*"
_CRITERION = re.compile(
    rf"\s*(?:(?P<rate>success_rate)|(?P<stat>[A-Za-z_][A-Za-z0-9_]*)\s*\(\s*(?P<metric>[^()]*?)\s*\))"
    rf"\s*(?P<op><=|>=|==|<|>|=<|=>|!=|=)\s*(?P<bound>\S.*?)\s*")


# -- small helpers -------------------------------------------------------------------------
def _num(v: Any) -> float | None:
    """``v`` as a finite float, else None (None, NaN, inf, bools, strings)."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real):
        return None
    f = float(v)
    return f if math.isfinite(f) else None


def _is_numeric_value(v: Any) -> bool:
    """A number (finite or not) that is not a bool."""
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def _missing(v: Any) -> bool:
    return v is None or (_is_numeric_value(v) and not math.isfinite(float(v)))


def _truthy(v: Any) -> bool:
    if isinstance(v, str):
        return v.strip().lower() in ("true", "1", "yes")
    return bool(v) if v is not None and not (_is_numeric_value(v) and math.isnan(float(v))) else False


def is_success(row: dict) -> bool:
    """``status == "ok"`` and ``completed``."""
    return row.get("status") == "ok" and _truthy(row.get("completed"))


def variant_of(row: dict) -> str:
    """The row's variant, "" when it has none (missing, None, or NaN as a table reads an empty cell)."""
    v = row.get("variant")
    return v if isinstance(v, str) else ""


def _kinds(row: dict) -> list[str]:
    """The row's failure kinds (``failure_kinds`` is comma-joined, "" if none)."""
    s = row.get("failure_kinds")
    if not isinstance(s, str):
        return []
    return [k.strip() for k in s.split(",") if k.strip()]


def _run_id(row: dict) -> tuple:
    r = row.get("run")
    return (0, int(r)) if _num(r) is not None else (1, str(r))


def percentile(values: list[float], q: float) -> float:
    """The ``q``-th percentile of finite ``values`` as every campaign statistic takes it."""
    return float(np.percentile(np.asarray(values, dtype=float), q, method=PERCENTILE_METHOD))


def _finite(rows: list[dict], metric: str) -> list[float]:
    out = []
    for r in rows:
        f = _num(r.get(metric))
        if f is not None:
            out.append(f)
    return out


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


# -- pass criteria ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Criterion:
    """One ``pass:`` line: ``success_rate OP x``, ``STAT(metric) OP x`` or
    ``count(kind) OP x``.

    ``stat``: ``"success_rate"``, one of :data:`STATS`; ``metric``: the metric column (the
    failure kind or status for ``count``), None for ``success_rate``; ``op``: one of
    :data:`OPS`; ``bound``: x."""

    text: str
    stat: str
    metric: str | None
    op: str
    bound: float

    def value(self, rows: list[dict]) -> float | None:
        """The statistic over ``rows`` (None when it is undefined: no rows for
        ``success_rate``, no finite value of the metric for the others).

        ``count(kind)``: the rows whose ``failure_kinds`` hold ``kind``; ``count(error)`` and
        ``count(timeout)`` count rows of that status."""
        if self.stat == "success_rate":
            return sum(is_success(r) for r in rows) / len(rows) if rows else None
        if self.stat == "count":
            if self.metric in _COUNTED_STATUSES:
                return sum(r.get("status") == self.metric for r in rows)
            return sum(self.metric in _kinds(r) for r in rows)
        vals = _finite(rows, self.metric)
        if not vals:
            return None
        if self.stat == "mean":
            return float(np.mean(vals))
        if self.stat == "max":
            return max(vals)
        if self.stat == "min":
            return min(vals)
        q = 50.0 if self.stat == "median" else float(self.stat[1:])
        return percentile(vals, q)

    def evaluate(self, rows: list[dict]) -> tuple[bool, float | None]:
        """``(holds, value)``; a criterion whose value is undefined does not hold
        (:meth:`explain` says why)."""
        v = self.value(rows)
        if v is None:
            return False, None
        return bool(OPS[self.op](v, self.bound)), v

    def explain(self, rows: list[dict]) -> str | None:
        """Why the criterion cannot be evaluated on ``rows``, or None when it can."""
        if self.value(rows) is not None:
            return None
        if self.stat == "success_rate":
            return "no runs"
        if not any(self.metric in r for r in rows):
            return f"no run has a metric {self.metric!r} (misspelt, or not a metric of this mission)"
        return f"no run has a finite value of {self.metric!r}"


def parse_criterion(text: Any, source: str, key: str) -> Criterion:
    """One ``pass:`` entry (``source: key:`` in every message, e.g. ``campaigns/x.yaml: pass[1]:``).

    Grammar: ``success_rate OP x`` | ``STAT(metric) OP x`` | ``count(kind) OP x`` with STAT
    one of median, mean, p50, p90, p95, p99, max, min; OP one of ``<= < >= > ==``; x a finite
    number (a fraction in 0..1 for success_rate, >= 0 for count). Metric names are checked
    only when the rows are known (:meth:`Criterion.explain`)."""

    def fail(msg: str):
        raise ConfigError(f"{source}: {key}: {msg}")

    form = ("write 'success_rate >= 0.98', 'p95(ee_rms_error_m) <= 0.006' or 'count(contact_aborted) == 0' "
            f"(statistics: {', '.join(STATS)}; operators: {', '.join(OPS)})")
    if not isinstance(text, str):
        fail(f"a criterion is a string; got {type(text).__name__} {text!r}: {form}")
    m = _CRITERION.fullmatch(text)
    if m is None:
        fail(f"cannot read criterion {text!r}: {form}")
    op = m.group("op")
    if op not in OPS:
        fail(f"unknown operator {op!r} in {text!r}; operators: {', '.join(OPS)}")
    bound_text = m.group("bound")
    if not re.fullmatch(_NUMBER, bound_text):
        fail(f"the bound of {text!r} must be a number, got {bound_text!r}")
    bound = float(bound_text)
    if not math.isfinite(bound):
        fail(f"the bound of {text!r} must be finite, got {bound_text!r}")
    if m.group("rate"):
        if not 0.0 <= bound <= 1.0:
            fail(f"success_rate is a fraction in 0..1 (0.98, not 98); got {bound_text} in {text!r}")
        return Criterion(text=text.strip(), stat="success_rate", metric=None, op=op, bound=bound)
    stat, metric = m.group("stat"), m.group("metric")
    if stat not in STATS:
        hint = " (success_rate takes no parentheses)" if stat == "success_rate" else ""
        fail(f"unknown statistic {stat!r} in {text!r}{hint}; statistics: {', '.join(STATS)}")
    if not re.fullmatch(_NAME, metric):
        fail(f"{stat}(...) takes one metric name such as ee_rms_error_m, got {metric!r} in {text!r}")
    if metric.startswith("vary."):
        fail(f"{metric!r} is a sampled value, not a metric, in {text!r}")
    if stat == "count" and bound < 0.0:
        fail(f"a count is >= 0; got {bound_text} in {text!r}")
    return Criterion(text=text.strip(), stat=stat, metric=metric, op=op, bound=bound)


def main_metrics(criteria: list[Criterion], rank_by: str | None) -> list[str]:
    """The metrics the criteria (other than success_rate and count) and ``rank_by`` name, in
    that order, each once: what the figures and the per-variant table show first."""
    out: list[str] = []
    for c in criteria:
        if c.stat not in ("success_rate", "count") and c.metric not in out:
            out.append(c.metric)
    if rank_by and rank_by not in out:
        out.append(rank_by)
    return out


# -- columns ------------------------------------------------------------------------------------
def _keys(rows: list[dict]) -> list[str]:
    seen: dict[str, None] = {}
    for r in rows:
        for k in r:
            seen.setdefault(k, None)
    return list(seen)


def metric_columns(rows: list[dict]) -> list[str]:
    """The numeric metric columns of ``rows`` (module doc), in first-seen order."""
    out = []
    for k in _keys(rows):
        if k in NON_METRIC_COLUMNS or k.startswith("vary."):
            continue
        vals = [r[k] for r in rows if k in r and r[k] is not None]
        if vals and all(_is_numeric_value(v) for v in vals) and any(math.isfinite(float(v)) for v in vals):
            out.append(k)
    return out


def vary_columns(rows: list[dict]) -> list[str]:
    """The ``vary.*`` columns of ``rows``, in first-seen order."""
    return [k for k in _keys(rows) if k.startswith("vary.")]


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
    return {"n": n, "n_ok": sum(r.get("status") == "ok" for r in rows), "n_success": ns,
            "success_rate": ns / n if n else None, "wilson95": [lo, hi]}


# -- the summary -------------------------------------------------------------------------------
def _plain(v: Any) -> Any:
    """JSON-ready: numpy scalars to Python, non-finite floats to None."""
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, numbers.Integral):
        return int(v)
    if isinstance(v, numbers.Real):
        f = float(v)
        return f if math.isfinite(f) else None
    return v


def failures_of(row: dict) -> list:
    """A row's failures as a list (``failures`` is JSON text in runs.parquet and results/)."""
    raw = row.get("failures")
    if isinstance(raw, list):
        return raw
    if isinstance(raw, str) and raw.strip():
        try:
            parsed = json.loads(raw)
        except ValueError:
            return [{"kind": "?", "detail": raw}]
        return parsed if isinstance(parsed, list) else [parsed]
    return []


def _error_line(row: dict) -> str | None:
    """The last line of the row's traceback (the exception), if it has one."""
    err = row.get("error")
    if not isinstance(err, str) or not err.strip():
        return None
    return err.strip().splitlines()[-1]


def _worst(rows: list[dict], rank_by: str | None, keep_worst: int) -> list[dict]:
    def key(r: dict) -> tuple:
        v = _num(r.get(rank_by)) if rank_by else None
        return (is_success(r), v is None, -(v if v is not None else 0.0), _run_id(r))

    return sorted(rows, key=key)[:max(0, int(keep_worst))]


def summarize(rows: list[dict], *, criteria: list[Criterion], rank_by: str | None, keep_worst: int,
              campaign: dict) -> dict:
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
        worst.append({
            "run": _plain(r.get("run")), "index": _plain(r.get("index")), "grid": _plain(r.get("grid")),
            "variant": variant_of(r), "seed": _plain(r.get("seed")), "status": r.get("status"),
            "completed": _truthy(r.get("completed")), "success": is_success(r),
            "failure_kinds": _kinds(r), "failures": failures_of(r), "error": _error_line(r),
            "rank_value": _plain(r.get(rank_by)) if rank_by else None,
            "vary": {c[len("vary."):]: _plain(r.get(c)) for c in vcols if c in r},
            "replay": replay_commands(camp_file, r, camp_out),
        })
    out["worst"] = worst

    walls = _finite(rows, "wall_time_s")
    out["cost"] = {"wall_time_total_s": float(sum(walls)) if walls else 0.0,
                   "wall_time_median_s": percentile(walls, 50.0) if walls else None,
                   "wall_time_max_s": max(walls) if walls else None, "n": len(walls)}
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
        cmds.append(f"uam-sitl {q(run_dir + '/mission.yaml')} --transport inproc --seed {seed} "
                    f"--ablation {q(ablation)} --controller {q(run_dir + '/controller.yaml')}")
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


# -- markdown ----------------------------------------------------------------------------------
#: Metric-name suffix -> (unit shown, scale from SI). Longer suffixes first.
_UNITS = (("_m_s", "m/s", 1.0), ("_nm", "N m", 1.0), ("_m", "mm", 1e3), ("_n", "N", 1.0), ("_s", "s", 1.0),
          ("_rad", "deg", 180.0 / math.pi), ("fraction", "%", 100.0))


def metric_unit(name: str) -> tuple[str, float]:
    """The unit a metric is shown in and its scale from the SI value: ``_m`` in mm, ``_n``
    in N, ``_nm`` in N m, ``_s`` in s, ``_rad`` in deg, ``*fraction`` in %; ``("", 1.0)`` else."""
    for suffix, unit, scale in _UNITS:
        if name.endswith(suffix):
            return unit, scale
    return "", 1.0


def _fmt(v: Any, scale: float = 1.0) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, numbers.Integral):
        return str(int(v * scale)) if scale == 1.0 else f"{v * scale:.4g}"
    if isinstance(v, numbers.Real):
        f = float(v) * scale
        return f"{f:.4g}" if math.isfinite(f) else "-"
    return str(v)


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{100.0 * v:.1f} %"


def _cell(s: Any) -> str:
    return str(s).replace("|", "\\|").replace("\n", " ")


def _table(header: list[str], body: list[list[Any]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in body]
    return lines


def _metric_value(name: str, v: Any) -> str:
    unit, scale = metric_unit(name)
    return _fmt(v, scale) + (f" {unit}" if unit and v is not None else "")


def _criterion_value(text: str, v: Any) -> str:
    if v is not None and text.startswith("success_rate"):
        return f"{_fmt(v)} ({_pct(v)})"
    m = re.search(r"\(\s*([^()]*?)\s*\)", text)
    if v is None or text.startswith("count") or m is None:
        return _fmt(v)
    return _metric_value(m.group(1), v)


def render_markdown(summary: dict) -> str:
    """``summary.md``: header, pass criteria, metrics, variants, failure kinds, worst runs with
    their sampled values and replay commands, cost."""
    s = summary
    camp = s.get("campaign") or {}
    L: list[str] = [f"# Campaign {camp.get('name') or '(unnamed)'}", ""]
    for k, v in camp.items():
        if k != "name":
            L.append(f"- {k}: `{v}`")
    lo, hi = s["wilson95"]
    L += ["", f"**Success: {s['n_success']} of {s['n']} runs = {_pct(s['success_rate'])}** "
              f"(95 % Wilson interval {_pct(lo)} - {_pct(hi)}). Success: status ok and completed; errors "
              "and timeouts are failures.", ""]
    L.append("Status: " + ", ".join(f"{k} {v}" for k, v in s["status"].items()) + ".")
    L.append("")
    verdict = "PASSED" if s["passed"] else "FAILED"
    L += ["## Pass criteria", "", f"**{verdict}**" + ("" if s["pass"] else " (no criteria)"), ""]
    if s["pass"]:
        L += _table(["criterion", "value", "met", "note"],
                    [[f"`{p['text']}`", _criterion_value(p["text"], p["value"]), "yes" if p["holds"] else "**no**",
                      p.get("note") or ""] for p in s["pass"]])
        L.append("")
    L += ["## Metrics", "",
          "Over every run with a finite value, failed runs included (n: how many). Percentiles: "
          f"`{s['percentiles']}`.", ""]
    if s["metrics"]:
        body = []
        for name, st in s["metrics"].items():
            unit, scale = metric_unit(name)
            body.append([f"`{name}`", unit, st["n"], _fmt(st["median"], scale), _fmt(st["p95"], scale),
                         _fmt(st["max"], scale)])
        L += _table(["metric", "unit", "n", "median", "p95", "max"], body)
    else:
        L.append("No metrics (no run produced any).")
    L.append("")
    key = s.get("key_metrics") or []
    L += ["## Variants", ""]
    header = ["variant", "n", "success", "Wilson 95 %", "failures"] + [
        f"`{m}` median / p95 (n)" + (f" [{metric_unit(m)[0]}]" if metric_unit(m)[0] else "") for m in key]
    body = []
    for name, v in s["variants"].items():
        row = [f"`{name}`" if name else "(all)", v["n"], f"{v['n_success']} ({_pct(v['success_rate'])})",
               f"{_pct(v['wilson95'][0])} - {_pct(v['wilson95'][1])}",
               ", ".join([f"{k} {c}" for k, c in v["failure_kinds"].items()]
                         + [f"status {st} {c}" for st, c in v["status"].items() if st != "ok" and c]) or "-"]
        for m in key:
            st = v["metrics"].get(m) or {}
            scale = metric_unit(m)[1]
            row.append(f"{_fmt(st.get('median'), scale)} / {_fmt(st.get('p95'), scale)} ({st.get('n', 0)})")
        body.append(row)
    L += _table(header, body) + [""]
    L += ["## Failure kinds", "", "Runs with each kind (a run may have several):", ""]
    rows = [[f"`{k}`", c] for k, c in s["failure_kinds"].items()]
    rows += [[f"status {st}", c] for st, c in s["status"].items() if st != "ok" and c]
    L += (_table(["kind", "runs"], rows) if rows else ["None."]) + [""]
    rank = s.get("rank_by")
    L += [f"## Worst {len(s['worst'])} runs", "",
          "Failed runs first, then " + (f"the largest `{rank}`" if rank else "by run id") + "; ties by run id.", ""]
    for w in s["worst"]:
        state = "success" if w["success"] else ("failed: " + (", ".join(w["failure_kinds"]) or
                                                               f"status {w['status']}, completed {w['completed']}"))
        variant = f", variant `{w['variant']}`" if w["variant"] else ""
        L.append(f"### Run {w['run']} (index {w['index']}, grid {w['grid']}{variant}, seed {w['seed']}): {state}")
        L.append("")
        if rank:
            L.append(f"- `{rank}` = {_metric_value(rank, w['rank_value'])}")
        if w["vary"]:
            L.append("- sampled: " + ", ".join(f"`{k}` = {_fmt(v)}" for k, v in w["vary"].items()))
        for f in w["failures"]:
            if isinstance(f, dict):
                t = f.get("t_s")
                at = f" at t = {_fmt(t)} s" if t is not None else ""
                L.append(f"- failure `{f.get('kind')}`{at}: {f.get('detail', '')}")
        if w["error"]:
            L.append(f"- error: `{w['error']}`")
        L += ["", "```sh", *w["replay"], "```", ""]
    wr = s.get("worst_replay")
    if wr:
        same = ("each gave the same row again (every column but wall time and worker)" if wr["identical"] else
                "**not all gave the same row again**: " + "; ".join(
                    f"run {m['run']}: {', '.join(m['columns'])}" for m in wr["mismatched"]))
        L += [f"These runs were flown again with their logs and mission figures kept in `runs/RUN/`: {same}.", ""]
    c = s["cost"]
    L += ["## Cost", "",
          f"Wall time of {c['n']} runs: {_fmt(c['wall_time_total_s'])} s in total "
          f"({_fmt(c['wall_time_total_s'] / 3600.0)} h of worker time), {_fmt(c['wall_time_median_s'])} s median "
          f"per run, {_fmt(c['wall_time_max_s'])} s max.", ""]
    if s.get("notes"):
        L += ["## Notes", ""] + [f"- {n}" for n in s["notes"]] + [""]
    return "\n".join(L)
