"""What goes into :class:`~uam_fc.flight_controller.FlightController` and what comes out.

In: :class:`Setpoints`, what the mission asks this tick (built from the sequencer's
:class:`~uam_fc.trajectory.Reference` by :meth:`Setpoints.from_reference`).
Out, every tick: :class:`ControlOutput`, the motor commands, the joint setpoints on arm
ticks, and a :class:`ControllerFeedback`: everything the rooms around the controller (the
sequencer and commander, the log, the ground-station bridge, the failsafe) read of it
between ticks. On demand: :class:`FlightStatus`, the internals as arrays for telemetry.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .messages import (
    ActuatorCommand,
    ArmCommand,
    ContactSetpoint,
    ContactTask,
    EndEffectorSetpoint,
    PositionSetpoint,
)

__all__ = ["Setpoints", "ControllerFeedback", "ControlOutput", "FlightStatus"]


@dataclass(frozen=True, slots=True)
class Setpoints:
    """What the mission asks of the vehicle this tick.

    ``vehicle``: the CoM reference, or None to derive it from the end-effector target so the
    arm stays near its comfortable posture. ``ee``: tool target in NED, or ``arm_frd``: tool
    target relative to the vehicle (FRD), moving at ``arm_v_frd`` (m/s, FRD; None: at rest);
    neither -> hold the arm. ``contact``: press on a plane. ``armed``: motors on.
    ``task``: the contact step the guard watches (:mod:`uam_fc.control.contact_guard`), from
    its approach to its end; None: no guard.
    """

    vehicle: PositionSetpoint | None = None
    ee: EndEffectorSetpoint | None = None
    arm_frd: np.ndarray | None = None
    contact: ContactSetpoint | None = None
    armed: bool = True
    arm_v_frd: np.ndarray | None = None
    task: ContactTask | None = None

    @classmethod
    def from_reference(cls, ref) -> Setpoints:
        """The setpoints of a mission :class:`~uam_fc.trajectory.Reference`, armed."""
        arm = ref.arm_frd
        ee = ref.ee
        return cls(
            vehicle=ref.vehicle,
            ee=ee.setpoint() if ee is not None else None,
            arm_frd=arm.p_frd if arm is not None else None,
            contact=ref.contact,
            armed=True,
            arm_v_frd=arm.v_frd if arm is not None else None,
            task=ref.task,
        )


class ControllerFeedback(NamedTuple):
    """The controller's state that other rooms act on, as of the end of a tick (SI, NED).

    Immutable and cheap (a tuple): one is made every tick.
    """

    t_s: float
    airborne: bool
    in_contact: bool  # the normal force (or, approaching, any force) is above the threshold
    contact_force_n: float  # measured normal force, filtered (without wrist sensor: estimated), N
    ee_est_ned: tuple  # the tool's position from the filtered pose and the measured joints, m
    path_rate: float  # 0..1: how fast the sequencer may trace a pressed path (yaw headroom)
    guard_reason: int  # the contact guard's trip reason code, 0 when untripped or disarmed
    guard_abort: tuple | None  # (step, reason name) once tripped: what the sequencer takes
    guard_limit_n: float  # the guard's force bound for the step (NaN when disarmed), N
    chatter_scale: float  # the admittance gains' scale (1: as tuned)
    yaw_headroom: float  # of the last mix: 1 no yaw asked, 0 at the limit, < 0 beyond
    yaw_limited: bool
    yaw_given_up: bool  # the attitude law dropped the yaw error (the tilt first)
    mixer_saturated: bool
    ik_limited: bool  # the tool target was out of reach and pulled in
    thrust_fraction: float  # collective thrust over its maximum
    friction_mu: float  # Coulomb friction measured while the tool slides (NaN before a sliding sample)
    friction_yaw_nm: float  # |yaw moment| it predicts at the mission's force for the direction of travel, N m
    friction_force_scale: float  # of the commanded normal force, lowered to keep that moment within bounds


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """Motor commands every tick; joint setpoints on ticks where the arm loop ran; the
    feedback as of the end of the tick."""

    actuators: ActuatorCommand
    arm: ArmCommand | None
    feedback: ControllerFeedback


@dataclass(frozen=True, slots=True)
class FlightStatus:
    """Internals the runner logs and streams (SI, frames in names)."""

    t_s: float
    airborne: bool
    thrust_n: float
    q_d_wxyz: np.ndarray
    torque_cmd_frd: np.ndarray
    tau_hat_frd: np.ndarray  # Kalman-filter disturbance torque (what the model does not explain)
    tau_ff_frd: np.ndarray  # RNEA-predicted arm torque on the vehicle
    d_hat_ned: np.ndarray  # I&I disturbance force estimate (PID baseline: its integrator force)
    f_ff_ned: np.ndarray  # RNEA-predicted arm force on the vehicle
    p_ref_ned: np.ndarray
    ee_ref_ned: np.ndarray | None
    ee_est_ned: np.ndarray
    contact_force_meas_n: float  # measured (without wrist sensor: estimated) normal force, filtered, N
    in_contact: bool
    q_sp: np.ndarray
    mixer_saturated: bool
    tilt_limited: bool
    thrust_limited: bool
    ik_limited: bool
    nav_p_ned: np.ndarray
    nav_q_wxyz: np.ndarray
    nav_gyro_bias_frd: np.ndarray  # rad/s, estimated
    nav_accel_bias_frd: np.ndarray  # m/s^2, estimated
    odometry_age_s: float  # s from the newest fused odometry measurement to the newest IMU sample
    nav_lost: bool  # in flight, odometry older than nav.dead_reckoning_s
    nav_dropped: int  # odometry samples dropped: older than the history or from the future
    rejected_samples: int  # non-finite odometry/IMU/arm samples dropped
    control_faults: int  # ticks whose command was non-finite (last good command kept)
