"""Shared fixtures: the default vehicle file and its parameters."""

from __future__ import annotations

from pathlib import Path

import pytest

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
