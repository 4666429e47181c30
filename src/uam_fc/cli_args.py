"""Command-line options the project's commands share."""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_config_args"]


def add_config_args(ap: argparse.ArgumentParser, overlay_example: str = "config/controller/vio.yaml") -> None:
    """``--vehicle``, ``--controller`` and ``--controller-overlay``: the configuration files
    uam-fc and uam-sitl both take."""
    ap.add_argument(
        "--vehicle", type=Path, default=None, help="vehicle YAML (default: the mission's, else config/vehicle.yaml)"
    )
    ap.add_argument("--controller", type=Path, default=None, help="controller YAML (default: config/controller.yaml)")
    ap.add_argument(
        "--controller-overlay",
        type=Path,
        action="append",
        default=[],
        metavar="FILE",
        help="a partial controller YAML merged over the controller file (repeatable, in order), "
        f"e.g. {overlay_example}",
    )
