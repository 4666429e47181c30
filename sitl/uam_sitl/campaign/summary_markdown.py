"""``summary.md``: a campaign's summary (:func:`~uam_sitl.campaign.summary.summarize`) as
Markdown for people, metrics in the units their names say (:func:`metric_unit`).
"""

from __future__ import annotations

import math
import numbers
import re
from typing import Any

__all__ = ["metric_unit", "render_markdown"]

#: Metric-name suffix -> (unit shown, scale from SI). Longer suffixes first.
_UNITS = (
    ("_m_s", "m/s", 1.0),
    ("_nm", "N m", 1.0),
    ("_m", "mm", 1e3),
    ("_n", "N", 1.0),
    ("_s", "s", 1.0),
    ("_rad", "deg", 180.0 / math.pi),
    ("fraction", "%", 100.0),
)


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
    L += [
        "",
        f"**Success: {s['n_success']} of {s['n']} runs = {_pct(s['success_rate'])}** "
        f"(95 % Wilson interval {_pct(lo)} - {_pct(hi)}). Success: status ok and completed; errors "
        "and timeouts are failures.",
        "",
    ]
    L.append("Status: " + ", ".join(f"{k} {v}" for k, v in s["status"].items()) + ".")
    L.append("")
    verdict = "PASSED" if s["passed"] else "FAILED"
    L += ["## Pass criteria", "", f"**{verdict}**" + ("" if s["pass"] else " (no criteria)"), ""]
    if s["pass"]:
        L += _table(
            ["criterion", "value", "met", "note"],
            [
                [
                    f"`{p['text']}`",
                    _criterion_value(p["text"], p["value"]),
                    "yes" if p["holds"] else "**no**",
                    p.get("note") or "",
                ]
                for p in s["pass"]
            ],
        )
        L.append("")
    L += [
        "## Metrics",
        "",
        f"Over every run with a finite value, failed runs included (n: how many). Percentiles: `{s['percentiles']}`.",
        "",
    ]
    if s["metrics"]:
        body = []
        for name, st in s["metrics"].items():
            unit, scale = metric_unit(name)
            body.append(
                [f"`{name}`", unit, st["n"], _fmt(st["median"], scale), _fmt(st["p95"], scale), _fmt(st["max"], scale)]
            )
        L += _table(["metric", "unit", "n", "median", "p95", "max"], body)
    else:
        L.append("No metrics (no run produced any).")
    L.append("")
    key = s.get("key_metrics") or []
    L += ["## Variants", ""]
    header = ["variant", "n", "success", "Wilson 95 %", "failures"] + [
        f"`{m}` median / p95 (n)" + (f" [{metric_unit(m)[0]}]" if metric_unit(m)[0] else "") for m in key
    ]
    body = []
    for name, v in s["variants"].items():
        row = [
            f"`{name}`" if name else "(all)",
            v["n"],
            f"{v['n_success']} ({_pct(v['success_rate'])})",
            f"{_pct(v['wilson95'][0])} - {_pct(v['wilson95'][1])}",
            ", ".join(
                [f"{k} {c}" for k, c in v["failure_kinds"].items()]
                + [f"status {st} {c}" for st, c in v["status"].items() if st != "ok" and c]
            )
            or "-",
        ]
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
    L += [
        f"## Worst {len(s['worst'])} runs",
        "",
        "Failed runs first, then " + (f"the largest `{rank}`" if rank else "by run id") + "; ties by run id.",
        "",
    ]
    for w in s["worst"]:
        state = (
            "success"
            if w["success"]
            else ("failed: " + (", ".join(w["failure_kinds"]) or f"status {w['status']}, completed {w['completed']}"))
        )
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
        same = (
            "each gave the same row again (every column but wall time and worker)"
            if wr["identical"]
            else "**not all gave the same row again**: "
            + "; ".join(f"run {m['run']}: {', '.join(m['columns'])}" for m in wr["mismatched"])
        )
        L += [f"These runs were flown again with their logs and mission figures kept in `runs/RUN/`: {same}.", ""]
    c = s["cost"]
    L += [
        "## Cost",
        "",
        f"Wall time of {c['n']} runs: {_fmt(c['wall_time_total_s'])} s in total "
        f"({_fmt(c['wall_time_total_s'] / 3600.0)} h of worker time), {_fmt(c['wall_time_median_s'])} s median "
        f"per run, {_fmt(c['wall_time_max_s'])} s max.",
        "",
    ]
    if s.get("notes"):
        L += ["## Notes", ""] + [f"- {n}" for n in s["notes"]] + [""]
    return "\n".join(L)
