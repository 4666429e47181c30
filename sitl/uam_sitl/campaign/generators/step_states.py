"""The reference state before each mission step, as the sequencer makes it: where the
vehicle is, its heading, and the body-fixed tool target, from the mission's steps alone.

The surface generator moves the gotos of a mission by these states; it asks for them only
through :func:`reference_states`. The sequencer's own :func:`uam_fc.trajectory.step_states`
agrees on every step but one: after an ``ee_path`` it gives the heading the path flew, while
the generator's rule for the departure gotos turns them from the heading before the path.
Rebuilt on the sequencer's function, the departures would turn twice (327 of the 990 shipped
campaign tasks would change), so the generator keeps this reading of the raw steps.
"""

from __future__ import annotations

import numpy as np

from uam_fc.config import VehicleParams
from uam_fc.model.arm import Arm

from .base import _num, _vec
from .geometry import _rz, _wrap

__all__ = ["reference_states", "NotFollowable"]


class NotFollowable(ValueError):
    """A mission whose tool target cannot be followed without flying it."""


def reference_states(steps: list, world: dict, vehicle: VehicleParams) -> list:
    """The reference state before each step, ``(vehicle position or None, yaw, body-fixed
    tool target)``, as the sequencer makes it (``trajectory.MissionSequencer``), from the
    run's ``mission.steps`` and ``world`` (plain YAML data) and the controller's vehicle. The
    vehicle position is None where it is not known without flying (after an ee_path until a
    goto). :class:`NotFollowable` for a world-fixed arm_move after an ee_path."""
    initial = world.get("initial") or {}
    arm = Arm(vehicle.arm)
    tool0 = arm.forward_kinematics(_vec(initial.get("q_arm", (0.0, 0.0, 0.0))))
    # base reference states before each step: vehicle position (None: not known without
    # flying an ee_path), yaw, body-fixed tool target
    veh = _vec(initial.get("p_ned", (0.0, 0.0, 0.0)))
    yaw = _num(initial.get("yaw", 0.0))
    tool = np.asarray(tool0, dtype=float)
    ground_z = veh[2]
    states = []
    for s in steps:
        states.append((None if veh is None else veh.copy(), yaw, tool.copy()))
        t = s.get("type")
        if t == "takeoff":
            ground_z = None if veh is None else veh[2]
            veh = None if veh is None else veh - np.array((0.0, 0.0, _num(s["altitude"])))
        elif t == "goto":
            veh = _vec(s["position"])
            if s.get("yaw") is not None:
                yaw = _wrap(_num(s["yaw"]))
        elif t == "land":
            if veh is not None:
                gz = s.get("ground_z", ground_z)
                veh = None if gz is None else np.array((veh[0], veh[1], _num(gz)))
        elif t == "arm_move":
            if s.get("target_frd") is not None:
                tool = _vec(s["target_frd"])
            elif veh is not None:
                tool = _rz(-yaw, _vec(s["target_ned"]) - veh)
            else:
                tool = None
        elif t == "ee_path":
            if s.get("posture_frd") is not None:
                tool = _vec(s["posture_frd"])
            veh = None
        if tool is None:
            raise NotFollowable(
                "a world-fixed arm_move (target_ned) after an ee_path: the surface generator "
                "cannot follow the tool there"
            )
    return states
