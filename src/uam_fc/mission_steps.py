"""The steps of a mission plan and the plan itself: what the flight controller is told.

Frozen dataclasses, one per step type (``takeoff``, ``goto``, ``hold``, ``arm_move``,
``ee_path``, ``land``), built by the reader (:mod:`uam_fc.mission_reader`) or by the
ground-station link (:mod:`uam_fc.gcs.mission_convert`) and flown by
:class:`uam_fc.trajectory.MissionSequencer`. :data:`DEFAULTS` holds the defaults of the
optional keys, shared by the dataclasses and the reader. SI units, world NED, body FRD.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from .mission_geometry import Plane, Segment

__all__ = [
    "TakeoffStep",
    "GotoStep",
    "HoldStep",
    "ArmMoveStep",
    "EePathStep",
    "LandStep",
    "Step",
    "STEP_TYPES",
    "TrackingErrorLimit",
    "MissionPlan",
    "MissionFile",
    "DEFAULTS",
    "ON_ABORT",
    "ON_TIMEOUT",
]

# Defaults of optional keys (also listed in config/missions/README.md).
DEFAULTS = {
    "takeoff.speed": 0.5,  # m/s, peak vertical speed of the min-jerk profile
    "goto.speed": 0.5,  # m/s, peak speed
    "land.speed": 0.3,  # m/s, peak speed
    "vehicle.accel": 1.0,  # m/s^2, peak acceleration of takeoff/goto/land profiles
    "goto.yaw_rate": 0.5,  # rad/s, peak yaw rate
    "tracking_error_limit.position": 0.15,  # m, vehicle position error while flying
    "tracking_error_limit.ee": 0.03,  # m, tool error against a world-fixed reference outside pressing
    "settle.timeout": 10.0,  # s, wait for `tolerance` at most this long
    "settle.on_timeout": "fail",  # a tolerance wait or ee_path settle that times out fails the run, or "continue"
    "arm_move.speed": 0.1,  # m/s, peak tool speed
    "arm_move.accel": 0.5,  # m/s^2, peak tool acceleration
    "ee_path.approach_speed": 0.02,  # m/s
    "ee_path.standoff": 0.03,  # m above the commanded plane where the approach starts
    "ee_path.search_depth": 0.05,  # m below the commanded plane where the approach gives up
    "ee_path.accel": 0.25,  # m/s^2, peak tangential acceleration of path/approach ramps
    "ee_path.force_ramp": 1.0,  # s, force 0 -> force after contact (and back before lifting)
    "ee_path.settle": 0.5,  # s, pressing still before the path starts
    "ee_path.transfer_speed": 0.1,  # m/s, peak tool speed to the pre-contact point and retract
    "ee_path.release_tolerance": 0.01,  # m, vehicle within this of its reference before the tool leaves
    "ee_path.release_timeout": 3.0,  # s, wait for release_tolerance at most this long
    "ee_path.on_abort": "continue",  # what the mission does after the contact guard aborts the path
    "ee_path.friction": 0.3,  # Coulomb friction the planner assumes for the yaw-authority check
    "ee_path.max_stiffness": 20000.0,  # N/m, the stiffest surface the touchdown speed is chosen for
}

ON_ABORT = ("continue", "hold", "land")  # ee_path.on_abort choices
ON_TIMEOUT = ("fail", "continue")  # on_timeout choices (takeoff, goto, land, ee_path)


@dataclass(frozen=True, slots=True)
class TakeoffStep:
    """Climb ``altitude`` (m, > 0) above the position the vehicle is at (NED z decreases by it),
    keeping north, east and yaw. Min-jerk profile: ``duration`` (s) if given, else from the peak
    ``speed`` (m/s) and peak ``accel`` (m/s^2). ``tolerance`` (m) or None, ``timeout``,
    ``on_timeout``: see GotoStep."""

    type: ClassVar[str] = "takeoff"
    altitude: float
    speed: float | None
    duration: float | None
    accel: float
    tolerance: float | None
    timeout: float
    on_timeout: str = DEFAULTS["settle.on_timeout"]


@dataclass(frozen=True, slots=True)
class GotoStep:
    """Fly the vehicle CoM to ``position_ned`` (m) and ``yaw`` (rad; None keeps the current one)
    along a straight min-jerk profile: ``duration`` (s) if given, else the longest of the
    durations that keep the peak speed <= ``speed`` (m/s), the peak acceleration <= ``accel``
    (m/s^2) and the peak yaw rate <= ``yaw_rate`` (rad/s).

    ``tolerance`` (m) None: the step ends when the profile ends (time-based, the default).
    Otherwise the final setpoint is held until the vehicle is within ``tolerance`` of it, for
    at most ``timeout`` s; then the mission continues with a warning and, unless
    ``on_timeout`` is ``continue`` (default ``fail``), a ``timeout`` failure
    (:class:`uam_fc.trajectory.SequencerFailure`): a target not reached is never silent."""

    type: ClassVar[str] = "goto"
    position_ned: np.ndarray
    yaw: float | None
    speed: float | None
    duration: float | None
    accel: float
    yaw_rate: float
    tolerance: float | None
    timeout: float
    on_timeout: str = DEFAULTS["settle.on_timeout"]


@dataclass(frozen=True, slots=True)
class HoldStep:
    """Hold every reference (vehicle, arm, force) for ``duration`` s (>= 0)."""

    type: ClassVar[str] = "hold"
    duration: float


@dataclass(frozen=True, slots=True)
class ArmMoveStep:
    """Move the tool point to ``target_frd`` (m, FRD relative to the vehicle CoM: the target
    moves with the vehicle) or ``target_ned`` (m, absolute: the arm holds it in the world);
    exactly one is set. The vehicle holds its reference. Straight min-jerk profile in the
    target's frame: ``duration`` (s) if given, else from peak ``speed`` (m/s) and ``accel``."""

    type: ClassVar[str] = "arm_move"
    target_frd: np.ndarray | None
    target_ned: np.ndarray | None
    speed: float | None
    duration: float | None
    accel: float


