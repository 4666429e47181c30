"""How much of a flight a merged log covers, judged by time rather than by a row count.

A row count alone lets a log lose 0.4 s in one stretch (around a touchdown, say) and still
look 99 % complete; in real time a stalled plant clock joins many controller rows to one
plant row, and each would count. These judge the plant times the rows carry.
"""

from __future__ import annotations

import numpy as np

__all__ = ["log_coverage", "log_incomplete", "LOG_MISSING_FRACTION", "LOG_GAP_PERIODS", "LOG_REPEAT_FRACTION"]

LOG_MISSING_FRACTION = 0.005  # a log covering fewer than this share of its periods is incomplete
LOG_GAP_PERIODS = 2.0  # a gap between two distinct plant times longer than this many log periods
LOG_REPEAT_FRACTION = 0.05  # rows that repeat the plant time of the row before, beyond this share


def log_coverage(t: np.ndarray, sim_time_s: float, log_hz: float) -> tuple[dict, float]:
    """How much of the flight the rows cover, by time: ``log_max_gap_s`` (the longest stretch
    between two distinct plant times), ``log_repeat_fraction`` (the share of rows whose plant
    time repeats the row before) and ``log_period_coverage`` (the share of the log periods
    from the first row's to the end of the flight, ``sim_time_s``, that hold a row: the rows
    start with the mission's first reference); and the time (s) the longest gap starts at."""
    hz = float(log_hz)
    u = np.unique(t[np.isfinite(t)]) if t.size else t
    if u.size == 0:
        return {"log_max_gap_s": float(sim_time_s), "log_repeat_fraction": None, "log_period_coverage": 0.0}, 0.0
    d = np.diff(u)
    gap, gap_at = (float(np.max(d)), float(u[int(np.argmax(d))])) if d.size else (0.0, float(u[0]))
    rep = float(np.mean(np.diff(t) == 0.0)) if t.size > 1 else 0.0
    # a row at t covers the log period it is nearest to
    idx = np.unique(np.floor(u * hz + 0.5 + 1e-6).astype(np.int64))
    periods = max(1, int(np.floor((max(float(sim_time_s), float(u[-1])) - float(u[0])) * hz + 1e-6)), idx.size)
    return {
        "log_max_gap_s": gap,
        "log_repeat_fraction": rep,
        "log_period_coverage": min(1.0, idx.size / periods),
    }, gap_at


def log_incomplete(
    cov: dict, gap_at: float, n: int, expected: float, log_hz: float, merge_report: dict | None
) -> dict | None:
    """The ``log_incomplete`` failure, or None: an empty log, a gap between distinct plant
    times over :data:`LOG_GAP_PERIODS` log periods, rows repeating one plant time beyond
    :data:`LOG_REPEAT_FRACTION`, or fewer than ``1 - LOG_MISSING_FRACTION`` of the periods
    covered. ``t_s``: where the first such stretch is (0 for an empty log)."""
    dropped = int((merge_report or {}).get("dropped_fc_rows", 0) or 0)
    tail = f"; the merge dropped {dropped} controller rows" if dropped else ""
    if n == 0:
        return {
            "kind": "log_incomplete",
            "t_s": 0.0,
            "detail": f"empty log: 0 samples of {expected:.0f} expected{tail}",
        }
    why = []
    period = 1.0 / float(log_hz)
    if cov["log_max_gap_s"] > LOG_GAP_PERIODS * period + 1e-9:
        why.append(
            f"a gap of {cov['log_max_gap_s']:.3f} s between rows (> {LOG_GAP_PERIODS:g} periods of {period:.4f} s)"
        )
    rep = cov["log_repeat_fraction"] or 0.0
    if rep > LOG_REPEAT_FRACTION:
        why.append(f"{100 * rep:.1f} % of the rows repeat one plant time (> {100 * LOG_REPEAT_FRACTION:g} %)")
    if cov["log_period_coverage"] < 1.0 - LOG_MISSING_FRACTION:
        why.append(
            f"{100 * cov['log_period_coverage']:.2f} % of the log periods covered "
            f"(< {100 * (1 - LOG_MISSING_FRACTION):g} %)"
        )
    if not why:
        return None
    return {
        "kind": "log_incomplete",
        "t_s": gap_at,
        "detail": "; ".join(why) + f" ({n} samples of {expected:.0f} expected{tail})",
    }
