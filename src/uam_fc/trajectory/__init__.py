"""Reference generator: turns a :class:`~uam_fc.mission.MissionPlan` into setpoints over time.

Pure and deterministic: no clocks, no I/O. :class:`MissionSequencer` is driven by the mission
time ``t_s`` (s, 0 when the mission starts, non-decreasing between calls) and by two
measurements: ``in_contact`` (the controller's contact detector, used by ``ee_path``) and
``vehicle_p_ned`` (used only by steps with a ``tolerance``). The same call sequence always
gives the same references. Step and phase boundaries fall at exact times (a step that ends
between two calls starts the next one at its end time, not at the call), so the schedule does
not depend on the call rate; events (contact, tolerance reached) take the time of the call
that reports them.

Every step starts and ends at rest (zero velocity and acceleration), and each starts from the
previous step's final *reference* (not from the measured state), so position and velocity of
all references are continuous across steps; inside a step they are continuous too:

* ``takeoff``/``goto``/``land``/``arm_move``: straight-line minimum-jerk (quintic
  ``10x^3 - 15x^4 + 6x^5``) profiles, end points exact. Duration: ``duration`` if given, else
  ``max(1.875 d / speed, sqrt(5.7735 d / accel))`` (peak speed and peak acceleration of the
  min-jerk profile), for goto also ``1.875 |dyaw| / yaw_rate`` and
  ``sqrt(5.7735 |dyaw| / YAW_ACCEL)``. Yaw turns the short way. Completion is time-based; with
  ``tolerance`` the final setpoint is then held (phase ``"wait"``) until
  ``|vehicle_p_ned - target| <= tolerance`` or ``timeout`` s (then a warning and, unless the
  step's ``on_timeout`` is ``continue``, a ``timeout`` :class:`SequencerFailure`).
* ``hold``: every reference constant for ``duration`` s.
* ``ee_path``: phases ``transfer`` (min-jerk of the tool to ``standoff`` above the path start
  along the plane normal, the vehicle moving with it to keep ``posture_frd``), ``approach``
  (along -normal at ``approach_speed`` with smooth ramps, slowed to the touch speed in the band
  above the plane where the tool may touch (with the controller's touchdown model,
  :mod:`uam_fc.control.touchdown`), until ``in_contact``; if no contact
  by ``search_depth`` below the commanded plane: warning and ``contact_not_found`` failure,
  then ``retract``), ``contact``
  (the tool held, force 0, ``0.1`` s where the reference was when contact was reported: that
  normal height is the path's height), ``press`` (force 0 -> ``force``, quintic over ``force_ramp`` s), ``dwell``
  (``settle`` s), ``path`` (the chain of lines and arcs at ``speed``; the speed ramps up and
  down with a quintic velocity profile of peak acceleration ``accel`` at the path ends and at
  every corner, where the reference stops; junctions whose directions differ by less than
  ``CORNER_ANGLE`` rad are passed at speed), ``release`` (force -> 0), ``retract`` (min-jerk
  along +normal to ``max(w + retract, standoff)``), ``settle`` (everything held until
  ``|vehicle_p_ned - vehicle reference| <= release_tolerance`` or ``release_timeout`` s, then a
  warning and, as for ``wait``, a ``timeout`` failure; no wait without ``vehicle_p_ned``: the
  next step holds the tool body-fixed, so a vehicle that sank when the contact let
  go would lower it onto the surface again). ``in_contact`` is acted upon only during
  ``approach``; a later loss of contact does not stop the path (the force loop handles it).
  Path acceleration is discontinuous only where the curvature jumps (line <-> arc at speed).

Tool reference frames: the arm target is either body-fixed (``Reference.arm_frd``, FRD
relative to the vehicle CoM; the arm keeps the tool there whatever the vehicle does) or
world-fixed (``Reference.ee``, NED; the controller turns it into joint targets through the
measured vehicle pose). Exactly one is set. ``arm_move target_ned`` and ``ee_path`` make it
NED; ``arm_move target_frd``, ``takeoff``, ``goto`` and ``land`` make it FRD; ``hold`` keeps it.
Conversions happen at rest at a step start using the *reference* vehicle pose taken level
(roll = pitch = 0) at the reference yaw, so the tool reference is continuous in NED.

During ``ee_path`` the vehicle reference is the tool reference minus ``R_z(yaw) posture_frd``
(the tool position relative to the vehicle, FRD, level), so vehicle and tool move together
and the arm absorbs the vehicle's error.

The package's modules (everything other modules use is re-exported here):

* :mod:`~uam_fc.trajectory.reference`: the value types: :class:`StartState`, the
  :class:`Reference` of one instant (:class:`ArmTarget`, :class:`EeReference`), the
  :class:`SequencerStatus` and :class:`SequencerFailure`;
* :mod:`~uam_fc.trajectory.profiles`: 1-D min-jerk and ramp profiles
  (:func:`minjerk_duration`, :class:`RampProfile`, :data:`YAW_ACCEL`);
* :mod:`~uam_fc.trajectory.plane_path`: the timed chain of lines and arcs of an ``ee_path``
  (:class:`PlanePath`, :data:`CORNER_ANGLE`);
* :mod:`~uam_fc.trajectory.phases`: the phases a step is made of and their
  :class:`~uam_fc.trajectory.phases.PhaseSample`;
* :mod:`~uam_fc.trajectory.sequencer`: :class:`MissionSequencer`, :func:`nominal_duration`,
  :func:`mission_time_limit`, :data:`ABORT_RAMP_S`;
* :mod:`~uam_fc.trajectory.step_state`: the state each step starts from as far as the plan
  alone tells (:func:`step_states`, :class:`StepState`), by the rules the sequencer applies at
  a step start.
"""

from .plane_path import CORNER_ANGLE, PlanePath
from .profiles import YAW_ACCEL, RampProfile, minjerk_duration
from .reference import ArmTarget, EeReference, Reference, SequencerFailure, SequencerStatus, StartState
from .sequencer import ABORT_RAMP_S, MissionSequencer, mission_time_limit, nominal_duration
from .step_state import StepState, step_states

__all__ = [
    "StartState",
    "ArmTarget",
    "EeReference",
    "Reference",
    "SequencerStatus",
    "SequencerFailure",
    "MissionSequencer",
    "nominal_duration",
    "mission_time_limit",
    "StepState",
    "step_states",
    "PlanePath",
    "RampProfile",
    "minjerk_duration",
    "ABORT_RAMP_S",
    "CORNER_ANGLE",
    "YAW_ACCEL",
]
