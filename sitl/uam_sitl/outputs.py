"""What every run writes, whatever its transport: metrics.json, log.npz, figures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .metrics import compute_metrics

__all__ = ["write_outputs"]


def write_outputs(arrays: dict[str, np.ndarray], mission_file, world, out_dir: Path, head: dict, *, estimator: bool,
                  figures: bool, extra: dict | None = None) -> dict:
    """Compute the metrics of a merged log of ``mission_file`` flown in ``world`` (its
    :class:`~uam_sitl.world.World`), write ``metrics.json``, ``log.npz`` and (if asked) the
    figures into ``out_dir``; return the metrics."""
    metrics = dict(head)
    metrics.update(compute_metrics(arrays, disturbance_starts=[d.t_start for d in world.disturbances],
                                   estimator=estimator))
    if extra:
        metrics.update(extra)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    np.savez_compressed(out_dir / "log.npz", **arrays)
    if figures:
        from .figures import write_figures

        label = f"{mission_file.mission.name} ({'with' if estimator else 'without'} estimator, {head.get('engine', '')})"
        write_figures(arrays, out_dir, label)
    return metrics
