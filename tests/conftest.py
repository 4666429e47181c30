"""Shared fixtures: the default vehicle file and its parameters, the default controller
parameters. The plain helpers the test modules share are in ``helpers.py``."""

from __future__ import annotations

from pathlib import Path

import pytest

from uam_fc.config import load_vehicle
from uam_fc.control.params import load_controller

from helpers import VEHICLE_YAML


@pytest.fixture(scope="session")
def vehicle_path() -> Path:
    """Path of the default vehicle file, ``config/vehicle.yaml``."""
    return VEHICLE_YAML


@pytest.fixture(scope="session")
def vehicle(vehicle_path):
    """``VehicleParams`` of the default vehicle file (frozen, so safe to share)."""
    return load_vehicle(vehicle_path)


@pytest.fixture(scope="session")
def vp(vehicle):
    """``vehicle`` under the short name the flight tests give it."""
    return vehicle


@pytest.fixture(scope="session")
def cp():
    """The default ``ControllerParams`` (``config/controller.yaml``; frozen, so safe to share)."""
    return load_controller()
