"""Hardware abstraction layer: the only code that knows wire formats (``docs/links.md``).

Interfaces and clocks live in :mod:`uam_fc.hal.base`; backends are MAVLink 2 over TCP
(controller side :mod:`~uam_fc.hal.mavlink_vehicle`, plant side
:mod:`~uam_fc.hal.mavlink_plant`, fields in :mod:`~uam_fc.hal.mavlink_codec`), Zenoh
(:mod:`~uam_fc.hal.zenoh_arm`, payloads in
:mod:`~uam_fc.hal.arm_codec`) and in-process queues (:mod:`~uam_fc.hal.inproc`), chosen
by URI with :mod:`~uam_fc.hal.uri`. The MAVLink and Zenoh backends are imported on first
use, so importing the HAL does not load pymavlink or zenoh.
"""

from __future__ import annotations

import importlib

from .base import (
    ArmLink,
    Clock,
    ClockError,
    LinkEncodeError,
    LinkError,
    LinkStats,
    MonotonicClock,
    PlantArmLink,
    PlantVehicleLink,
    SimClock,
    VehicleLink,
)
from .inproc import InprocBus
from .uri import (
    open_arm_link,
    open_plant_arm_link,
    open_plant_vehicle_link,
    open_vehicle_link,
    parse_link_uri,
)

_LAZY = {
    "MavlinkVehicleLink": "mavlink_vehicle",
    "MavlinkPlantVehicleLink": "mavlink_plant",
    "ZenohArmLink": "zenoh_arm",
    "ZenohPlantArmLink": "zenoh_arm",
    "ArmCodecError": "arm_codec",
}

__all__ = [
    "ArmLink",
    "Clock",
    "ClockError",
    "LinkEncodeError",
    "LinkError",
    "LinkStats",
    "MonotonicClock",
    "PlantArmLink",
    "PlantVehicleLink",
    "SimClock",
    "VehicleLink",
    "InprocBus",
    "open_vehicle_link",
    "open_plant_vehicle_link",
    "open_arm_link",
    "open_plant_arm_link",
    "parse_link_uri",
    *_LAZY,
]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
