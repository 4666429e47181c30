"""MAVLink commands (COMMAND_LONG / COMMAND_INT) to :mod:`uam_fc.commander` requests.

Pure. :func:`translate` answers either a commander request (the control loop applies it
at a tick boundary and the ack carries its :class:`~uam_fc.commander.Result`) or a
``MAV_RESULT`` to send at once (bad arguments, unknown command). Commands the link answers
itself (message intervals, REQUEST_MESSAGE, storage) are listed in :data:`LINK_COMMANDS`.

The arm/tool command (``MAV_CMD_USER_1`` = 31010, documented in ``docs/gcs.md``):
param1 frame (0: FRD relative to the vehicle CoM, 1: NED world), param2 speed (m/s, 0 or
NaN: ``arm_speed``), param5/6/7 x, y, z (m).
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from ..commander_types import (
    ArmRequest,
    Disarm,
    Land,
    Mode,
    Result,
    ReturnToLaunch,
    SetMode,
    StartMission,
    Takeoff,
    ToolTarget,
)
from .px4 import FORCE_MAGIC, mode_from_custom

__all__ = ["translate", "mav_result", "LINK_COMMANDS", "MAV_CMD_TOOL_TARGET"]

MAV_CMD_TOOL_TARGET = mavlink.MAV_CMD_USER_1

LINK_COMMANDS = frozenset(
    {
        mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
        mavlink.MAV_CMD_GET_MESSAGE_INTERVAL,
        mavlink.MAV_CMD_REQUEST_MESSAGE,
        mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
        mavlink.MAV_CMD_PREFLIGHT_STORAGE,
        mavlink.MAV_CMD_GET_HOME_POSITION,
    }
)

_RESULT = {
    Result.ACCEPTED: mavlink.MAV_RESULT_ACCEPTED,
    Result.DENIED: mavlink.MAV_RESULT_DENIED,
    Result.FAILED: mavlink.MAV_RESULT_FAILED,
    Result.TEMPORARILY_REJECTED: mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
}


def mav_result(result: Result) -> int:
    return _RESULT[result]


def _unset(v: float) -> bool:
    return v is None or not math.isfinite(v)


def translate(command: int, p: tuple, home_alt_m: float):
    """``p``: the 7 params as floats (COMMAND_INT x/y already scaled to degrees).
    ``home_alt_m``: AMSL altitude of the home position, for MAV_CMD_NAV_TAKEOFF whose
    param7 is AMSL (PX4). Returns a request or a ``(MAV_RESULT, text)`` tuple."""
    p1, p2, p3, p4, p5, p6, p7 = p
    if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
        if p1 not in (0.0, 1.0):
            return mavlink.MAV_RESULT_DENIED, f"arm/disarm: param1 must be 0 or 1, got {p1!r}"
        force = int(p2) == FORCE_MAGIC if math.isfinite(p2) else False
        return ArmRequest(force) if p1 == 1.0 else Disarm(force)
    if command == mavlink.MAV_CMD_NAV_TAKEOFF:
        alt = None
        if not _unset(p7):
            alt = p7 - home_alt_m
            if not 0.1 <= alt <= 100.0:
                return mavlink.MAV_RESULT_DENIED, (
                    f"takeoff: param7 {p7:g} m AMSL is {alt:.2f} m above home "
                    f"({home_alt_m:g} m AMSL), outside [0.1, 100]"
                )
        yaw = None if _unset(p4) else math.radians(p4)
        return Takeoff(alt, yaw)
    if command == mavlink.MAV_CMD_NAV_LAND:
        return Land()
    if command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return ReturnToLaunch()
    if command == mavlink.MAV_CMD_NAV_LOITER_UNLIM:
        return SetMode(Mode.LOITER)
    if command == mavlink.MAV_CMD_DO_SET_MODE:
        if _unset(p1) or not int(p1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return mavlink.MAV_RESULT_DENIED, "set mode: only PX4 custom modes (param1 with CUSTOM_MODE_ENABLED)"
        main = 0 if _unset(p2) else int(p2)
        sub = 0 if _unset(p3) else int(p3)
        mode = mode_from_custom(main, sub)
        if mode is None:
            return mavlink.MAV_RESULT_DENIED, f"set mode: PX4 mode main {main} sub {sub} is not supported"
        return SetMode(mode)
    if command == mavlink.MAV_CMD_MISSION_START:
        first = 0 if _unset(p1) else int(p1)
        if first < 0:
            return mavlink.MAV_RESULT_DENIED, f"mission start: first item {first} < 0"
        return StartMission(first)
    if command == MAV_CMD_TOOL_TARGET:
        if p1 not in (0.0, 1.0):
            return mavlink.MAV_RESULT_DENIED, f"tool target: param1 frame must be 0 (FRD) or 1 (NED), got {p1!r}"
        if any(_unset(v) for v in (p5, p6, p7)):
            return mavlink.MAV_RESULT_DENIED, "tool target: param5-7 must be finite"
        speed = None if _unset(p2) or p2 == 0.0 else p2
        return ToolTarget("frd" if p1 == 0.0 else "ned", (p5, p6, p7), speed)
    return mavlink.MAV_RESULT_UNSUPPORTED, f"command {command} not supported"
