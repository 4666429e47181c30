"""MAVLink mission items and their conversion into a uam-fc :class:`~uam_fc.mission.MissionPlan`.

The two parts: the items as the wire carries them (:mod:`~uam_fc.gcs.mission_wire`) and the
conversion of a flight plan into the steps the sequencer flies, with what each command means
(:mod:`~uam_fc.gcs.mission_convert`). This module gathers their public names.
"""

from __future__ import annotations

from .mission_convert import (
    MAX_DISTANCE_M,
    MAX_SPEED_M_S,
    MIN_ALT_BELOW_HOME_M,
    SETTLE_TIMEOUT_S,
    MissionConversion,
    items_to_plan,
)
from .mission_wire import MissionItem, MissionItemError, command_name, result_name

__all__ = [
    "MissionItem",
    "MissionItemError",
    "MissionConversion",
    "items_to_plan",
    "command_name",
    "result_name",
    "MAX_DISTANCE_M",
    "MIN_ALT_BELOW_HOME_M",
    "MAX_SPEED_M_S",
    "SETTLE_TIMEOUT_S",
]
