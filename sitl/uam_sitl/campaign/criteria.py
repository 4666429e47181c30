"""The ``pass:`` criteria of a campaign: :func:`parse_criterion` reads one line of the
campaign file (``success_rate OP x``, ``STAT(metric) OP x``, ``count(kind) OP x``) into a
:class:`Criterion`, which evaluates it over the campaign's rows.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from uam_fc.config import ConfigError

from .rows import _finite, _kinds, is_success, percentile

__all__ = ["STATS", "OPS", "Criterion", "parse_criterion", "main_metrics"]

#: ``STAT(metric)`` statistics of a criterion.
STATS = ("median", "mean", "p50", "p90", "p95", "p99", "max", "min", "count")
OPS = {
    "<=": lambda a, b: a <= b,
    "<": lambda a, b: a < b,
    ">=": lambda a, b: a >= b,
    ">": lambda a, b: a > b,
    "==": lambda a, b: a == b,
}
#: Statuses that count under ``count(...)`` besides the failure kinds.
_COUNTED_STATUSES = ("error", "timeout")

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_NAME = r"[A-Za-z_][A-Za-z0-9_.]*"
_CRITERION = re.compile(
    r"\s*(?:(?P<rate>success_rate)|(?P<stat>[A-Za-z_][A-Za-z0-9_]*)\s*\(\s*(?P<metric>[^()]*?)\s*\))"
    r"\s*(?P<op><=|>=|==|<|>|=<|=>|!=|=)\s*(?P<bound>\S.*?)\s*"
)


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

    form = (
        "write 'success_rate >= 0.98', 'p95(ee_rms_error_m) <= 0.006' or 'count(contact_aborted) == 0' "
        f"(statistics: {', '.join(STATS)}; operators: {', '.join(OPS)})"
    )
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
