"""Figures of a campaign's rows (PNG, matplotlib Agg): metric CDFs per variant, metrics
against each varied parameter, and the success rate against each numeric varied parameter.

Rows follow the row schema of ``runs.parquet`` (:mod:`uam_sitl.campaign.summary`). Success is
``status == "ok" and completed``. Values are shown in the units of ``summary.md`` (``_m`` in
mm, ``*fraction`` in %, ...; :func:`~uam_sitl.campaign.summary.metric_unit`).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from .summary import (
    DEFAULT_METRICS,
    _num,
    _run_id,
    is_success,
    metric_columns,
    metric_unit,
    variant_of,
    vary_columns,
    wilson_interval,
)

__all__ = ["write_campaign_figures", "MAX_METRICS", "MAX_VARY", "MAX_BINS", "MAX_VARIANT_LINES"]

MAX_METRICS = 6  # main metrics drawn (one CDF each; the rows of the vs_ figures)
MAX_VARY = 24  # varied parameters drawn (one vs_ and one success_vs_ figure each)
MAX_BINS = 10  # bins of a success_vs_ figure
MAX_VARIANT_LINES = 8  # variants drawn as their own line; more are drawn as one "all runs" line


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "value"


def _label(metric: str) -> str:
    unit = metric_unit(metric)[0]
    return f"{metric} [{unit}]" if unit else metric


def _variants(rows: list[dict]) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for r in rows:
        out.setdefault(variant_of(r), []).append(r)
    if len(out) > MAX_VARIANT_LINES:
        return {"all runs": rows}
    return out


def _is_number(v) -> bool:
    return _num(v) is not None


def _varied(rows: list[dict]) -> list[tuple[str, bool]]:
    """``(vary column, numeric)`` for each vary column with more than one value, at most
    :data:`MAX_VARY`."""
    out = []
    for c in vary_columns(rows):
        vals = [r.get(c) for r in rows if r.get(c) is not None]
        if not vals:
            continue
        numeric = all(_is_number(v) for v in vals)
        distinct = {float(v) for v in vals} if numeric else {repr(v) for v in vals}
        if len(distinct) > 1:
            out.append((c, numeric))
    return out[:MAX_VARY]


def _save(fig, plt, path: Path, paths: list[Path]) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    paths.append(path)


def write_campaign_figures(rows: list[dict], out_dir: Path, *, metrics: list[str] | None = None) -> list[Path]:
    """Write into ``out_dir`` and return the files written:

    * ``cdf_<metric>.png``: the empirical CDF of each main metric, one line per variant (over
      the runs with a finite value, failed ones included);
    * ``vs_<vary>.png``: each main metric against the varied parameter (one panel per metric),
      successes as dots, failed runs as red crosses; failed runs without a value as red ticks
      on the bottom edge. A non-numeric parameter is drawn at one x position per value;
    * ``success_vs_<vary>.png``: the success rate in bins of each numeric varied parameter
      (each distinct value its own bin when there are at most :data:`MAX_BINS`, else
      :data:`MAX_BINS` equal-width bins) with 95 % Wilson intervals, one line per variant.

    ``metrics``: the main metrics (those of the pass criteria and rank_by,
    :func:`~uam_sitl.campaign.summary.main_metrics`); None or empty: those of
    :data:`~uam_sitl.campaign.summary.DEFAULT_METRICS` the rows have, else their first metric
    columns. Only metrics with a finite value are drawn; at most :data:`MAX_METRICS` of them
    and :data:`MAX_VARY` varied parameters (those with more than one value), so at most
    6 + 2 x 12 figures."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = sorted(rows, key=_run_id)
    present = metric_columns(rows)
    wanted = list(metrics) if metrics else ([m for m in DEFAULT_METRICS if m in present] or present)
    main = [m for m in dict.fromkeys(wanted) if m in present][:MAX_METRICS]
    plt = _plt()
    paths: list[Path] = []
    variants = _variants(rows)

    for m in main:
        unit, scale = metric_unit(m)
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        for name, vrows in variants.items():
            vals = np.sort([v * scale for v in (_num(r.get(m)) for r in vrows) if v is not None])
            if vals.size == 0:
                continue
            y = np.arange(1, vals.size + 1) / vals.size
            ax.step(
                np.concatenate([[vals[0]], vals]),
                np.concatenate([[0.0], y]),
                where="post",
                label=f"{name or 'all runs'} (n={vals.size})",
            )
        ax.set_xlabel(_label(m))
        ax.set_ylabel("fraction of runs")
        ax.set_ylim(0.0, 1.02)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
        ax.set_title(f"CDF of {m}")
        _save(fig, plt, out_dir / f"cdf_{_safe(m)}.png", paths)

    used: set[str] = set()
    for col, numeric in _varied(rows):
        name = col[len("vary.") :]
        stem = _safe(name)
        while stem in used:
            stem += "_"
        used.add(stem)
        x_all = [r.get(col) for r in rows]
        if numeric:
            xs = [_num(v) for v in x_all]
            ticks = None
        else:
            # One x position per value, in the order of their text.
            by_key = {repr(v): str(v) for v in x_all if v is not None}
            cats = sorted(by_key, key=lambda k: (by_key[k], k))
            xs = [float(cats.index(repr(v))) if v is not None else None for v in x_all]
            ticks = [by_key[k] for k in cats]
        ok = [is_success(r) for r in rows]

        if main:
            fig, axes = plt.subplots(len(main), 1, figsize=(6.4, 2.4 * len(main) + 0.6), sharex=True, squeeze=False)
            for ax, m in zip(axes[:, 0], main):
                scale = metric_unit(m)[1]
                pts = {True: ([], []), False: ([], [])}
                miss = []
                for x, r, s in zip(xs, rows, ok):
                    if x is None:
                        continue
                    y = _num(r.get(m))
                    if y is None:
                        if not s:
                            miss.append(x)
                        continue
                    pts[s][0].append(x)
                    pts[s][1].append(y * scale)
                ax.plot(*pts[True], "o", ms=3, alpha=0.6, label="success")
                if pts[False][0]:
                    ax.plot(*pts[False], "x", color="red", ms=5, label="failed")
                if miss:
                    ax.plot(
                        miss,
                        [0.0] * len(miss),
                        "|",
                        color="red",
                        ms=12,
                        transform=ax.get_xaxis_transform(),
                        label="failed, no value",
                    )
                ax.set_ylabel(_label(m), fontsize=8)
                ax.grid(True, alpha=0.3)
            axes[0, 0].legend(loc="best", fontsize=7)
            axes[-1, 0].set_xlabel(name)
            if ticks is not None:
                axes[-1, 0].set_xticks(range(len(ticks)), ticks, rotation=30, fontsize=7)
                axes[-1, 0].set_xlim(-0.5, len(ticks) - 0.5)
            fig.suptitle(f"metrics against {name}", fontsize=10)
            _save(fig, plt, out_dir / f"vs_{stem}.png", paths)

        if numeric:
            fig, ax = plt.subplots(figsize=(6.4, 4.0))
            finite = [x for x in xs if x is not None]
            distinct = sorted(set(finite))
            if len(distinct) <= MAX_BINS:
                width = min((b - a for a, b in zip(distinct, distinct[1:])), default=1.0)
            else:
                width = (distinct[-1] - distinct[0]) / MAX_BINS
            for j, (vname, vrows) in enumerate(variants.items()):
                # Variants side by side within a bin, so that their intervals stay readable.
                dodge = (j - 0.5 * (len(variants) - 1)) * 0.3 * width / max(1, len(variants))
                vx = [_num(r.get(col)) for r in vrows]
                vs = [is_success(r) for r in vrows]
                centres, rates, err_lo, err_hi = [], [], [], []
                if len(distinct) <= MAX_BINS:
                    bins = [(d, d, d) for d in distinct]
                else:
                    edges = np.linspace(distinct[0], distinct[-1], MAX_BINS + 1)
                    bins = [(edges[i], edges[i + 1], 0.5 * (edges[i] + edges[i + 1])) for i in range(MAX_BINS)]
                for i, (a, b, c) in enumerate(bins):
                    last = i == len(bins) - 1
                    sel = [
                        s
                        for x, s in zip(vx, vs)
                        if x is not None and (x == a if a == b else (a <= x < b or (last and x == b)))
                    ]
                    if not sel:
                        continue
                    k, n = sum(sel), len(sel)
                    lo, hi = wilson_interval(k, n)
                    centres.append(c + dodge)
                    rates.append(k / n)
                    err_lo.append(k / n - lo)
                    err_hi.append(hi - k / n)
                if centres:
                    ax.errorbar(
                        centres,
                        rates,
                        yerr=[err_lo, err_hi],
                        marker="o",
                        capsize=3,
                        label=f"{vname or 'all runs'} (n={sum(x is not None for x in vx)})",
                    )
            ax.set_xlabel(name)
            ax.set_ylabel("success rate (95 % Wilson)")
            ax.set_ylim(-0.02, 1.05)
            ax.grid(True, alpha=0.3)
            ax.legend(loc="lower left", fontsize=8)
            ax.set_title(f"success rate against {name}")
            _save(fig, plt, out_dir / f"success_vs_{stem}.png", paths)
    return paths
