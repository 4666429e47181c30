"""Where each step of a plan starts, as far as the plan alone tells: :func:`step_states`.

Every step starts from the previous step's final reference (:mod:`uam_fc.trajectory`), and
most of that follows from the plan and the start state without flying it: a takeoff climbs
its ``altitude`` from where the vehicle is, a goto flies to its ``position`` and ``yaw``, a
land descends to the ground, an ``arm_move`` puts the tool at its target, an ``ee_path``
turns the vehicle to its heading with the arm in its posture. Where an ``ee_path`` leaves the
vehicle is not known: the height of its path is where the approach finds contact. So the
vehicle position is unknown (None) after an ``ee_path`` until a goto sets it again.

The rules for one step (:func:`vehicle_move_end`, :func:`ee_path_pose`,
:func:`body_fixed_tool`) are the ones :class:`~uam_fc.trajectory.sequencer.MissionSequencer`
applies when it starts a step, so what a tool reads here from the plan is what the
sequencer will fly. Pure functions, called at step starts, not per tick.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

from ..contact_plan import task_heading
from ..mission import ArmMoveStep, EePathStep, GotoStep, HoldStep, LandStep, MissionPlan, TakeoffStep
from ..vectors import rz, sub3, wrap_angle
from .reference import StartState

Vec3 = tuple[float, float, float]


class StepState(NamedTuple):
    """The references a step starts from, before the step acts on them.

    ``p_ned``: the vehicle CoM reference (m, NED), None where it is not known without flying
    (after an ``ee_path`` until a goto); ``yaw`` (rad, [-pi, pi]), None only where it depends
    on an unknown posture (an ``ee_path`` with neither ``yaw`` nor a known posture on a tilted
    plane); ``tool_frd``: the tool reference relative to the CoM (m, FRD), the arm's posture,
    None where a world-fixed tool target meets an unknown vehicle position. 3-tuples of floats.
    """

    p_ned: Vec3 | None
    yaw: float | None
    tool_frd: Vec3 | None


def vehicle_move_end(step, p0, yaw0, ground_z):
    """Where a takeoff, goto or land ``step`` takes the vehicle reference from ``p0`` (m, NED)
    at ``yaw0`` (rad), with ``ground_z`` (m) the ground height a land without its own
    ``ground_z`` descends to: ``(p1, yaw1, ground_z)``, the last updated.

    A takeoff climbs ``altitude`` from ``p0`` and makes ``p0``'s height the ground; a land keeps
    north and east and descends to its ``ground_z`` or the ground; a goto flies to its
    ``position_ned`` and turns to its ``yaw`` if it has one (wrapped). ``p0`` or ``ground_z``
    None (not known): ``p1`` (and a takeoff's ground) None where they depend on it.
    """
    yaw1 = yaw0
    if isinstance(step, TakeoffStep):
        if p0 is None:
            return None, yaw1, None
        return (p0[0], p0[1], p0[2] - step.altitude), yaw1, p0[2]
    if isinstance(step, LandStep):
        z = step.ground_z if step.ground_z is not None else ground_z
        if p0 is None or z is None:
            return None, yaw1, ground_z
        return (p0[0], p0[1], z), yaw1, ground_z
    p1 = tuple(float(x) for x in step.position_ned)
    if step.yaw is not None:
        yaw1 = wrap_angle(step.yaw)
    return p1, yaw1, ground_z


def ee_path_pose(step: EePathStep, yaw0, posture0):
    """The heading (rad) and posture (the tool relative to the CoM, m, FRD) an ``ee_path``
    ``step`` holds from the end of its transfer on, when it starts at ``yaw0`` with the arm at
    ``posture0``: ``(yaw, posture1)``.

    The posture is the step's ``posture_frd``, else ``posture0``; the heading its ``yaw``
    (wrapped), else :func:`~uam_fc.contact_plan.task_heading` (the normal force in the arm's
    plane), and ``yaw0`` itself where that is the same angle, so that a transfer without a
    turn is one of a fixed heading. None for what depends on an unknown (None) input.
    """
    posture1 = posture0 if step.posture_frd is None else tuple(float(x) for x in step.posture_frd)
    if step.yaw is not None:
        yaw = wrap_angle(float(step.yaw))
    elif posture1 is None:
        return None, None
    else:
        # keeps yaw0 (even None) where the heading does not matter: a level plane, a short lever
        yaw = task_heading(step.plane.normal_ned, posture1, yaw0)
    if yaw is not None and yaw0 is not None and wrap_angle(yaw - yaw0) == 0.0:
        yaw = yaw0
    return yaw, posture1


def body_fixed_tool(frame: str, tool, p_ned, yaw):
    """The tool reference ``tool`` held in ``frame`` (``"frd"``: relative to the CoM; ``"ned"``:
    in the world) as FRD relative to the vehicle at ``p_ned`` (m, NED) and ``yaw`` (rad), taken
    level (roll = pitch = 0); None where it needs an unknown (None) input."""
    if frame == "frd":
        return tool
    if tool is None or p_ned is None or yaw is None:
        return None
    return rz(-yaw, sub3(tool, p_ned))


def step_states(plan_or_steps: MissionPlan | Sequence, start: StartState) -> list[StepState]:
    """The :class:`StepState` each step of ``plan_or_steps`` (a
    :class:`~uam_fc.mission.MissionPlan` or its ``steps``) starts from when the mission starts
    at ``start``, one per step, as the sequencer flies the plan without a contact guard abort.

    The start is taken as the sequencer takes it (floats, the yaw wrapped); the ground is the
    start's height until a takeoff. Values the sequencer takes from the plan or carries over
    unchanged are the same floats as its references at the step start; the tool after an
    ``ee_path`` is the step's posture, which the sequencer's own (the tool minus the vehicle,
    turned back) equals to rounding, and so are values computed from it.
    """
    steps = plan_or_steps.steps if isinstance(plan_or_steps, MissionPlan) else tuple(plan_or_steps)
    veh = tuple(float(x) for x in start.p_ned)
    yaw = wrap_angle(float(start.yaw))
    frame, tool = "frd", tuple(float(x) for x in start.tool_frd)
    ground_z = veh[2]
    states = []
    for i, step in enumerate(steps):
        tool_frd = body_fixed_tool(frame, tool, veh, yaw)
        states.append(StepState(veh, yaw, tool_frd))
        if isinstance(step, HoldStep):
            continue
        if isinstance(step, (TakeoffStep, GotoStep, LandStep)):  # the arm rides with the vehicle
            frame, tool = "frd", tool_frd
            veh, yaw, ground_z = vehicle_move_end(step, veh, yaw, ground_z)
        elif isinstance(step, ArmMoveStep):
            if step.target_frd is not None:
                frame, tool = "frd", tuple(float(x) for x in step.target_frd)
            else:
                frame, tool = "ned", tuple(float(x) for x in step.target_ned)
        elif isinstance(step, EePathStep):
            yaw, tool = ee_path_pose(step, yaw, tool_frd)
            veh, frame = None, "frd"
        else:
            raise TypeError(f"steps[{i}]: not a mission step: {step!r}")
    return states
