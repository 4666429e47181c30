"""What the onboard loop tells the ground-station link, and the MAVLink messages made of it.

:class:`Snapshot` is an immutable picture of the vehicle the control loop publishes (a
reference swap, nothing else on the control path); :func:`build` turns it into the
telemetry messages (pymavlink objects), in the ground-station thread. The arm is streamed
as ``NAMED_VALUE_FLOAT`` (names in :data:`ARM_VALUES`), as PX4 streams debug values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from ..commander_types import LandedState, Mode
from ..geometry import quat_to_euler
from .geo import GeoHome, global_from_ned
from .px4 import custom_mode

__all__ = ["Snapshot", "DEFAULT_RATES_HZ", "ARM_VALUES", "build", "heartbeat", "STREAMED"]

# Default stream rates (Hz), close to PX4's "normal" GCS link profile.
DEFAULT_RATES_HZ = {
    "HEARTBEAT": 1.0,
    "SYS_STATUS": 1.0,
    "EXTENDED_SYS_STATE": 1.0,
    "ATTITUDE": 20.0,
    "ATTITUDE_QUATERNION": 10.0,
    "LOCAL_POSITION_NED": 10.0,
    "GLOBAL_POSITION_INT": 5.0,
    "HOME_POSITION": 0.5,
    "BATTERY_STATUS": 0.5,
    "VFR_HUD": 4.0,
    "MISSION_CURRENT": 1.0,
    "NAMED_VALUE_FLOAT": 5.0,
}
STREAMED = tuple(DEFAULT_RATES_HZ)

# NAMED_VALUE_FLOAT names (<= 10 characters) of the arm values, in send order.
# YAW_HR: the mixer's yaw headroom (1 - asked / available; <= 0 saturated); GUARD: the
# contact guard's trip reason (uam_fc.control.contact_guard.REASONS; 0 none).
ARM_VALUES = ("ARM_Q1", "ARM_Q2", "ARM_Q3", "EE_N", "EE_E", "EE_D", "F_CONTACT", "YAW_HR", "GUARD")

# The position source (motion capture odometry) stands for GPS and, for the heading, the
# magnetometer: ground stations check those bits.
_SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_AHRS
    | mavlink.MAV_SYS_STATUS_PREARM_CHECK
    | mavlink.MAV_SYS_STATUS_GEOFENCE
)  # no fence: never breached
_CONTROL = (
    mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
)
_LANDED = {
    LandedState.ON_GROUND: mavlink.MAV_LANDED_STATE_ON_GROUND,
    LandedState.TAKEOFF: mavlink.MAV_LANDED_STATE_TAKEOFF,
    LandedState.IN_AIR: mavlink.MAV_LANDED_STATE_IN_AIR,
    LandedState.LANDING: mavlink.MAV_LANDED_STATE_LANDING,
}


@dataclass(frozen=True, slots=True)
class Snapshot:
    """The vehicle as the control loop last saw it. Controller time ``t_s`` (s since the
    process started: ``time_boot_ms``); navigation estimate ``p_ned``/``v_ned`` (m, m/s),
    ``q_wxyz``, ``omega_frd`` (rad/s); ``home_ned`` (where it armed) or None; the tool:
    joint angles ``q_arm`` (rad), ``ee_est_ned`` (m), normal ``contact_force_meas_n`` (N); health:
    ``imu_ok``, ``odometry_ok``, ``arm_ok``, ``nav_ok``, ``armable`` (pre-arm checks pass);
    ``thrust`` 0..1 of the maximum; ``load`` 0..1 (tick time / period); the mission:
    ``mission_seq``, ``mission_total``, ``mission_active``, ``mission_done``."""

    t_s: float
    armed: bool
    mode: Mode
    landed_state: LandedState
    p_ned: tuple
    v_ned: tuple
    q_wxyz: tuple
    omega_frd: tuple
    home_ned: tuple | None
    q_arm: tuple = (0.0, 0.0, 0.0)
    ee_est_ned: tuple = (0.0, 0.0, 0.0)
    contact_force_meas_n: float = 0.0
    imu_ok: bool = True
    odometry_ok: bool = True
    arm_ok: bool = True
    nav_ok: bool = True
    armable: bool = True
    failsafe: bool = False
    thrust: float = 0.0
    load: float = 0.0
    mission_seq: int = 0
    mission_total: int = 0
    mission_active: bool = False
    mission_done: bool = False
    yaw_headroom: float = 1.0
    guard_reason: int = 0


def heartbeat(snap: Snapshot | None) -> mavlink.MAVLink_heartbeat_message:
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if snap is None:
        return mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_QUADROTOR,
            mavlink.MAV_AUTOPILOT_PX4,
            base,
            custom_mode(Mode.LOITER),
            mavlink.MAV_STATE_BOOT,
            3,
        )
    base |= mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    if snap.mode in (Mode.MISSION, Mode.TAKEOFF, Mode.LAND, Mode.RTL, Mode.LOITER):
        base |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    if snap.armed:
        base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    if snap.failsafe:
        state = mavlink.MAV_STATE_CRITICAL
    elif snap.armed:
        state = mavlink.MAV_STATE_ACTIVE
    else:
        state = mavlink.MAV_STATE_STANDBY
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base, custom_mode(snap.mode), state, 3
    )


def _rpy(q) -> list[float]:
    return quat_to_euler(q).tolist()


def _heading_deg(q) -> float:
    """Yaw of ``q`` in degrees, [0, 360)."""
    return math.degrees(_rpy(q)[2]) % 360.0


def _ms(t: float) -> int:
    return int(t * 1000.0) & 0xFFFFFFFF


def build(name: str, snap: Snapshot, home: GeoHome) -> list:
    """The messages of stream ``name`` for ``snap`` (a list: some streams are several)."""
    ms = _ms(snap.t_s)
    if name == "HEARTBEAT":
        return [heartbeat(snap)]
    if name == "ATTITUDE":
        r, p, y = _rpy(snap.q_wxyz)
        w = snap.omega_frd
        return [mavlink.MAVLink_attitude_message(ms, r, p, y, w[0], w[1], w[2])]
    if name == "ATTITUDE_QUATERNION":
        q, w = snap.q_wxyz, snap.omega_frd
        return [mavlink.MAVLink_attitude_quaternion_message(ms, q[0], q[1], q[2], q[3], w[0], w[1], w[2], [0.0] * 4)]
    if name == "LOCAL_POSITION_NED":
        p, v = snap.p_ned, snap.v_ned
        return [mavlink.MAVLink_local_position_ned_message(ms, p[0], p[1], p[2], v[0], v[1], v[2])]
    if name == "GLOBAL_POSITION_INT":
        p, v = snap.p_ned, snap.v_ned
        lat, lon, alt = global_from_ned(home, p[0], p[1], p[2])
        home_z = snap.home_ned[2] if snap.home_ned is not None else 0.0
        hdg = int(round(_heading_deg(snap.q_wxyz) * 100.0)) % 36000
        return [
            mavlink.MAVLink_global_position_int_message(
                ms,
                int(round(lat * 1e7)),
                int(round(lon * 1e7)),
                int(round(alt * 1000.0)),
                int(round((home_z - p[2]) * 1000.0)),
                _cms(v[0]),
                _cms(v[1]),
                _cms(v[2]),
                hdg,
            )
        ]
    if name == "HOME_POSITION":
        if snap.home_ned is None:
            return []
        h = snap.home_ned
        lat, lon, alt = global_from_ned(home, h[0], h[1], h[2])
        return [
            mavlink.MAVLink_home_position_message(
                int(round(lat * 1e7)),
                int(round(lon * 1e7)),
                int(round(alt * 1000.0)),
                h[0],
                h[1],
                h[2],
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                0.0,
                0.0,
                int(snap.t_s * 1e6),
            )
        ]
    if name == "SYS_STATUS":
        health = _SENSORS
        if not snap.imu_ok:
            health &= ~(mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL)
        if not (snap.odometry_ok and snap.nav_ok):
            health &= ~(
                mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_AHRS
            )
        enabled = _SENSORS & ~_CONTROL | (_CONTROL if snap.armed else 0)
        if not snap.armable:
            enabled &= ~mavlink.MAV_SYS_STATUS_PREARM_CHECK
            health &= ~mavlink.MAV_SYS_STATUS_PREARM_CHECK
        return [
            mavlink.MAVLink_sys_status_message(
                _SENSORS,
                enabled,
                health,
                int(min(max(snap.load, 0.0), 1.0) * 1000),
                16800,
                -1,
                -1,
                0,
                0,
                0,
                0,
                0,
                0,
                0,
                0,
                0,
            )
        ]
    if name == "EXTENDED_SYS_STATE":
        return [
            mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, _LANDED[snap.landed_state])
        ]
    if name == "BATTERY_STATUS":
        # Not simulated: a full 4S pack, so battery checks in ground stations pass.
        return [
            mavlink.MAVLink_battery_status_message(
                0,
                mavlink.MAV_BATTERY_FUNCTION_ALL,
                mavlink.MAV_BATTERY_TYPE_LIPO,
                2500,
                [4200, 4200, 4200, 4200] + [65535] * 6,
                -1,
                -1,
                -1,
                100,
                0,
                mavlink.MAV_BATTERY_CHARGE_STATE_OK,
                [0, 0, 0, 0],
                0,
                0,
            )
        ]
    if name == "VFR_HUD":
        p, v = snap.p_ned, snap.v_ned
        _, lon, alt = global_from_ned(home, p[0], p[1], p[2])
        heading = int(round(_heading_deg(snap.q_wxyz))) % 360
        return [
            mavlink.MAVLink_vfr_hud_message(
                0.0, math.hypot(v[0], v[1]), heading, int(round(100.0 * min(max(snap.thrust, 0.0), 1.0))), alt, -v[2]
            )
        ]
    if name == "MISSION_CURRENT":
        if snap.mission_total == 0:
            state = mavlink.MISSION_STATE_NO_MISSION
        elif snap.mission_done:
            state = mavlink.MISSION_STATE_COMPLETE
        elif snap.mission_active:
            state = mavlink.MISSION_STATE_ACTIVE
        else:
            state = mavlink.MISSION_STATE_NOT_STARTED
        return [
            mavlink.MAVLink_mission_current_message(
                snap.mission_seq, snap.mission_total, state, 1 if snap.mode is Mode.MISSION else 0
            )
        ]
    if name == "NAMED_VALUE_FLOAT":
        vals = (*snap.q_arm, *snap.ee_est_ned, snap.contact_force_meas_n, snap.yaw_headroom, snap.guard_reason)
        return [mavlink.MAVLink_named_value_float_message(ms, n.encode(), float(v)) for n, v in zip(ARM_VALUES, vals)]
    raise KeyError(name)


def _cms(v: float) -> int:
    return max(-32768, min(32767, int(round(v * 100.0))))
