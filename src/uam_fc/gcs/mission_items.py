"""MAVLink mission items and their conversion into a uam-fc :class:`~uam_fc.mission.MissionPlan`.

The two parts: the items as the wire carries them (:mod:`~uam_fc.gcs.mission_wire`) and the
conversion of a flight plan into the steps the sequencer flies, with what each command means
(:mod:`~uam_fc.gcs.mission_convert`). This module gathers their public names.
"""

from __future__ import annotations

from .mission_convert import *  # noqa: F403  (the conversion and its limits)
from .mission_convert import __all__ as _convert_names
from .mission_wire import MissionItem, MissionItemError, command_name, result_name

__all__ = ["MissionItem", "MissionItemError", "command_name", "result_name", *_convert_names]
