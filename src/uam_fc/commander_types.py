"""What the commander is told and what it answers: its modes and states, the navigation
input, the requests a ground station (or the failsafe) makes, the replies and the events.

Protocol-neutral: the MAVLink mapping (``MAV_CMD`` numbers, PX4 ``custom_mode``) is in
:mod:`uam_fc.gcs`; the behaviour is in :mod:`uam_fc.commander`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

__all__ = [
    "Mode",
    "LandedState",
    "Result",
    "NavInput",
    "ArmRequest",
    "Disarm",
    "Takeoff",
    "Land",
    "Descend",
    "ReturnToLaunch",
    "SetMode",
    "StartMission",
    "ToolTarget",
    "OffboardSetpoint",
    "Reply",
    "CommanderEvent",
]


class Mode(Enum):
    POSCTL = "position"
    LOITER = "hold"
    TAKEOFF = "takeoff"
    LAND = "land"
    RTL = "return"
    MISSION = "mission"
    OFFBOARD = "offboard"


class LandedState(Enum):
    ON_GROUND = "on_ground"
    TAKEOFF = "takeoff"
    IN_AIR = "in_air"
    LANDING = "landing"


class Result(Enum):
    ACCEPTED = "accepted"
    DENIED = "denied"  # refused in this state (pre-arm check, wrong mode)
    FAILED = "failed"  # invalid arguments
    TEMPORARILY_REJECTED = "temporarily_rejected"


@dataclass(frozen=True, slots=True)
class NavInput:
    """What the commander knows of the vehicle: the navigation estimate (``p_ned``,
    ``v_ned`` m, m/s; ``yaw`` rad), whether it is valid, fresh odometry, arm link up, the
    contact detector, the tool point relative to the CoM (FRD, m), an active failsafe."""

    p_ned: tuple
    v_ned: tuple
    yaw: float
    valid: bool = True
    odometry_ok: bool = True
    arm_ok: bool = True
    in_contact: bool = False
    tool_frd: tuple = (0.0, 0.0, 0.0)
    failsafe: bool = False
    path_rate: float = 1.0  # FlightController.path_rate: a pressed path slows when the yaw runs out
    guard_abort: tuple | None = None  # the contact guard's (step, reason) once it tripped


# -- requests -----------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class ArmRequest:
    """Arm the motors (``force``: skip the pre-arm checks). Named a request, unlike its
    siblings, so it cannot be read as the manipulator :class:`uam_fc.model.arm.Arm`."""

    force: bool = False


@dataclass(frozen=True, slots=True)
class Disarm:
    force: bool = False


@dataclass(frozen=True, slots=True)
class Takeoff:
    """``altitude`` m above home (None: ``takeoff_alt``); ``yaw`` rad (None: keep)."""

    altitude: float | None = None
    yaw: float | None = None


@dataclass(frozen=True, slots=True)
class Land:
    pass


@dataclass(frozen=True, slots=True)
class Descend:
    """Land without position control (a failsafe action): see the module docstring."""


@dataclass(frozen=True, slots=True)
class ReturnToLaunch:
    pass


@dataclass(frozen=True, slots=True)
class SetMode:
    mode: Mode


@dataclass(frozen=True, slots=True)
class StartMission:
    first_step: int = 0


@dataclass(frozen=True, slots=True)
class ToolTarget:
    """Move the tool point to ``p`` (m): ``frame`` ``"frd"`` (relative to the CoM, moves
    with the vehicle) or ``"ned"`` (world-fixed); at ``speed`` m/s (None: ``arm_speed``)."""

    frame: str
    p: tuple
    speed: float | None = None


@dataclass(frozen=True, slots=True)
class OffboardSetpoint:
    """An external setpoint: ``p_ned`` and/or ``v_ned`` (None: not given), ``yaw`` rad or
    None (keep), ``yaw_rate`` rad/s or None; ``a_ned`` feedforward or None."""

    p_ned: tuple | None = None
    v_ned: tuple | None = None
    a_ned: tuple | None = None
    yaw: float | None = None
    yaw_rate: float | None = None


@dataclass(frozen=True, slots=True)
class Reply:
    result: Result
    text: str = ""


@dataclass(frozen=True, slots=True)
class CommanderEvent:
    """``kind``: ``"statustext"`` (``text``, ``severity`` as MAV_SEVERITY names:
    ``"info"``, ``"warning"``, ``"critical"``), ``"item_reached"`` (``seq``), ``"mode"``,
    ``"armed"``, ``"disarmed"``, ``"landed"``, ``"mission_done"``."""

    t_s: float
    kind: str
    text: str = ""
    severity: str = "info"
    seq: int = -1
