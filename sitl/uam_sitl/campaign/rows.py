"""Reading a campaign's rows: one dict per run in the schema of ``runs.parquet`` (see
``campaign_format`` and :mod:`.summary` for the definitions), as the summary, the pass
criteria and the figures all read them: success, variant, failure kinds and failures, the
metric and ``vary.*`` columns, finite numbers and the one percentile method.

A row read back from a table may carry NaN for an empty cell, numpy scalars, or text for a
bool; every reader here accepts them.
"""

from __future__ import annotations

import json
import math
import numbers
from typing import Any

import numpy as np

__all__ = [
    "NON_METRIC_COLUMNS",
    "PERCENTILE_METHOD",
    "percentile",
    "is_success",
    "variant_of",
    "metric_columns",
    "vary_columns",
    "failures_of",
]

#: numpy.percentile's method for every percentile here.
PERCENTILE_METHOD = "linear"
#: Row-schema columns that are never metrics (``wall_time_s`` is reported under ``cost``);
#: ``vary.*`` columns are excluded too.
NON_METRIC_COLUMNS = frozenset(
    {
        "run",
        "index",
        "grid",
        "variant",
        "seed",
        "status",
        "completed",
        "failure_kinds",
        "failures",
        "error",
        "wall_time_s",
        "worker_host",
        "worker_pid",
        "sequencer_warnings",
        "sequencer_failures",
    }
)


def _num(v: Any) -> float | None:
    """``v`` as a finite float, else None (None, NaN, inf, bools, strings)."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real):
        return None
    f = float(v)
    return f if math.isfinite(f) else None


def _is_numeric_value(v: Any) -> bool:
    """A number (finite or not) that is not a bool."""
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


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


def _keys(rows: list[dict]) -> list[str]:
    seen: dict[str, None] = {}
    for r in rows:
        for k in r:
            seen.setdefault(k, None)
    return list(seen)


def metric_columns(rows: list[dict]) -> list[str]:
    """The numeric metric columns of ``rows`` (defined in :mod:`.summary`), in first-seen order."""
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
