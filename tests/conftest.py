"""Shared fixtures: the default vehicle file and its parameters; a short hover mission."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from uam_fc.config import load_vehicle

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_VEHICLE_PATH = REPO_ROOT / "config" / "vehicle.yaml"


@pytest.fixture(scope="session")
def vehicle_path() -> Path:
    """Path of the default vehicle file, ``config/vehicle.yaml``."""
    return DEFAULT_VEHICLE_PATH


@pytest.fixture(scope="session")
def vehicle(vehicle_path):
    """``VehicleParams`` of the default vehicle file (frozen, so safe to share)."""
    return load_vehicle(vehicle_path)


def write_hover_mission(path: Path, duration: float, **world) -> Path:
    """A mission that starts in the air at 1 m and holds for ``duration`` s (a flight of a
    fraction of a second, for what a run writes rather than how it flies), with ``world``'s
    keys beside seed 3 and the start; written to ``path``."""
    doc = {"mission": {"name": path.stem, "vehicle": str(DEFAULT_VEHICLE_PATH), "start": "air",
                       "steps": [{"type": "hold", "duration": duration}]},
           "world": {"seed": 3, "initial": {"p_ned": [0.0, 0.0, -1.0]}, **world}}
    path.write_text(yaml.safe_dump(doc))
    return path
