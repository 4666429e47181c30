"""SET_POSITION_TARGET_LOCAL_NED to an offboard setpoint, with the bounds a setpoint must keep.

Pure. :func:`decode_offboard` reads the type mask (PX4's ``POSITION_TARGET_TYPEMASK``:
a set bit means the field is ignored) and answers the
:class:`~uam_fc.commander.OffboardSetpoint` or None when the setpoint must be refused:
another frame than MAV_FRAME_LOCAL_NED, neither a position nor a velocity, a non-finite
field, a position beyond :data:`MAX_POSITION_M` or a velocity beyond :data:`MAX_SPEED_M_S`
(per axis). The link counts, stamps and hands on what it answers.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from ..commander_types import OffboardSetpoint

__all__ = ["decode_offboard", "MAX_POSITION_M", "MAX_SPEED_M_S"]

MAX_POSITION_M = 1e4  # |x|, |y|, |z| of a position setpoint, NED from the origin
MAX_SPEED_M_S = 20.0  # |vx|, |vy|, |vz| of a velocity setpoint

_POSITION_IGNORE = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
)
_VELOCITY_IGNORE = (
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE
)
# with FORCE_SET, afx..afz are a force, which the commander does not take: ignored like no acceleration
_ACCELERATION_IGNORE = (
    mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_FORCE_SET
)
_YAW_IGNORE = mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
_YAW_RATE_IGNORE = mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE


def decode_offboard(m) -> OffboardSetpoint | None:
    """``m``: a SET_POSITION_TARGET_LOCAL_NED message (m, m/s, m/s^2, rad, rad/s, NED).
    The setpoint, or None if it is refused (see the module docstring)."""
    if m.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
        return None
    tm = int(m.type_mask)
    pos = None if tm & _POSITION_IGNORE else (m.x, m.y, m.z)
    vel = None if tm & _VELOCITY_IGNORE else (m.vx, m.vy, m.vz)
    acc = None if tm & _ACCELERATION_IGNORE else (m.afx, m.afy, m.afz)
    yaw = None if tm & _YAW_IGNORE else m.yaw
    yaw_rate = None if tm & _YAW_RATE_IGNORE else m.yaw_rate
    vals = [v for v in (*(pos or ()), *(vel or ()), *(acc or ()), yaw, yaw_rate) if v is not None]
    if (
        (pos is None and vel is None)
        or not all(math.isfinite(v) for v in vals)
        or (pos is not None and max(abs(v) for v in pos) > MAX_POSITION_M)
        or (vel is not None and max(abs(v) for v in vel) > MAX_SPEED_M_S)
    ):
        return None
    return OffboardSetpoint(pos, vel, acc, yaw, yaw_rate)
