"""The values and message tables the ground-station fuzzer (:mod:`uam_fc.gcs.fuzz`) draws from:
hostile floats, the integer ranges of the wire types, the commands and streams the link
handles, absurd stream intervals, and every message class of pymavlink's ``common`` dialect
with its fields in constructor order.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

__all__ = ["HOSTILE_FLOATS"]

_FLT_MAX = 3.4028234663852886e38
# SET_POSITION_TARGET_LOCAL_NED type masks a ground station sends: position only, velocity only.
_TM = mavlink
_TYPEMASK_POSITION_ONLY = (
    _TM.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | _TM.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | _TM.POSITION_TARGET_TYPEMASK_VZ_IGNORE
    | _TM.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | _TM.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | _TM.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | _TM.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    | _TM.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)
_TYPEMASK_VELOCITY_ONLY = (
    _TM.POSITION_TARGET_TYPEMASK_X_IGNORE
    | _TM.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | _TM.POSITION_TARGET_TYPEMASK_Z_IGNORE
    | _TM.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | _TM.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | _TM.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | _TM.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    | _TM.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)
HOSTILE_FLOATS = (
    math.nan,
    -math.nan,
    math.inf,
    -math.inf,
    _FLT_MAX,
    -_FLT_MAX,
    1e9,
    -1e9,
    1e30,
    -1e30,
    1.4e-45,
    -1.4e-45,
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.5,
    65535.0,
    2.0**31,
    -(2.0**31),
)
_INT_RANGE = {
    "int8_t": (-(1 << 7), (1 << 7) - 1),
    "uint8_t": (0, (1 << 8) - 1),
    "char": (0, 255),
    "int16_t": (-(1 << 15), (1 << 15) - 1),
    "uint16_t": (0, (1 << 16) - 1),
    "int32_t": (-(1 << 31), (1 << 31) - 1),
    "uint32_t": (0, (1 << 32) - 1),
    "int64_t": (-(1 << 63), (1 << 63) - 1),
    "uint64_t": (0, (1 << 64) - 1),
}
_CMD = mavlink
_LINK_HANDLED_COMMANDS = (
    _CMD.MAV_CMD_COMPONENT_ARM_DISARM,
    _CMD.MAV_CMD_NAV_TAKEOFF,
    _CMD.MAV_CMD_NAV_LAND,
    _CMD.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    _CMD.MAV_CMD_NAV_LOITER_UNLIM,
    _CMD.MAV_CMD_DO_SET_MODE,
    _CMD.MAV_CMD_MISSION_START,
    _CMD.MAV_CMD_USER_1,
    _CMD.MAV_CMD_SET_MESSAGE_INTERVAL,
    _CMD.MAV_CMD_GET_MESSAGE_INTERVAL,
    _CMD.MAV_CMD_REQUEST_MESSAGE,
    _CMD.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
    _CMD.MAV_CMD_PREFLIGHT_STORAGE,
)
_INTERVAL_CMDS = (_CMD.MAV_CMD_SET_MESSAGE_INTERVAL, _CMD.MAV_CMD_GET_MESSAGE_INTERVAL)
_STREAMED_IDS = (
    mavlink.MAVLINK_MSG_ID_HEARTBEAT,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    mavlink.MAVLINK_MSG_ID_ATTITUDE,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS,
    mavlink.MAVLINK_MSG_ID_VFR_HUD,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT,
    mavlink.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT,
)
_ABSURD_INTERVALS_US = (
    math.nan,
    math.inf,
    -math.inf,
    -2.0,
    -1.0,
    -1e9,
    0.0,
    1e-30,
    1.0,
    0.5,
    1e12,
    _FLT_MAX,
    -_FLT_MAX,
    2.0**31,
)
_PROTOCOL_VERSION_ID = 300  # PROTOCOL_VERSION: not in pymavlink 2.4.50's common dialect
_TAKEOFF_FAR_AMSL_M = 1e7  # above any home altitude (<= 9000 m) + 100 m: always refused


def _fields(cls) -> tuple:
    """``(name, wire type, array length)`` in constructor order (``fieldnames``);
    pymavlink keeps ``array_lengths`` in wire order (``ordered_fieldnames``)."""
    wire = {n: cls.array_lengths[i] for i, n in enumerate(cls.ordered_fieldnames)}
    return tuple((n, t, wire[n]) for n, t in zip(cls.fieldnames, cls.fieldtypes))


_CLASSES = tuple(sorted(mavlink.mavlink_map.values(), key=lambda c: c.id))
_FIELDS = {c: _fields(c) for c in _CLASSES}
