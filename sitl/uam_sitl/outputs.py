"""What every run writes, whatever its transport: metrics.json, log.npz, figures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .metrics import compute_metrics

__all__ = ["write_outputs"]


def write_outputs(arrays: dict[str, np.ndarray], mission_file, world, out_dir: Path, head: dict, *,
                  sequencer_done: bool, log_hz: float, figures: bool, extra: dict | None = None,
                  log: bool = True) -> dict:
    """Compute the metrics of a merged log of ``mission_file`` flown in ``world`` (its
    :class:`~uam_sitl.world.World`), write ``metrics.json``, ``log.npz`` and (if asked) the
    figures into ``out_dir``; return the metrics.

    ``head``: the run's description (it must hold ``sim_time_s``); ``sequencer_done``: the
    mission sequencer finished; ``log_hz``: the controller's log rate (rows per second of
    simulated time), which sets the samples a complete log has. ``completed`` is
    ``sequencer_done`` with no failure (:mod:`uam_sitl.metrics`)."""
    computed = compute_metrics(arrays, mission_file.mission, world, sim_time_s=float(head["sim_time_s"]), log_hz=log_hz)
    failures = computed.pop("failures")
    metrics = dict(head)
    metrics["completed"] = bool(sequencer_done) and not failures
    metrics["sequencer_done"] = bool(sequencer_done)
    metrics["failures"] = failures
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
