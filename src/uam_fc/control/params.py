"""Controller configuration (``config/controller.yaml``): loaded once into frozen dataclasses.

Each law owns its parameter dataclass; this module holds the sections that belong to the
flight controller as a whole (rates, feature switches, arm and contact control) and the
loader. Every field's default, bounds, unit and meaning are declared once, in
:mod:`uam_fc.control.param_table`; the dataclasses take their defaults from there and the
loader its bounds and cross-rules. Errors name the file and key path.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config import ConfigError, Reader, load_yaml
from ..nav import NavParams
from .attitude import AttitudeParams
from .param_table import SECTIONS, read, section_dataclass
from .position import PositionParams
from .torque_kf import TorqueKFParams
from .wrist_ft import WristFtParams

__all__ = [
    "RateParams",
    "FeatureParams",
    "ArmControlParams",
    "ContactParams",
    "CommanderParams",
    "FailsafeParams",
    "ControllerParams",
    "load_controller",
    "controller_document",
    "merge_overlay",
    "controller_from_dict",
    "default_controller_path",
]


@dataclass(frozen=True, slots=True)
@section_dataclass("rates")
class RateParams:
    """Loop rates (Hz). Outer and arm rates must divide the inner (base tick) rate.
    ``dt_min``/``dt_max`` (s) clamp the measured tick interval."""

    inner_hz: float
    outer_hz: float
    arm_hz: float
    dt_min: float
    dt_max: float


@dataclass(frozen=True, slots=True)
@section_dataclass("features")
class FeatureParams:
    """Switches for measuring what each part is worth (:mod:`uam_fc.control.ablation` names
    the combinations flown; by default everything but the PID integrator is on).

    ``torque_estimator``: Kalman-filter disturbance torque in the inner loop;
    ``force_estimator``: I&I disturbance force in the outer loop;
    ``position_integrator``: the PID baseline's integrator on ``r``
    (:class:`~uam_fc.control.position_pid.PositionPidController`, PX4's velocity-loop
    integrator), used only while ``force_estimator`` is off: the I&I estimate already is an
    integrator on ``r``, so with both on the I&I law runs and this switch is ignored;
    with both off the position law is the plain PD ``q' = -k_p r - rho``;
    ``arm_feedforward``: RNEA-predicted arm wrench into both loops;
    ``contact_feedforward``: the measured wrist force enters that prediction (no effect
    without ``wrist_sensor``: there is no measured force);
    ``wrist_sensor``: the wrist force sensor is read. Off (sensorless force control), the
    contact normal force used by the admittance and by the contact detection
    (``FlightController.in_contact``) is estimated from the I&I force and Kalman-filter
    torque estimates (:mod:`uam_fc.control.contact_estimate`);
    ``airborne_height`` (m): estimators start once the vehicle is this far above its start.
    """

    torque_estimator: bool
    force_estimator: bool
    position_integrator: bool
    arm_feedforward: bool
    contact_feedforward: bool
    wrist_sensor: bool
    airborne_height: float


@dataclass(frozen=True, slots=True)
@section_dataclass("arm")
class ArmControlParams:
    """End-effector control.

    ``comfort_frd`` (m): tool point relative to the vehicle CoM the vehicle reference is
    chosen to keep when the mission commands the end effector only; ``yaw`` (rad) the
    vehicle's yaw then; ``max_joint_speed`` (rad/s) and ``max_joint_accel`` (rad/s^2)
    limit the setpoints; ``workspace_margin`` (fraction of reach) pulls unreachable
    targets inside the workspace; ``joint_trim_rate`` (1/s, 0 off) and ``joint_trim_max``
    (rad) close the joint loop on the measured angles (:mod:`uam_fc.control.joint_trim`).
    """

    comfort_frd: np.ndarray
    yaw: float
    max_joint_speed: float
    max_joint_accel: float
    workspace_margin: float
    joint_trim_rate: float
    joint_trim_max: float


@dataclass(frozen=True, slots=True)
@section_dataclass("contact")
class ContactParams:
    """Normal-force regulation by admittance on the end-effector setpoint.

    The setpoint moves into the surface by ``depth``: ``depth_dot = force_ki (F_d - F)``
    (m/(N s)) plus a proportional part ``force_kp (F_d - F)`` (m/N), ``0 <= depth <=
    max_depth`` (m). ``force_filter_tau`` (s) low-passes the wrist force; contact is
    declared above ``contact_threshold`` (N). While the measured force chatters (steps
    reversing by more than ``chatter_force`` N on consecutive arm ticks; 0: off) both gains
    are cut, not below ``gain_scale_min`` x: the loop gain is gain x stiffness, and a fixed
    gain tuned on a soft surface rings on a stiff one (:mod:`uam_fc.control.chatter`).

    The contact guard (:mod:`uam_fc.control.contact_guard`): ``max_force`` (N, 0: the rule
    ``max(2 F, F + 2 N)``), ``guard_ee_error`` (m), ``guard_saturation_s``, ``guard_tilt``
    (rad), ``guard_force_timeout``, ``guard_contact_lost_s`` (s) are its trip bounds;
    ``abort_ramp_s`` (s) the force ramp to 0 after a trip.

    The touchdown (:mod:`uam_fc.control.touchdown`): contact is detected on every wrist
    sample, on the force low-passed with ``touch_filter_tau`` (s); the approach slows to the
    touch speed ``touch_sigmas`` position-noise sigmas above the plane, that speed chosen so
    the peak stays under ``touch_peak`` x the commanded force, with ``touch_latency`` (s, the
    wrist sample's age on arrival plus its period) and ``servo_lag`` (s) in the stop delay. ``yaw_slow_headroom``: while
    pressing, the path slows in proportion once the yaw headroom falls below it and stops at 0.
    The friction measured while sliding (:mod:`uam_fc.control.friction_yaw`): its predicted
    yaw moment is kept within ``friction_yaw_share`` of the yaw authority by pressing with
    less force, not below ``friction_force_min`` x the mission's; beyond the authority even
    then for ``friction_trip_s`` (s) the guard ends the path. ``friction_min_speed`` (m/s):
    the estimate takes samples of a tool sliding at least this fast.
    """

    force_kp: float
    force_ki: float
    max_depth: float
    force_filter_tau: float
    contact_threshold: float
    chatter_force: float
    gain_scale_min: float
    touch_filter_tau: float
    touch_latency: float
    servo_lag: float
    touch_sigmas: float
    touch_peak: float
    max_force: float
    guard_ee_error: float
    guard_saturation_s: float
    guard_tilt: float
    guard_force_timeout: float
    guard_contact_lost_s: float
    abort_ramp_s: float
    yaw_slow_headroom: float
    friction_yaw_share: float
    friction_force_min: float
    friction_trip_s: float
    friction_min_speed: float


@dataclass(frozen=True, slots=True)
@section_dataclass("commander")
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

    takeoff_alt: float
    climb_speed: float
    land_speed: float
    cruise_speed: float
    accel: float
    yaw_rate: float
    rtl_alt: float
    acceptance_radius: float
    offboard_timeout: float
    disarm_land: float
    disarm_preflight: float
    arm_speed: float


@dataclass(frozen=True, slots=True)
@section_dataclass("failsafe")
class FailsafeParams:
    """Link timeouts of the onboard process (``uam_fc.onboard``), s.

    ``odometry_timeout``: no odometry this long in flight: failsafe descent (loaded from a
    file without it: ``nav.dead_reckoning_s``, the end of the IMU dead reckoning);
    ``arm_timeout``: no arm state this long: arm setpoint held; ``plant_timeout`` (wall):
    vehicle link down this long: plant lost.
    """

    odometry_timeout: float
    arm_timeout: float
    plant_timeout: float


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
    wrist_ft: WristFtParams = WristFtParams()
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
    ("wrist_ft", WristFtParams),
)
if tuple(name for name, _ in _SECTIONS) != SECTIONS:
    raise TypeError("ControllerParams sections differ from those of uam_fc.control.param_table")


def controller_from_dict(data: Any, source: str = "<dict>") -> ControllerParams:
    top = Reader({} if data is None else data, source)
    kwargs = {}
    for name, cls in _SECTIONS:
        # the odometry failsafe trips where the navigation's dead reckoning ends, unless set
        extra = dict(odometry_timeout=kwargs["nav"].dead_reckoning_s) if name == "failsafe" else {}
        kwargs[name] = read(top.section(name, {}), name, cls, **extra)
    top.done()
    return ControllerParams(**kwargs, source=source)


def load_controller(path: str | Path | None = None, overlays=()) -> ControllerParams:
    """Load ``config/controller.yaml`` (or ``path``) with the partial controller files
    ``overlays`` merged over it in order (:func:`controller_document`); missing sections and
    keys take the defaults."""
    doc, source = controller_document(path, overlays)
    return controller_from_dict(doc, source)


def controller_document(path: str | Path | None = None, overlays=()) -> tuple[dict, str]:
    """``(mapping, source)``: the controller file's mapping with each overlay's merged over it
    (:func:`merge_overlay`), and a source naming the files (``base + overlay + ...``).

    An overlay is a partial controller file - the sections and keys it changes, e.g. the
    navigation filter's settings for a sensor suite (``config/controller/vio.yaml``). Each
    is checked as a controller file of its own (its unknown keys and values out of bounds
    fail naming it and the key), then the merged document as a whole (the cross-rules, which
    may need keys of the base)."""
    path = default_controller_path() if path is None else Path(path)
    doc = _mapping(load_yaml(path), path)
    names = [str(path)]
    for ov in overlays:
        ov = Path(ov)
        part = _mapping(load_yaml(ov), ov)
        try:
            controller_from_dict(part, str(ov))
            alone = None
        except ConfigError as exc:  # judged again merged: a cross-rule may hold only with the base
            alone = exc
        doc = merge_overlay(doc, part)
        names.append(str(ov))
        if alone is not None:
            try:
                controller_from_dict(doc, " + ".join(names))
            except ConfigError:
                raise alone from None
    return doc, " + ".join(names)


def merge_overlay(base: dict, overlay: dict) -> dict:
    """``base`` with ``overlay`` put over it: mappings merged key by key, any other value
    (numbers, lists, strings) replaced whole. Neither argument is changed."""
    out = dict(base)
    for k, v in overlay.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = merge_overlay(out[k], v)
        else:
            out[k] = v
    return out


def _mapping(data: Any, path: Path) -> dict:
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a controller file is a mapping of sections, got {type(data).__name__}")
    return data


def default_controller_path() -> Path:
    """``controller.yaml`` of the default configuration (:mod:`uam_fc.defaults`)."""
    from ..defaults import default_path

    return default_path("controller.yaml")


__all__.append("ConfigError")
