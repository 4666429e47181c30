"""The ULog topics a flight writes: PX4's names and fields where PX4 has the quantity, our
own for the arm, the contact and the estimators.

Every topic is a :class:`Topic`: its name (the ULog format and subscription name, as PX4's
logger names a uORB topic), its fields (``(C type, name)``, ``uint64_t timestamp`` first)
and the group that sets its rate in :class:`~uam_fc.ulog.recorder.FlightUlog` (``fast``:
the attitude loop's quantities, ``slow``: the rest, ``event``: written when it changes,
``truth``: the plant's). Units and frames as PX4 logs them: SI, local frame NED about the
start point, body frame FRD, quaternions Hamilton ``[w, x, y, z]`` body to NED, timestamps
in microseconds. The PX4 topics carry a subset of PX4's fields (those this vehicle has);
a quantity the controller does not have this tick is NaN (PX4's convention for "not set").

The groundtruth topics are the plant's truth (SITL only), as PX4's simulators log theirs:
``vehicle_local_position_groundtruth`` and ``vehicle_attitude_groundtruth`` with the
fields of their estimated twins, and ``end_effector_groundtruth`` /
``contact_force_groundtruth`` beside our own topics.

``docs/logs.md`` lists every field with its unit.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Topic", "TOPICS", "TOPIC_BY_NAME", "NAV_STATE", "ARMING_STATE", "N_MOTOR_CHANNELS", "GUARD_STATE"]

N_MOTOR_CHANNELS = 12  # actuator_motors.control: PX4's 12 channels, unused ones NaN
# PX4's vehicle_status.nav_state for the commander's modes
NAV_STATE = {
    "position": 2,  # NAVIGATION_STATE_POSCTL
    "mission": 3,  # NAVIGATION_STATE_AUTO_MISSION
    "hold": 4,  # NAVIGATION_STATE_AUTO_LOITER
    "return": 5,  # NAVIGATION_STATE_AUTO_RTL
    "offboard": 14,  # NAVIGATION_STATE_OFFBOARD
    "takeoff": 17,  # NAVIGATION_STATE_AUTO_TAKEOFF
    "land": 18,  # NAVIGATION_STATE_AUTO_LAND
}
ARMING_STATE = {"disarmed": 1, "armed": 2}  # PX4's vehicle_status.arming_state
GUARD_STATE = {"disarmed": 0, "watching": 1, "tripped": 2}  # contact_guard.state


@dataclass(frozen=True)
class Topic:
    name: str
    fields: tuple
    group: str  # fast, slow, event, truth


def _f3(prefix: str, t: str = "float") -> tuple:
    return ((f"{t}[3]", prefix),)


_LOCAL_POSITION = (
    ("uint64_t", "timestamp"),
    ("uint64_t", "timestamp_sample"),
    ("float", "x"),  # m, NED from the start point
    ("float", "y"),
    ("float", "z"),
    ("float", "vx"),  # m/s, NED
    ("float", "vy"),
    ("float", "vz"),
    ("float", "ax"),  # m/s^2, NED
    ("float", "ay"),
    ("float", "az"),
    ("float", "heading"),  # rad, yaw of the body x axis from north
    ("bool", "xy_valid"),
    ("bool", "z_valid"),
    ("bool", "v_xy_valid"),
    ("bool", "v_z_valid"),
    ("bool", "heading_good_for_control"),
    ("bool", "dead_reckoning"),
)
_ATTITUDE = (("uint64_t", "timestamp"), ("uint64_t", "timestamp_sample"), ("float[4]", "q"))
_ANGULAR_VELOCITY = (
    ("uint64_t", "timestamp"),
    ("uint64_t", "timestamp_sample"),
    ("float[3]", "xyz"),  # rad/s, FRD
    ("float[3]", "xyz_derivative"),  # rad/s^2, FRD (NaN: not estimated)
)

TOPICS: tuple[Topic, ...] = (
    Topic("vehicle_local_position", _LOCAL_POSITION, "slow"),
    Topic(
        "vehicle_local_position_setpoint",
        (
            ("uint64_t", "timestamp"),
            ("float", "x"),
            ("float", "y"),
            ("float", "z"),
            ("float", "vx"),
            ("float", "vy"),
            ("float", "vz"),
            ("float[3]", "acceleration"),  # m/s^2, NED
            ("float[3]", "thrust"),  # normalized collective thrust vector, NED
            ("float", "yaw"),  # rad
            ("float", "yawspeed"),  # rad/s (NaN: not commanded)
        ),
        "slow",
    ),
    Topic("vehicle_attitude", _ATTITUDE, "fast"),
    Topic(
        "vehicle_attitude_setpoint",
        (
            ("uint64_t", "timestamp"),
            ("float", "yaw_sp_move_rate"),
            ("float[4]", "q_d"),
            ("float[3]", "thrust_body"),  # normalized, FRD: (0, 0, -collective / max)
        ),
        "fast",
    ),
    Topic("vehicle_angular_velocity", _ANGULAR_VELOCITY, "fast"),
    Topic(
        "vehicle_rates_setpoint",
        (
            ("uint64_t", "timestamp"),
            ("float", "roll"),  # rad/s, FRD: the rate the attitude law steers toward
            ("float", "pitch"),
            ("float", "yaw"),
            ("float[3]", "thrust_body"),
        ),
        "fast",
    ),
    Topic(
        "actuator_motors",
        (
            ("uint64_t", "timestamp"),
            ("uint64_t", "timestamp_sample"),
            ("uint16_t", "reversible_flags"),
            (f"float[{N_MOTOR_CHANNELS}]", "control"),  # 0..1 per rotor, unused channels NaN
        ),
        "fast",
    ),
    Topic(
        "vehicle_status",
        (
            ("uint64_t", "timestamp"),
            ("uint64_t", "nav_state_timestamp"),
            ("uint8_t", "nav_state"),
            ("uint8_t", "arming_state"),
            ("uint8_t", "vehicle_type"),  # 1: rotary wing (PX4's VEHICLE_TYPE_ROTARY_WING)
            ("bool", "failsafe"),
        ),
        "event",
    ),
    Topic(
        "sensor_combined",
        (
            ("uint64_t", "timestamp"),
            ("float[3]", "gyro_rad"),  # rad/s, FRD
            ("uint32_t", "gyro_integral_dt"),  # us
            ("int32_t", "accelerometer_timestamp_relative"),  # us
            ("float[3]", "accelerometer_m_s2"),  # specific force, FRD (hover: z = -g)
            ("uint32_t", "accelerometer_integral_dt"),
        ),
        "fast",
    ),
    Topic(
        "arm_joint_state",
        (("uint64_t", "timestamp"), ("uint64_t", "timestamp_sample"))
        + _f3("q")  # rad
        + _f3("qdot")  # rad/s
        + _f3("f_tip_frd"),  # N, the wrist sensor's force reading, FRD
        "slow",
    ),
    Topic(
        "arm_joint_setpoint",
        (("uint64_t", "timestamp"),) + _f3("q_sp") + _f3("qdot_sp"),
        "slow",
    ),
    Topic(
        "end_effector",
        (("uint64_t", "timestamp"),)
        + _f3("estimate_ned")  # m, the tool point from the filtered pose and the joints
        + _f3("reference_ned")  # m (NaN: no tool target)
        + (("bool", "tracking"),),
        "slow",
    ),
    Topic(
        "contact_force",
        (
            ("uint64_t", "timestamp"),
            ("float", "setpoint_n"),  # N, the commanded normal force (0: none)
            ("float", "measured_n"),  # N, filtered (without a wrist sensor: estimated)
            ("bool", "in_contact"),
            ("bool", "pressing"),
        ),
        "slow",
    ),
    Topic(
        "disturbance_estimate",
        (("uint64_t", "timestamp"),)
        + _f3("tau_kf_frd")  # N m, the Kalman filter's torque
        + _f3("f_ii_ned")  # N, the I&I force estimate
        + _f3("tau_ff_frd")  # N m, the arm model's feedforward torque
        + _f3("f_ff_ned"),  # N, the arm model's feedforward force
        "slow",
    ),
    Topic(
        "contact_guard",
        (
            ("uint64_t", "timestamp"),
            ("float", "limit_n"),  # N, the force bound of the step (NaN: disarmed)
            ("float", "gain_scale"),  # the admittance gains' scale
            ("uint8_t", "state"),  # GUARD_STATE
            ("uint8_t", "reason"),  # the trip reason code (0: none)
        ),
        "slow",
    ),
    Topic("vehicle_local_position_groundtruth", _LOCAL_POSITION, "truth"),
    Topic("vehicle_attitude_groundtruth", _ATTITUDE, "truth"),
    Topic("vehicle_angular_velocity_groundtruth", _ANGULAR_VELOCITY, "truth"),
    Topic("end_effector_groundtruth", (("uint64_t", "timestamp"),) + _f3("position_ned"), "truth"),
    Topic(
        "contact_force_groundtruth",
        (("uint64_t", "timestamp"), ("float", "normal_n"), ("bool", "in_contact")),
        "truth",
    ),
)
TOPIC_BY_NAME = {t.name: t for t in TOPICS}
