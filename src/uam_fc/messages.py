"""Typed messages that cross the boundary between the flight controller and the world.

Frozen, slotted dataclasses; every one carries the timestamp ``t_s`` (seconds, on the
monotonic or simulated clock that produced it) of the sample it holds. SI units, world
NED, body FRD, quaternions Hamilton ``[w, x, y, z]`` body-to-NED. The HAL converts wire
formats into these; nothing past the HAL sees anything else.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "ContactTask",
    "VehicleState",
    "ImuSample",
    "ArmState",
    "ActuatorCommand",
    "ArmCommand",
    "PositionSetpoint",
    "EndEffectorSetpoint",
    "ContactSetpoint",
]


def _vec(n: int):
    return field(default_factory=lambda: np.zeros(n))


@dataclass(frozen=True, slots=True)
class VehicleState:
    """Pose and twist of the vehicle CoM (the quadrotor without the arm), e.g. odometry."""

    t_s: float
    p_ned: np.ndarray  # m
    v_ned: np.ndarray  # m/s
    q_wxyz: np.ndarray  # body FRD -> NED
    omega_frd: np.ndarray  # rad/s


@dataclass(frozen=True, slots=True)
class ImuSample:
    """Gyro and accelerometer at the vehicle CoM, body frame."""

    t_s: float
    omega_frd: np.ndarray  # rad/s
    specific_force_frd: np.ndarray  # m/s^2, (0, 0, -9.81) hovering level


@dataclass(frozen=True, slots=True)
class ArmState:
    """Measured joint angles and rates, and the wrist force/torque sensor reading.

    ``f_tip_frd`` (N, body FRD): the wrist sensor's force reading rotated into FRD - the force
    the tool exerts on the wrist, which with a massless tool is the environment's force on
    the tool. ``tau_ft_frd`` (N m, FRD, about the sensor origin): its torque channels, or
    ``None`` for a force-only sensor.
    """

    t_s: float
    q: np.ndarray  # rad
    qdot: np.ndarray  # rad/s
    f_tip_frd: np.ndarray = _vec(3)  # N, wrist force reading, FRD
    tau_ft_frd: np.ndarray | None = None  # N m, wrist torque reading, FRD, or None


@dataclass(frozen=True, slots=True)
class ActuatorCommand:
    """Normalized motor commands in [0, 1] (PX4 motor order) and the armed flag."""

    t_s: float
    motors: np.ndarray
    armed: bool = True


@dataclass(frozen=True, slots=True)
class ArmCommand:
    """Joint position setpoints for the arm servos, with a feedforward rate."""

    t_s: float
    q_sp: np.ndarray  # rad
    qdot_sp: np.ndarray = _vec(3)  # rad/s


@dataclass(frozen=True, slots=True)
class PositionSetpoint:
    """Vehicle CoM reference: position, velocity, acceleration (NED) and yaw (rad)."""

    p_ned: np.ndarray
    v_ned: np.ndarray = _vec(3)
    a_ned: np.ndarray = _vec(3)
    yaw: float = 0.0


@dataclass(frozen=True, slots=True)
class EndEffectorSetpoint:
    """Tool-point reference in NED: position (m) and velocity (m/s)."""

    p_ned: np.ndarray
    v_ned: np.ndarray = _vec(3)


@dataclass(frozen=True, slots=True)
class ContactSetpoint:
    """Press on a plane: unit ``normal_ned`` pointing out of the surface (towards the
    tool), and the normal force (N, >= 0) the tool should apply into the surface."""

    normal_ned: np.ndarray
    force_n: float


@dataclass(frozen=True, slots=True)
class ContactTask:
    """The contact step the controller's guard watches: the mission's step ``step`` (an
    index that changes from one contact step to the next) commanding ``force_n`` (N), for
    the whole step from its approach on."""

    step: int
    force_n: float