@dataclass(frozen=True, slots=True)
class EePathStep:
    """Trace a chain of lines and arcs on ``plane`` with the end effector while pressing on it.

    Phases (see :mod:`uam_fc.trajectory`): transfer to ``standoff`` (m) above the start point,
    approach along -normal at ``approach_speed`` (m/s) until contact is reported (giving up
    ``search_depth`` m below the commanded plane), ramp the normal force to ``force`` (N, >= 0)
    over ``force_ramp`` s, press still for ``settle`` s, follow ``segments`` at ``speed`` (m/s,
    ramps with peak tangential acceleration ``accel`` m/s^2; the reference stops smoothly at
    each corner), ramp the force back to 0, retract by ``retract`` m (and at least to
    ``standoff`` above the commanded plane) along the normal. ``transfer_speed`` (m/s) is the
    peak tool speed of transfer and retract. Then the tool holds still at the retract point
    (phase ``settle``) until the vehicle is within ``release_tolerance`` (m) of its reference
    (at most ``release_timeout`` s, then a warning and, unless ``on_timeout`` is ``continue``,
    a ``timeout`` failure as for GotoStep): a vehicle that sank when the contact let
    go (an estimate that lags the release) would otherwise lower the tool, now body-fixed for
    the next step, back onto the surface. ``start_uv`` (2,) plane coordinates of the path
    start, or None: where the tool is when the step starts (projected onto the plane).
    ``posture_frd`` (3,) the tool position relative to the vehicle CoM (FRD) the vehicle keeps
    during the step (the vehicle reference is the tool reference minus it), or None: the arm
    target when the step starts. Segment coordinates are relative to the path start.

    ``yaw`` (rad) the vehicle heading during the step, or None: chosen by
    :func:`uam_fc.contact_plan.task_heading` (the normal force in the arm's plane); the
    transfer turns the vehicle to it. ``on_abort`` (``continue``, ``hold`` or ``land``): what
    the mission does after the contact guard aborts this path. ``friction`` (>= 0) the Coulomb
    coefficient the planner assumes for the yaw-authority check
    (:func:`uam_fc.mission_check.check_contact_yaw`); the controller never reads the world's.
    ``max_stiffness`` (N/m, > 0): the stiffest surface the touchdown is planned for (the
    approach's touch speed, :mod:`uam_fc.control.touchdown`).
    """

    type: ClassVar[str] = "ee_path"
    plane: Plane
    start_uv: np.ndarray | None
    segments: tuple[Segment, ...]
    speed: float
    force: float
    approach_speed: float
    standoff: float
    search_depth: float
    accel: float
    force_ramp: float
    settle: float
    retract: float
    transfer_speed: float
    posture_frd: np.ndarray | None
    release_tolerance: float = DEFAULTS["ee_path.release_tolerance"]
    release_timeout: float = DEFAULTS["ee_path.release_timeout"]
    yaw: float | None = None
    on_abort: str = DEFAULTS["ee_path.on_abort"]
    friction: float = DEFAULTS["ee_path.friction"]
    max_stiffness: float = DEFAULTS["ee_path.max_stiffness"]
    on_timeout: str = DEFAULTS["settle.on_timeout"]

    @property
    def length(self) -> float:
        """Total path length, m."""
        return float(sum(s.length for s in self.segments))


@dataclass(frozen=True, slots=True)
class LandStep:
    """Descend vertically to ``ground_z`` (NED z of the ground, m) or, when None, to the z the
    last takeoff started from. Min-jerk like TakeoffStep; ``tolerance``/``timeout``/``on_timeout``
    as GotoStep."""

    type: ClassVar[str] = "land"
    speed: float | None
    duration: float | None
    accel: float
    ground_z: float | None
    tolerance: float | None
    timeout: float
    on_timeout: str = DEFAULTS["settle.on_timeout"]


Step = TakeoffStep | GotoStep | HoldStep | ArmMoveStep | EePathStep | LandStep
STEP_TYPES = ("takeoff", "goto", "hold", "arm_move", "ee_path", "land")


@dataclass(frozen=True, slots=True)
class TrackingErrorLimit:
    """``mission.tracking_error_limit``: how far from its references a run may be before it
    fails (``tracking_error``; judged on the plant's truth by the SITL metrics, not by the
    controller): ``position_m`` for the vehicle while flying, ``ee_m`` for the tool's
    world-fixed reference outside pressing."""

    position_m: float = DEFAULTS["tracking_error_limit.position"]
    ee_m: float = DEFAULTS["tracking_error_limit.ee"]


@dataclass(frozen=True, slots=True)
class MissionPlan:
    """What the controller is told. ``start`` is ``"ground"`` or ``"air"``; ``vehicle_path``
    the resolved vehicle file or None (use the default); ``tracking_error_limit`` what the
    evaluation calls a tracking failure."""

    name: str
    description: str
    start: str
    vehicle_path: Path | None
    steps: tuple[Step, ...]
    tracking_error_limit: TrackingErrorLimit = TrackingErrorLimit()


@dataclass(frozen=True, slots=True)
class MissionFile:
    """A loaded mission file; ``source`` names it (the path as given)."""

    mission: MissionPlan
    source: str = "<dict>"
