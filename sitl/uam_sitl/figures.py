"""Figures like the thesis' Fig. 1 and 2, drawn from a run log (PNG, matplotlib Agg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .metrics import TORQUE_ESTIMATE, TORQUE_TRUTH

__all__ = ["write_figures"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _label(ax, xlabel: str, ylabel: str, title: str) -> None:
    """Axis labels, a light grid, the legend and the title of a one-axes figure."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title)


def _save(plt, fig, path: Path) -> Path:
    """Lay ``fig`` out, write it to ``path`` (PNG, 110 dpi) and close it; returns ``path``."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_figures(log: dict[str, np.ndarray], out_dir: Path, title: str) -> list[Path]:
    """The four figures of a run's log (the arrays of its ``log.npz``) as PNGs in
    ``out_dir``, titled ``title``; their paths."""
    plt = _plt()
    out_dir = Path(out_dir)
    t = log["t"]
    paths: list[Path] = []

    # 1. End-effector position against its reference, NED, over time (thesis Fig. 1).
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for i, name in enumerate(("north", "east", "down")):
        axes[i].plot(t, log["ee_ned"][:, i], label="end effector")
        axes[i].plot(t, log["ee_ref_ned"][:, i], "--", label="reference")
        axes[i].plot(t, log["p_ned"][:, i], ":", label="vehicle CoM", alpha=0.7)
        axes[i].set_ylabel(f"{name} [m]")
        axes[i].grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{title}: end-effector position (NED)")
    paths.append(_save(plt, fig, out_dir / "ee_position.png"))

    # 2. End-effector path in the horizontal plane (thesis Fig. 2).
    fig, ax = plt.subplots(figsize=(6, 6))
    m = log["ee_tracking"].astype(bool)
    if m.any():
        ax.plot(log["ee_ref_ned"][m, 1], log["ee_ref_ned"][m, 0], "--", label="reference")
        ax.plot(log["ee_ned"][m, 1], log["ee_ned"][m, 0], label="end effector")
    else:
        ax.plot(log["ee_ned"][:, 1], log["ee_ned"][:, 0], label="end effector")
    ax.set_aspect("equal", adjustable="datalim")
    _label(ax, "east [m]", "north [m]", f"{title}: end-effector path (top view)")
    paths.append(_save(plt, fig, out_dir / "ee_path.png"))

    # 3. Estimated against true disturbance torque (FRD; the pair the metrics score) and force (NED).
    truth, est = TORQUE_TRUTH, TORQUE_ESTIMATE
    truth_label = "true non-rotor torque"
    fig, axes = plt.subplots(3, 2, figsize=(11, 7), sharex=True)
    for i, name in enumerate("xyz"):
        axes[i, 0].plot(t, log[truth][:, i], label=truth_label)
        axes[i, 0].plot(t, log[est][:, i], label=f"estimated ({est})")
        axes[i, 0].set_ylabel(f"torque {name} [N m]")
        axes[i, 0].grid(True, alpha=0.3)
        axes[i, 1].plot(t, log["f_true_ned"][:, i], label="true (tool force)")
        axes[i, 1].plot(t, log["f_est_ned"][:, i], label="estimated (I&I + feedforward)")
        axes[i, 1].set_ylabel(f"force {'NED'[i]} [N]")
        axes[i, 1].grid(True, alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[0, 1].legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    fig.suptitle(f"{title}: disturbance estimates")
    paths.append(_save(plt, fig, out_dir / "disturbance.png"))

    # 4. Contact force.
    fig, ax = plt.subplots(figsize=(8, 3.5))
    if "force_peak_n" in log:  # the physics steps' peak since the row before: what the metrics judge
        ax.plot(t, log["force_peak_n"], color="0.7", lw=0.8, label="peak since the row before (1 kHz, true)")
    ax.plot(t, log["contact_force_n"], label="normal force (true)")
    ax.plot(t, np.where(log["pressing"].astype(bool), log["contact_force_cmd_n"], np.nan), "--", label="commanded")
    _label(ax, "time [s]", "force [N]", f"{title}: contact force")
    paths.append(_save(plt, fig, out_dir / "contact_force.png"))
    return paths
