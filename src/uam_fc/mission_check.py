"""Checks of a loaded mission against the vehicle that will fly it.

:func:`uam_fc.mission.load_mission` validates a mission file on its own; what depends on the
vehicle is checked here, once both are loaded (the ``uam-sitl`` runners and the onboard
command line call :func:`check_mission_arm` right after loading them):

* a body-fixed ``arm_move`` target (``target_frd``, FRD relative to the vehicle CoM) must be
  a point the arm can reach: the analytic IK of :class:`~uam_fc.model.arm.Arm` must have a
  solution inside the joint limits. Such a target moves with the vehicle, so no vehicle
  motion can bring it into reach; the controller would pull it towards the shoulder
  (``ik_limited``) and the step would complete with the tool elsewhere.

World-fixed targets (``target_ned``, ``ee_path``) depend on where the vehicle is and stay
the controller's business (``ik_limited``; the metrics' ``arm_unreachable`` failure).
"""

from __future__ import annotations

import math

from .config import ArmParams, ConfigError
from .mission import ArmMoveStep, MissionFile
from .model.arm import Arm, Unreachable

__all__ = ["check_mission_arm"]


def check_mission_arm(mission_file: MissionFile, arm_params: ArmParams) -> None:
    """Raise :class:`~uam_fc.config.ConfigError` naming the file and the key
    (``<file>: mission.steps[3] (arm_move).target_frd: ...``) for the first body-fixed
    ``arm_move`` target of ``mission_file`` outside the workspace of the arm ``arm_params``
    (the vehicle's ``arm:``). The message gives the arm's reach from its shoulder, as the
    flight controller computes it (link 2 plus the tool's in-plane offset)."""
    arm = Arm(arm_params)
    shoulder = None
    for i, step in enumerate(mission_file.mission.steps):
        if not isinstance(step, ArmMoveStep) or step.target_frd is None:
            continue
        target = [float(x) for x in step.target_frd]
        try:
            arm.inverse_kinematics(target)
        except Unreachable:
            if shoulder is None:
                _, origins = arm.frames((0.0, 0.0, 0.0))
                shoulder = [float(x) for x in origins[1]]
            tool = arm_params.tool
            reach = float(arm_params.joints[2].a) + math.hypot(float(tool[0]), float(tool[1]))
            dist = math.dist(target, shoulder)
            where = "beyond" if dist > reach else "within"
            raise ConfigError(
                f"{mission_file.source}: mission.steps[{i}] (arm_move).target_frd: {target} is outside the arm's "
                f"workspace or joint limits: it is {dist:.3f} m from the shoulder (FRD "
                f"{[round(v, 4) for v in shoulder]}), {where} the arm's reach of {reach:.3f} m"
            ) from None
