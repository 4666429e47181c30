"""PX4's MAVLink conventions the ground stations rely on: ``custom_mode`` and its modes.

PX4 packs its mode into HEARTBEAT ``custom_mode`` as ``main_mode << 16 | sub_mode << 24``
(``px4_custom_mode.h``); QGroundControl and MAVSDK decode it when the heartbeat says
``MAV_AUTOPILOT_PX4`` with ``MAV_MODE_FLAG_CUSTOM_MODE_ENABLED``.
"""

from __future__ import annotations

from ..commander_types import Mode

__all__ = ["MAIN", "AUTO", "custom_mode", "mode_from_custom", "MODE_NAMES", "FORCE_MAGIC"]

# PX4_CUSTOM_MAIN_MODE_*
MAIN = {"MANUAL": 1, "ALTCTL": 2, "POSCTL": 3, "AUTO": 4, "ACRO": 5, "OFFBOARD": 6, "STABILIZED": 7}
# PX4_CUSTOM_SUB_MODE_AUTO_*
AUTO = {"READY": 1, "TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5, "LAND": 6}

_ENCODE = {
    Mode.POSCTL: (MAIN["POSCTL"], 0),
    Mode.LOITER: (MAIN["AUTO"], AUTO["LOITER"]),
    Mode.TAKEOFF: (MAIN["AUTO"], AUTO["TAKEOFF"]),
    Mode.MISSION: (MAIN["AUTO"], AUTO["MISSION"]),
    Mode.RTL: (MAIN["AUTO"], AUTO["RTL"]),
    Mode.LAND: (MAIN["AUTO"], AUTO["LAND"]),
    Mode.OFFBOARD: (MAIN["OFFBOARD"], 0),
}
_DECODE = {v: k for k, v in _ENCODE.items()}

MODE_NAMES = {
    m: n
    for m, n in zip(
        Mode, ("POSCTL", "AUTO_LOITER", "AUTO_TAKEOFF", "AUTO_LAND", "AUTO_RTL", "AUTO_MISSION", "OFFBOARD")
    )
}

# param2 of MAV_CMD_COMPONENT_ARM_DISARM that forces arming/disarming (PX4, MAVLink spec)
FORCE_MAGIC = 21196


def custom_mode(mode: Mode) -> int:
    main, sub = _ENCODE[mode]
    return (main << 16) | (sub << 24)


def mode_from_custom(main: int, sub: int) -> Mode | None:
    """Our mode for PX4's (main, sub), or None if we do not have it. A POSCTL or OFFBOARD
    with any sub mode is that mode; AUTO needs a known sub mode."""
    main, sub = int(main), int(sub)
    if main in (MAIN["POSCTL"], MAIN["OFFBOARD"]):
        return _DECODE[(main, 0)]
    return _DECODE.get((main, sub))
