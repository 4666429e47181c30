"""What every run writes, whatever its transport: metrics.json, log.npz, figures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .metrics import compute_metrics

__all__ = ["write_outputs"]


def write_outputs(
    arrays: dict[str, np.ndarray],
    mission_file,
    world,
    out_dir: Path,
    head: dict,
    *,
    sequencer_done: bool,
    log_hz: float,
    figures: bool,
    extra: dict | None = None,
    log: bool = True,
    sequencer_failures=(),
    merge_report: dict | None = None,
) -> dict:
    """Compute the metrics of a merged log of ``mission_file`` flown in ``world`` (its
    :class:`~uam_sitl.world.World`), write ``metrics.json``, ``log.npz`` and (if asked) the
    figures into ``out_dir``; return the metrics.

    ``head``: the run's description (it must hold ``sim_time_s``); ``sequencer_done``: the
    mission sequencer finished; ``log_hz``: the controller's log rate (rows per second of
    simulated time), which sets the samples a complete log has; ``sequencer_failures``: the
    sequencer's own failures (``contact_not_found``, ``timeout``: dicts); ``merge_report``:
    what the merge of the two processes' logs dropped (kept in ``metrics.json`` as
    ``log_merge``). ``completed`` is ``sequencer_done`` with no failure (:mod:`uam_sitl.metrics`)."""
    computed = compute_metrics(
        arrays,
        mission_file.mission,
        world,
        sim_time_s=float(head["sim_time_s"]),
        log_hz=log_hz,
        sequencer_failures=sequencer_failures,
        merge_report=merge_report,
    )
    failures = computed.pop("failures")
    metrics = dict(head)
    metrics["completed"] = bool(sequencer_done) and not failures
    metrics["sequencer_done"] = bool(sequencer_done)
    metrics["failures"] = failures
    metrics["sequencer_failures"] = [dict(f) for f in sequencer_failures]
    if merge_report is not None:
        metrics["log_merge"] = dict(merge_report)
    metrics.update(computed)
    if extra:
        metrics.update(extra)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    if log:  # compressing it is ~2 % of a mission 2 run: a campaign skips it for the runs it does not keep
        np.savez_compressed(out_dir / "log.npz", **arrays)
    if figures and computed["samples"]:
        from .figures import write_figures

        est = "with" if head.get("estimator", True) else "without"
        label = f"{mission_file.mission.name} ({est} estimator, {head.get('engine', '')})"
        write_figures(arrays, out_dir, label)
    return metrics
