"""What the plant reports of its truth besides the measurements: the environment's wrench over the
last step (:class:`TrueDisturbance`), everything but the rotors that acted on the body
(:class:`NonRotorWrench`) and its counters and actuator internals (:class:`PlantStatus`).

Frames and units as in :mod:`uam_sitl.plant`: NED world, FRD body, SI units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TrueDisturbance", "NonRotorWrench", "PlantStatus"]


@dataclass(frozen=True, slots=True)
class TrueDisturbance:
    """What the environment applied over the last step (held from ``t_s`` for one step).

    ``f_tip_ned`` (N), ``torque_tip_ned`` (N m): total wrench at the tool point (contact planes
    plus scheduled disturbances), NED. ``torque_com_frd`` (N m): its moment about the
    vehicle CoM, FRD - the environment's share of the disturbance torque the controller's
    estimator sees (the arm's own reaction is not included). ``force_frd`` (N): ``f_tip``
    in FRD. ``contact_force_ned`` (N): the contact planes' part of ``f_tip_ned``;
    ``contact_normal_force`` (N, >= 0): its normal magnitude summed over planes;
    ``in_contact``: the tool penetrates a plane. ``body_force_ned`` (N) and
    ``body_torque_ned`` (N m, about the CoM): ground, wind and external wrench on the
    vehicle body.
    """

    t_s: float
    f_tip_ned: np.ndarray
    torque_tip_ned: np.ndarray
    torque_com_frd: np.ndarray
    force_frd: np.ndarray
    contact_force_ned: np.ndarray
    contact_normal_force: float
    in_contact: bool
    body_force_ned: np.ndarray
    body_torque_ned: np.ndarray


@dataclass(frozen=True, slots=True)
class NonRotorWrench:
    """Everything but the rotors that acted on the vehicle body over the last step, from the
    body's own motion (see :meth:`Plant.true_nonrotor_wrench_tuple`).

    ``torque_frd`` (N m, FRD, about the plant's true body CoM) and ``force_ned`` (N, NED):
    the arm's reaction (its weight and inertia, the servo torques), what the environment
    applies through the arm, a held payload, and the wrenches on the body itself (ground,
    wind, vehicle disturbances, an external wrench). NaN before the first step.
    """

    t_s: float
    torque_frd: np.ndarray
    force_ned: np.ndarray


@dataclass(frozen=True, slots=True)
class PlantStatus:
    """Counters and internals for logs: steps taken, commands dropped as invalid, armed flag,
    motor speeds (rad/s), rotor thrusts (N), servo torques (N m) of the last step."""

    t_s: float
    steps: int
    rejected_actuator_commands: int
    rejected_arm_commands: int
    armed: bool
    motor_speeds: np.ndarray
    rotor_thrusts: np.ndarray
    joint_torques: np.ndarray
