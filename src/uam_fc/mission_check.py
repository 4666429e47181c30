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

:func:`check_contact_yaw` (called the same way, with the whole ``VehicleParams``) predicts the
yaw torque each ``ee_path``'s contact needs at the heading it will be flown with
(:mod:`uam_fc.contact_plan`) and compares it with the mixer's yaw authority at hover: above
``margin`` x the authority it warns, above the authority itself it refuses the mission
(:class:`MissionCheckError`) unless told not to.
"""

from __future__ import annotations

import math

from .config import ArmParams, ConfigError, VehicleParams
from .contact_plan import YawDemand, contact_yaw_demand, task_heading, worst_heading, yaw_authority_nm, yaw_fit
from .mission import ArmMoveStep, EePathStep, GotoStep, MissionFile
from .model.arm import Arm, Unreachable
from .vectors import wrap_angle

__all__ = ["check_mission_arm", "check_contact_yaw", "contact_yaw_demands", "MissionCheckError", "YAW_MARGIN"]

YAW_MARGIN = 0.8  # fraction of the hover yaw authority a contact may need before a warning


class MissionCheckError(ConfigError):
    """A mission the vehicle cannot fly safely; the message names the file and the step."""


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


def check_contact_yaw(
    mission_file: MissionFile,
    vehicle: VehicleParams,
    margin: float = YAW_MARGIN,
    *,
    refuse: bool = True,
    start_yaw: float | None = None,
    start_tool_frd=None,
) -> list[str]:
    """Check every ``ee_path`` of ``mission_file`` against the yaw authority of ``vehicle``.

    The predicted peak yaw moment of the step's contact (:func:`~uam_fc.contact_plan.
    contact_yaw_demand`: normal force ``force`` and Coulomb friction ``friction``, the key of
    the step, times their horizontal lever ``R_z(heading) posture``) is compared with the
    mixer's yaw torque at hover (:func:`~uam_fc.contact_plan.yaw_authority_nm`, ~0.29 N m for
    ``config/vehicle.yaml``). Returns one warning per step whose demand exceeds ``margin`` x the
    authority (``0 < margin <= 1``). A step whose demand exceeds the authority itself raises
    :class:`MissionCheckError` (a :class:`~uam_fc.config.ConfigError`) naming
    ``<file>: mission.steps[i] (ee_path)`` and the figures; with ``refuse=False`` it is a warning
    too (a campaign that means to fly it).

    Heading and posture of each step are the sequencer's (:mod:`uam_fc.trajectory`), followed
    through the steps before it: the yaw starts at ``start_yaw`` (rad; None: not known at load),
    a ``goto`` with ``yaw`` sets it, an ``ee_path`` leaves it at its heading (its ``yaw``, else
    :func:`~uam_fc.contact_plan.task_heading`); the posture starts at ``start_tool_frd`` (FRD,
    m; None: not known), an ``arm_move target_frd`` sets it, a ``target_ned`` makes it unknown
    (it depends on where the vehicle is), an ``ee_path`` leaves its own. Where the heading
    depends on an unknown yaw (a level surface, no ``yaw`` key) the step is checked at its worst
    heading (:func:`~uam_fc.contact_plan.worst_heading`); where the posture is unknown the step
    is not checked and a warning says so (give the step a ``posture_frd``).
    """
    if not 0.0 < margin <= 1.0:
        raise ValueError(f"margin must be in (0, 1], got {margin!r}")
    if not any(isinstance(s, EePathStep) for s in mission_file.mission.steps):
        return []
    authority = yaw_authority_nm(vehicle)
    warnings: list[str] = []
    for i, step, demand, worst in contact_yaw_demands(
        mission_file.mission, start_yaw=start_yaw, start_tool_frd=start_tool_frd
    ):
        where = f"{mission_file.source}: mission.steps[{i}] (ee_path)"
        if demand is None:
            warnings.append(
                f"{where}: yaw authority not checked: the arm posture at the step start is not known at "
                "load (give the step a posture_frd)"
            )
        elif demand.peak_nm > authority:
            text = _describe(where, demand, authority, worst, "exceeds") + _fit_text(step, demand, authority)
            if refuse:
                raise MissionCheckError(text + "; refused (check_contact_yaw(refuse=False) flies it)")
            warnings.append(text)
        elif demand.peak_nm > margin * authority:
            warnings.append(_describe(where, demand, authority, worst, f"is above {margin:g} x"))
    return warnings


def contact_yaw_demands(plan, *, start_yaw: float | None = None, start_tool_frd=None, friction: float | None = None):
    """Per ``ee_path`` step of ``plan`` (a :class:`~uam_fc.mission.MissionPlan`), in order:
    ``(index, step, demand, worst)``, the step's :class:`~uam_fc.contact_plan.YawDemand` (None
    where its posture is not known at load) at the heading and posture the sequencer gives it,
    followed through the steps before it as :func:`check_contact_yaw` describes; ``worst``: the
    yaw was not known and the worst heading was taken. ``friction``: the Coulomb coefficient to
    assume instead of each step's ``friction`` key (e.g. a surface's true one, after the fact)."""
    yaw = None if start_yaw is None else wrap_angle(float(start_yaw))
    posture = None if start_tool_frd is None else tuple(float(x) for x in start_tool_frd)
    for i, step in enumerate(plan.steps):
        if isinstance(step, GotoStep):
            if step.yaw is not None:
                yaw = wrap_angle(float(step.yaw))
            continue
        if isinstance(step, ArmMoveStep):
            posture = None if step.target_frd is None else tuple(float(x) for x in step.target_frd)
            continue
        if not isinstance(step, EePathStep):
            continue
        if step.posture_frd is not None:
            posture = tuple(float(x) for x in step.posture_frd)
        mu = step.friction if friction is None else float(friction)
        if posture is None:
            yaw = wrap_angle(float(step.yaw)) if step.yaw is not None else None
            yield i, step, None, False
            continue
        worst = False
        if step.yaw is not None:
            heading = wrap_angle(float(step.yaw))
        else:
            probe = 0.0 if yaw is None else yaw
            heading = task_heading(step.plane.normal_ned, posture, probe)
            if yaw is None and heading == probe:  # kept the (unknown) yaw
                heading, worst = worst_heading(step, posture, mu), True
        yaw = None if worst else heading
        yield i, step, contact_yaw_demand(step, heading, posture, mu), worst


def _fit_text(step, d: YawDemand, authority: float) -> str:
    """What would fit: the force at the assumed friction, the friction at the step's force."""
    force_max, mu_max = yaw_fit(step, d, authority)
    at_force = (
        f"friction <= {mu_max:.2f} at {d.force_n:g} N"
        if mu_max is not None
        else f"no friction at {d.force_n:g} N (the normal force alone needs {abs(d.normal_nm):.3f} N m)"
    )
    return (
        f". It would fit with {d.peak_nm:.3f} N m needed against {authority:.3f} N m available: at most "
        f"{force_max:.2f} N at friction {d.friction:g}, or {at_force}"
    )


def _describe(where: str, d: YawDemand, authority: float, worst: bool, relation: str) -> str:
    """One line: the demand, the authority, what it was computed with, where it peaks, advice."""
    at = (
        f"segment {d.segment} at s = {d.s_m:.3f} m, uv = [{d.uv[0]:.3f}, {d.uv[1]:.3f}]"
        if d.moving
        else "at rest, pressing"
    )
    heading = (
        f"worst heading {math.degrees(d.heading):.0f} deg (the yaw is not known at load)"
        if worst
        else f"heading {math.degrees(d.heading):.0f} deg"
    )
    return (
        f"{where}: the contact needs {d.peak_nm:.3f} N m of yaw torque (normal force "
        f"{d.normal_nm:+.3f}, friction {d.friction_nm:+.3f} N m; {at}), which {relation} the vehicle's yaw "
        f"authority at hover of {authority:.3f} N m; assumed: force {d.force_n:g} N, friction {d.friction:g}, "
        f"horizontal lever {d.lever_m:.3f} m, {heading}. A slower path does not help against Coulomb "
        "friction: lower the force or the friction (tool tip, surface), or give a yaw or posture_frd with a "
        "shorter horizontal lever"
    )
