"""Controller configuration (``config/controller.yaml``): loaded once into frozen dataclasses.

Each law owns its parameter dataclass and reads it with ``from_reader``; this module holds
the sections that belong to the flight controller as a whole (rates, feature switches,
arm and contact control) and the loader. Errors name the file and key path.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config import ConfigError, Reader, load_yaml
from ..nav import NavParams
from .attitude import AttitudeParams
from .position import PositionParams
from .torque_kf import TorqueKFParams

__all__ = [
    "RateParams",
    "FeatureParams",
    "ArmControlParams",
    "ContactParams",
    "CommanderParams",
    "FailsafeParams",
    "ControllerParams",
    "load_controller",
    "controller_from_dict",
    "default_controller_path",
]


@dataclass(frozen=True, slots=True)
class RateParams:
    """Loop rates (Hz). Outer and arm rates must divide the inner (base tick) rate.
    ``dt_min``/``dt_max`` (s) clamp the measured tick interval."""

    inner_hz: float = 500.0
    outer_hz: float = 100.0
    arm_hz: float = 100.0
    dt_min: float = 0.000125
    dt_max: float = 0.02

    @classmethod
    def from_reader(cls, r: Reader) -> "RateParams":
        d = cls()
        inner = r.float("inner_hz", d.inner_hz, gt=0.0, le=4000.0)
        out = cls(
            inner_hz=inner,
            outer_hz=r.float("outer_hz", d.outer_hz, gt=0.0, le=inner),
            arm_hz=r.float("arm_hz", d.arm_hz, gt=0.0, le=inner),
            dt_min=r.float("dt_min", d.dt_min, gt=0.0),
            dt_max=r.float("dt_max", d.dt_max, gt=0.0),
        )
        for key, rate in (("outer_hz", out.outer_hz), ("arm_hz", out.arm_hz)):
            ratio = inner / rate
            if abs(ratio - round(ratio)) > 1e-9:
                r.fail(f"must divide inner_hz ({inner:g}) by a whole number, got {rate:g}", key)
        if not out.dt_min < out.dt_max:
            r.fail("dt_min must be < dt_max", "dt_min")
        r.done()
        return out


@dataclass(frozen=True, slots=True)
class FeatureParams:
    """Switches for measuring what each part is worth (all on by default).

    ``torque_estimator``: Kalman-filter disturbance torque in the inner loop;
    ``force_estimator``: I&I disturbance force in the outer loop;
    ``arm_feedforward``: RNEA-predicted arm wrench into both loops;
    ``contact_feedforward``: the measured wrist force enters that prediction;
    ``airborne_height`` (m): estimators start once the vehicle is this far above its start.
    """

    torque_estimator: bool = True
    force_estimator: bool = True
    arm_feedforward: bool = True
    contact_feedforward: bool = True
    airborne_height: float = 0.05

    @classmethod
    def from_reader(cls, r: Reader) -> "FeatureParams":
        d = cls()
        out = cls(
            torque_estimator=r.bool("torque_estimator", d.torque_estimator),
            force_estimator=r.bool("force_estimator", d.force_estimator),
            arm_feedforward=r.bool("arm_feedforward", d.arm_feedforward),
            contact_feedforward=r.bool("contact_feedforward", d.contact_feedforward),
            airborne_height=r.float("airborne_height", d.airborne_height, ge=0.0),
        )
        r.done()
        return out

    def without_estimators(self) -> "FeatureParams":
        """The ablation: no disturbance estimate and no feedforward."""
        return FeatureParams(False, False, False, False, self.airborne_height)


@dataclass(frozen=True, slots=True)
class ArmControlParams:
    """End-effector control.

    ``comfort_frd`` (m): tool point relative to the vehicle CoM the vehicle reference is
    chosen to keep when the mission commands the end effector only; ``yaw`` (rad) the
    vehicle's yaw then; ``max_joint_speed`` (rad/s) and ``max_joint_accel`` (rad/s^2)
    limit the setpoints; ``workspace_margin`` (fraction of reach) pulls unreachable
    targets inside the workspace.
    """

    comfort_frd: np.ndarray = None  # type: ignore[assignment]
    yaw: float = 0.0
    max_joint_speed: float = 2.0
    max_joint_accel: float = 20.0
    workspace_margin: float = 0.02

    @classmethod
    def from_reader(cls, r: Reader) -> "ArmControlParams":
        d = cls()
        out = cls(
            comfort_frd=r.vector("comfort_frd", 3, [0.1, 0.0, 0.3]),
            yaw=r.float("yaw", d.yaw),
            max_joint_speed=r.float("max_joint_speed", d.max_joint_speed, gt=0.0),
            max_joint_accel=r.float("max_joint_accel", d.max_joint_accel, gt=0.0),
            workspace_margin=r.float("workspace_margin", d.workspace_margin, ge=0.0, lt=0.5),
        )
        r.done()
        return out


@dataclass(frozen=True, slots=True)
class ContactParams:
    """Normal-force regulation by admittance on the end-effector setpoint.

    The setpoint moves into the surface by ``depth``: ``depth_dot = force_ki (F_d - F)``
    (m/(N s)) plus a proportional part ``force_kp (F_d - F)`` (m/N), ``0 <= depth <=
    max_depth`` (m). ``force_filter_tau`` (s) low-passes the wrist force; contact is
    declared above ``contact_threshold`` (N).
    """

    force_kp: float = 0.0
    force_ki: float = 0.004
    max_depth: float = 0.03
    force_filter_tau: float = 0.02
    contact_threshold: float = 0.3

    @classmethod
    def from_reader(cls, r: Reader) -> "ContactParams":
        d = cls()
        out = cls(
            force_kp=r.float("force_kp", d.force_kp, ge=0.0),
            force_ki=r.float("force_ki", d.force_ki, ge=0.0),
            max_depth=r.float("max_depth", d.max_depth, gt=0.0),
            force_filter_tau=r.float("force_filter_tau", d.force_filter_tau, ge=0.0),
            contact_threshold=r.float("contact_threshold", d.contact_threshold, ge=0.0),
        )
        r.done()
        return out


@dataclass(frozen=True, slots=True)
class CommanderParams:
    """Flight modes driven by a ground station (``uam_fc.commander``), PX4 names in brackets.

    ``takeoff_alt`` (m above home) [MIS_TAKEOFF_ALT]; ``climb_speed``/``land_speed`` (m/s)
    [MPC_Z_VEL_MAX_UP / MPC_LAND_SPEED]; ``cruise_speed`` (m/s) horizontal speed of goto,
    return and mission legs without their own [MPC_XY_CRUISE]; ``accel`` (m/s^2) peak
    acceleration of those profiles; ``yaw_rate`` (rad/s); ``rtl_alt`` (m above home)
    return altitude [RTL_RETURN_ALT]; ``acceptance_radius`` (m) of waypoints [NAV_ACC_RAD];
    ``offboard_timeout`` (s, wall time) [COM_OF_LOSS_T]; ``disarm_land``/``disarm_preflight``
    (s) auto-disarm after landing / when armed but not taking off, 0 = never
    [COM_DISARM_LAND / COM_DISARM_PRFLT]; ``arm_speed`` (m/s) of tool moves commanded from
    the ground station.
    """

    takeoff_alt: float = 2.5
    climb_speed: float = 1.0
    land_speed: float = 0.5
    cruise_speed: float = 1.0
    accel: float = 1.0
    yaw_rate: float = 0.5
    rtl_alt: float = 3.0
    acceptance_radius: float = 0.2
    offboard_timeout: float = 1.0
    disarm_land: float = 2.0
    disarm_preflight: float = 10.0
    arm_speed: float = 0.1

    @classmethod
    def from_reader(cls, r: Reader) -> "CommanderParams":
        d = cls()
        out = cls(
            takeoff_alt=r.float("takeoff_alt", d.takeoff_alt, gt=0.0, le=100.0),
            climb_speed=r.float("climb_speed", d.climb_speed, gt=0.0, le=5.0),
            land_speed=r.float("land_speed", d.land_speed, gt=0.0, le=3.0),
            cruise_speed=r.float("cruise_speed", d.cruise_speed, gt=0.0, le=10.0),
            accel=r.float("accel", d.accel, gt=0.0, le=10.0),
            yaw_rate=r.float("yaw_rate", d.yaw_rate, gt=0.0, le=3.0),
            rtl_alt=r.float("rtl_alt", d.rtl_alt, ge=0.5, le=100.0),
            acceptance_radius=r.float("acceptance_radius", d.acceptance_radius, gt=0.0, le=10.0),
            offboard_timeout=r.float("offboard_timeout", d.offboard_timeout, gt=0.0, le=60.0),
            disarm_land=r.float("disarm_land", d.disarm_land, ge=0.0, le=60.0),
            disarm_preflight=r.float("disarm_preflight", d.disarm_preflight, ge=0.0, le=600.0),
            arm_speed=r.float("arm_speed", d.arm_speed, gt=0.0, le=1.0),
        )
        r.done()
        return out


@dataclass(frozen=True, slots=True)
class FailsafeParams:
    """Link timeouts of the onboard process (``uam_fc.onboard``), s.

    ``odometry_timeout``: no odometry this long in flight: failsafe descent;
    ``arm_timeout``: no arm state this long: arm setpoint held; ``plant_timeout`` (wall):
    vehicle link down this long: plant lost.
    """

    odometry_timeout: float = 0.1
    arm_timeout: float = 0.2
    plant_timeout: float = 1.0

    @classmethod
    def from_reader(cls, r: Reader) -> "FailsafeParams":
        d = cls()
        out = cls(
            odometry_timeout=r.float("odometry_timeout", d.odometry_timeout, gt=0.0, le=10.0),
            arm_timeout=r.float("arm_timeout", d.arm_timeout, gt=0.0, le=10.0),
            plant_timeout=r.float("plant_timeout", d.plant_timeout, gt=0.0, le=60.0),
        )
        r.done()
        return out


@dataclass(frozen=True, slots=True)
class ControllerParams:
    rates: RateParams
    features: FeatureParams
    attitude: AttitudeParams
    position: PositionParams
    torque_kf: TorqueKFParams
    nav: NavParams
    arm: ArmControlParams
    contact: ContactParams
    commander: CommanderParams = CommanderParams()
    failsafe: FailsafeParams = FailsafeParams()
    source: str = "<dict>"


_SECTIONS = (
    ("rates", RateParams),
    ("features", FeatureParams),
    ("attitude", AttitudeParams),
    ("position", PositionParams),
    ("torque_kf", TorqueKFParams),
    ("nav", NavParams),
    ("arm", ArmControlParams),
    ("contact", ContactParams),
    ("commander", CommanderParams),
    ("failsafe", FailsafeParams),
)


def controller_from_dict(data: Any, source: str = "<dict>") -> ControllerParams:
    top = Reader({} if data is None else data, source)
    kwargs = {name: cls.from_reader(top.section(name, {})) for name, cls in _SECTIONS}
    top.done()
    return ControllerParams(**kwargs, source=source)


def load_controller(path: str | Path | None = None) -> ControllerParams:
    """Load ``config/controller.yaml`` (or ``path``); missing sections take the defaults."""
    path = default_controller_path() if path is None else Path(path)
    return controller_from_dict(load_yaml(path), str(path))


def default_controller_path() -> Path:
    return Path(__file__).resolve().parents[3] / "config" / "controller.yaml"


__all__.append("ConfigError")
