"""Flight modes, arming and the land detector: what a ground station drives.

Pure and deterministic: no clocks, no I/O. :class:`Commander` is told, each time the onboard
loop needs setpoints, the controller time ``t_s``, a wall time ``wall_s`` (only the
offboard timeout counts it: a lockstep simulation that runs fast must not trip it) and a
:class:`NavInput` (the navigation estimate and the health of the links). It answers with
:class:`~uam_fc.flight_controller.Setpoints` and the
:class:`~uam_fc.trajectory.Reference` they come from (for the log). Requests
(:class:`ArmRequest`, :class:`Takeoff`, :class:`SetMode` ...) are protocol-neutral; the MAVLink
mapping (``MAV_CMD`` numbers, PX4 ``custom_mode``) is in :mod:`uam_fc.gcs`.

Modes: PX4's names and behaviour where we have the mode; the table is in ``docs/gcs.md``
("Heartbeat, modes, telemetry"). ``POSCTL``/``LOITER`` hold where entered (the current
reference when one is flying); ``TAKEOFF`` and ``RTL`` fly the plans of
:mod:`uam_fc.mode_plans`; ``LAND`` descends to the land detector (:class:`Descend`, the
failsafe's, is the same descent from the estimate with no horizontal position control and
the arm held: reference kind ``"failsafe"``); ``MISSION`` flies the current plan with
:class:`~uam_fc.trajectory.MissionSequencer` (armed; ``land`` steps as ``LAND``; then
``LOITER``); ``OFFBOARD`` follows the newest external setpoint, entered only with one younger
than ``offboard_timeout`` and left for ``LOITER`` when they stop that long (wall time).

Arming: refused unless the navigation filter runs, odometry is fresh, the arm link is up,
the vehicle is landed and no failsafe is active (``force`` skips the checks). Disarming
in the air is refused unless forced. Home is set at arming (position and yaw). Armed on
the ground without taking off for ``disarm_preflight`` s: disarm.

Land detector: armed, in a descending mode, vertical speed below ``LANDED_SPEED`` for
``LANDED_TIME`` s while the reference is more than ``LANDED_REF_GAP`` below the estimate
(the vehicle is pushing on the ground). The same detector ends a :class:`Descend`.
"""

from __future__ import annotations

import math

import numpy as np

from . import commander_types
from .commander_types import (
    ArmRequest,
    CommanderEvent,
    Descend,
    Disarm,
    Land,
    LandedState,
    Mode,
    NavInput,
    OffboardSetpoint,
    Reply,
    Result,
    ReturnToLaunch,
    SetMode,
    StartMission,
    Takeoff,
    ToolTarget,
)
from .control.contact_guard import REASON_TEXT
from .control.params import CommanderParams
from .flight_controller import Setpoints
from .land_detector import LANDED_REF_GAP, LANDED_SPEED, LANDED_TIME, Descent, LandDetector
from .messages import EndEffectorSetpoint, PositionSetpoint
from .mission import MissionPlan
from .mode_plans import rtl_plan, takeoff_plan
from .offboard_follow import OffboardFollower
from .trajectory import MissionSequencer, Reference, StartState

# the commander, and (re-exported) what it is told and answers and its land detector
__all__ = ["Commander", *commander_types.__all__, "LandDetector", "LANDED_SPEED", "LANDED_REF_GAP", "LANDED_TIME"]

_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


_ref = Reference.vehicle_only


# -- the commander ------------------------------------------------------------------
class Commander:
    """See the module docstring.

    Args:
        params: :class:`~uam_fc.control.params.CommanderParams` (replace with
            :meth:`set_params` at a tick boundary).
        mission: a plan to fly in ``MISSION`` mode (e.g. the YAML mission), or None.
        step_seq: for each plan step, the mission item it reports (default: the step index).
        landed: the vehicle starts on the ground (idle) or in the air.
        touchdown: the controller's touchdown model for the missions' contact approaches
            (:class:`~uam_fc.control.touchdown.TouchdownModel`), or None (one approach speed).
    """

    def __init__(
        self,
        params: CommanderParams,
        *,
        mission: MissionPlan | None = None,
        step_seq: tuple[int, ...] | None = None,
        landed: bool = True,
        touchdown=None,
    ) -> None:
        self.params = params
        self.touchdown = touchdown
        self.mode = Mode.LOITER
        self.armed = False
        self.landed = bool(landed)
        self.landed_state = LandedState.ON_GROUND if self.landed else LandedState.IN_AIR
        self.home_ned: tuple | None = None
        self.events: list[CommanderEvent] = []
        self.mission_current = 0  # item seq the mission is at (MISSION_CURRENT)
        self.mission_done = False
        self.warnings: list[str] = []
        self.failures: list = []  # SequencerFailure of the plans flown, beside their warnings
        self._plan = mission
        self._step_seq = step_seq
        self._first_step = 0  # plan step 0 is this step of the mission (MISSION_START p1)
        self._converter = None
        self._seq: MissionSequencer | None = None
        self._seq_t0 = 0.0
        self._last_step = -1
        self._descent: Descent | None = None
        self._hold: PositionSetpoint | None = None
        self._last_sp: PositionSetpoint | None = None
        self._offboard = OffboardFollower()
        self._tool: tuple | None = None  # (frame, p) target the GCS asked for, min-jerk state below
        self._tool_move: tuple | None = None  # (t0, p0, p1, duration, frame)
        self._armed_at = 0.0

    # -- configuration -----------------------------------------------------------
    def set_params(self, params: CommanderParams) -> None:
        self.params = params

    def set_mission(self, plan: MissionPlan | None, step_seq: tuple[int, ...] | None = None, converter=None) -> Reply:
        """Replace the mission. One being flown goes on; the new one is flown at the next
        mission start. ``converter(on_ground, p_ned) -> (plan, step_seq)``, pure, remakes the
        plan for the state the mission starts from (raises ValueError if it cannot be flown
        from there)."""
        self._plan, self._step_seq = plan, step_seq
        self._converter = converter
        if not (self.mode is Mode.MISSION and self._seq is not None):
            self._seq = None
            self.mission_current = 0
            self.mission_done = False
        return Reply(Result.ACCEPTED)

    def live_warnings(self) -> list[str]:
        """Warnings of the plan being flown (steps that timed out ...)."""
        return list(self._seq.status().warnings) if self._seq is not None else []

    def live_failures(self) -> list:
        """Failures (:class:`~uam_fc.trajectory.SequencerFailure`) of the plan being flown."""
        return list(self._seq.status().failures) if self._seq is not None else []

    @property
    def mission_total(self) -> int:
        if self._plan is None:
            return 0
        if self._step_seq:
            return max(self._step_seq) + 1
        return len(self._plan.steps)

    # -- requests ----------------------------------------------------------------
    def request(self, req, t_s: float, wall_s: float, nav: NavInput) -> Reply:
        """Apply a request; the reply is what the ground station is told."""
        if isinstance(req, ArmRequest):
            return self._arm(req, t_s, nav)
        if isinstance(req, Disarm):
            if not self.armed:
                return Reply(Result.ACCEPTED, "already disarmed")
            if not self.landed and not req.force:
                return Reply(Result.DENIED, "disarm refused: not landed (force to override)")
            self._disarm(t_s, "forced" if req.force and not self.landed else "")
            return Reply(Result.ACCEPTED)
        if isinstance(req, Takeoff):
            return self._takeoff(req, t_s, nav)
        if isinstance(req, Land):
            if not self.armed or self.landed:
                return Reply(Result.DENIED, "land refused: not flying")
            self._enter(Mode.LAND, t_s, nav)
            return Reply(Result.ACCEPTED)
        if isinstance(req, Descend):
            if not self.armed or self.landed:
                return Reply(Result.DENIED, "descend refused: not flying")
            self._enter(Mode.LAND, t_s, nav, descend=True)
            return Reply(Result.ACCEPTED)
        if isinstance(req, ReturnToLaunch):
            if not self.armed or self.landed:
                return Reply(Result.DENIED, "return refused: not flying")
            if self.home_ned is None:
                return Reply(Result.DENIED, "return refused: no home")
            self._enter(Mode.RTL, t_s, nav)
            return Reply(Result.ACCEPTED)
        if isinstance(req, StartMission):
            return self._set_mode(Mode.MISSION, t_s, wall_s, nav, first_step=req.first_step)
        if isinstance(req, SetMode):
            return self._set_mode(req.mode, t_s, wall_s, nav)
        if isinstance(req, ToolTarget):
            return self._tool_target(req, t_s, nav)
        return Reply(Result.FAILED, f"unknown request {type(req).__name__}")

    def offboard(self, sp: OffboardSetpoint, wall_s: float) -> None:
        """The newest offboard setpoint, received at ``wall_s``."""
        self._offboard.receive(sp, wall_s)

    def _offboard_fresh(self, wall_s: float) -> bool:
        return self._offboard.fresh(wall_s, self.params.offboard_timeout)

    def _arm(self, req: ArmRequest, t_s: float, nav: NavInput) -> Reply:
        if self.armed:
            return Reply(Result.ACCEPTED, "already armed")
        if not req.force:
            why = None
            if not nav.valid:
                why = "navigation not initialised"
            elif not nav.odometry_ok:
                why = "no odometry"
            elif not nav.arm_ok:
                why = "arm link down"
            elif nav.failsafe:
                why = "failsafe active"
            elif not self.landed:
                why = "not landed"
            elif self.mode is Mode.OFFBOARD and self._offboard.setpoint is None:
                why = "offboard mode without setpoints"
            elif self.mode in (Mode.LAND, Mode.RTL):
                why = f"mode {self.mode.value} is not armable"
            if why is not None:
                self._text(t_s, f"Arming denied: {why}", "critical")
                return Reply(Result.DENIED, f"pre-arm check failed: {why}")
        self.armed = True
        self._armed_at = t_s
        self.home_ned = tuple(float(v) for v in nav.p_ned)
        self._hold = PositionSetpoint(np.array(nav.p_ned, dtype=float), _ZERO3, _ZERO3, float(nav.yaw))
        self._last_sp = self._hold
        self._event(t_s, "armed")
        self._text(t_s, "Armed" + (" (forced)" if req.force else ""))
        if self.mode is Mode.MISSION:  # armed in mission mode: the mission starts
            self._start_mission(t_s, nav, 0)
        return Reply(Result.ACCEPTED)

    def _disarm(self, t_s: float, why: str = "") -> None:
        self.armed = False
        self._descent = None
        if self.mode is not Mode.MISSION:
            self._seq = None
        self._event(t_s, "disarmed")
        self._text(t_s, "Disarmed" + (f" ({why})" if why else ""))

    def _takeoff(self, req: Takeoff, t_s: float, nav: NavInput) -> Reply:
        if not self.armed:
            return Reply(Result.DENIED, "takeoff refused: disarmed")
        if not self.landed:
            return Reply(Result.DENIED, "takeoff refused: already flying")
        alt = self.params.takeoff_alt if req.altitude is None else float(req.altitude)
        if not (math.isfinite(alt) and 0.1 <= alt <= 100.0):
            return Reply(Result.FAILED, f"takeoff altitude {alt!r} m above home outside [0.1, 100]")
        self._enter(Mode.TAKEOFF, t_s, nav, altitude=alt, yaw=req.yaw)
        return Reply(Result.ACCEPTED)

    def _set_mode(self, mode: Mode, t_s: float, wall_s: float, nav: NavInput, first_step: int = 0) -> Reply:
        if mode is Mode.OFFBOARD and not self._offboard_fresh(wall_s):
            return Reply(Result.DENIED, "offboard refused: no recent setpoint")
        if mode is Mode.MISSION:
            if self._plan is None or not self._plan.steps:
                return Reply(Result.DENIED, "mission refused: no mission")
            if not 0 <= first_step < len(self._plan.steps):
                return Reply(Result.FAILED, f"mission start step {first_step} outside the mission")
        if mode in (Mode.LAND, Mode.RTL) and (not self.armed or self.landed):
            return Reply(Result.DENIED, f"{mode.value} refused: not flying")
        if mode is Mode.RTL and self.home_ned is None:
            return Reply(Result.DENIED, "return refused: no home")
        if mode is Mode.TAKEOFF:
            return self._takeoff(Takeoff(), t_s, nav)
        if mode is self.mode and mode is not Mode.MISSION:
            return Reply(Result.ACCEPTED)
        self._enter(mode, t_s, nav, first_step=first_step)
        return Reply(Result.ACCEPTED)

    def _tool_target(self, req: ToolTarget, t_s: float, nav: NavInput) -> Reply:
        if req.frame not in ("frd", "ned"):
            return Reply(Result.FAILED, f"tool frame {req.frame!r}: frd or ned")
        p = tuple(float(v) for v in req.p)
        if len(p) != 3 or not all(math.isfinite(v) for v in p):
            return Reply(Result.FAILED, "tool target must be 3 finite numbers")
        speed = self.params.arm_speed if req.speed is None else float(req.speed)
        if not (math.isfinite(speed) and 0.0 < speed <= 1.0):
            return Reply(Result.FAILED, f"tool speed {speed!r} m/s outside (0, 1]")
        if self.mode is Mode.MISSION and self._seq is not None:
            return Reply(Result.DENIED, "tool target refused: a mission commands the arm")
        # Start from where the tool is now, in the target's frame.
        c, s = math.cos(nav.yaw), math.sin(nav.yaw)
        tool = nav.tool_frd
        if self._tool is not None and self._tool[0] == req.frame:
            p0 = self._tool_now(t_s)
        elif req.frame == "frd":
            p0 = tuple(tool)
        else:  # level-yaw approximation of the tool in NED, as the sequencer does
            p0 = (
                nav.p_ned[0] + c * tool[0] - s * tool[1],
                nav.p_ned[1] + s * tool[0] + c * tool[1],
                nav.p_ned[2] + tool[2],
            )
        d = math.dist(p0, p)
        duration = max(1.875 * d / speed, 0.2)
        self._tool_move = (t_s, p0, p, duration, req.frame)
        self._tool = (req.frame, p)
        return Reply(Result.ACCEPTED)

    def _tool_now(self, t: float) -> tuple:
        t0, p0, p1, T, _ = self._tool_move
        x = min(max((t - t0) / T, 0.0), 1.0)
        s = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)
        return tuple(a + s * (b - a) for a, b in zip(p0, p1))

    # -- mode transitions ----------------------------------------------------------
    def _enter(
        self,
        mode: Mode,
        t_s: float,
        nav: NavInput,
        *,
        altitude: float | None = None,
        yaw: float | None = None,
        first_step: int = 0,
        descend: bool = False,
    ) -> None:
        prev = self.mode
        self.mode = mode
        self._descent = None
        base = self._last_sp if self._last_sp is not None and self.armed and not self.landed else None
        p = np.array(base.p_ned if base is not None else nav.p_ned, dtype=float)
        yaw_now = float(base.yaw) if base is not None else float(nav.yaw)
        if mode in (Mode.LOITER, Mode.POSCTL):
            self._hold = PositionSetpoint(p, _ZERO3, _ZERO3, yaw_now)
            self._seq = None
        elif mode is Mode.TAKEOFF:
            home_z = self.home_ned[2] if self.home_ned is not None else p[2]
            self._run_plan(takeoff_plan(self.params, p, home_z, altitude, yaw), t_s, p, yaw_now, nav)
            self.landed = False
            self.landed_state = LandedState.TAKEOFF
        elif mode is Mode.LAND:
            self._seq = None
            if descend:  # from the estimate, the arm held
                self._tool = self._tool_move = None
                self._descent = Descent(
                    t_s,
                    float(nav.p_ned[2]),
                    float(nav.p_ned[0]),
                    float(nav.p_ned[1]),
                    float(nav.yaw),
                    self.params.land_speed,
                    follow_xy=True,
                    kind="failsafe",
                )
            else:
                self._descent = Descent(t_s, float(p[2]), float(p[0]), float(p[1]), yaw_now, self.params.land_speed)
            self.landed_state = LandedState.LANDING
        elif mode is Mode.RTL:
            self._run_plan(rtl_plan(self.params, p, self.home_ned), t_s, p, yaw_now, nav)
        elif mode is Mode.MISSION:
            self.mission_done = False
            self._seq = None
            if self.armed and self._start_mission(t_s, nav, first_step).result is not Result.ACCEPTED:
                self.mode = prev if prev is not Mode.MISSION else Mode.LOITER
                return
        elif mode is Mode.OFFBOARD:
            self._seq = None
            self._offboard.enter(p)
            self._hold = PositionSetpoint(p, _ZERO3, _ZERO3, yaw_now)
        if prev is not mode:
            self._event(t_s, "mode", mode.value)
            self._text(t_s, f"Mode: {mode.value}")

    def _run_plan(self, plan: MissionPlan, t_s: float, p: np.ndarray, yaw: float, nav: NavInput) -> None:
        self._seq = MissionSequencer(
            plan,
            StartState(np.array(p, dtype=float), float(yaw), np.array(nav.tool_frd, dtype=float)),
            self.touchdown,
        )
        self._seq_t0 = t_s
        self._last_step = -1

    def _start_mission(self, t_s: float, nav: NavInput, first_step: int) -> Reply:
        base = self._last_sp if self._last_sp is not None and not self.landed else None
        p = np.array(base.p_ned if base is not None else nav.p_ned, dtype=float)
        if self._converter is not None:
            try:
                self._plan, self._step_seq = self._converter(self.landed, tuple(p))
            except ValueError as exc:
                self._text(t_s, f"Mission refused: {exc}", "critical")
                self._seq = None
                return Reply(Result.DENIED, f"mission cannot be flown from here: {exc}")
        plan = self._plan
        if first_step:
            plan = MissionPlan(plan.name, plan.description, plan.start, plan.vehicle_path, plan.steps[first_step:])
        yaw = float(base.yaw) if base is not None else float(nav.yaw)
        self._run_plan(plan, t_s, p, yaw, nav)
        self._first_step = first_step
        self._tool = self._tool_move = None
        self.mission_current = self._seq_of(0)
        self.mission_done = False
        if plan.steps and plan.steps[0].type == "takeoff" and self.landed:
            self.landed = False
            self.landed_state = LandedState.TAKEOFF
        self._text(t_s, f"Mission started ({self.mission_total} items)")
        return Reply(Result.ACCEPTED)

    def _seq_of(self, step: int) -> int:
        step += self._first_step
        if self._step_seq:
            return self._step_seq[min(step, len(self._step_seq) - 1)]
        return step

    # -- every setpoint tick -------------------------------------------------------
    def update(self, t_s: float, wall_s: float, nav: NavInput) -> tuple[Setpoints, Reference]:
        """Setpoints for this tick and the reference they come from."""
        cp = self.params
        if self.home_ned is None and nav.valid:  # as PX4: home at the first position, again at arming
            self.home_ned = tuple(float(v) for v in nav.p_ned)
        if not self.armed:
            sp = (
                self._hold
                if self._hold is not None
                else PositionSetpoint(np.array(nav.p_ned, dtype=float), _ZERO3, _ZERO3, nav.yaw)
            )
            return Setpoints(vehicle=sp, armed=False), _ref(t_s, sp, "idle", "disarmed")
        if (
            self.landed
            and self.mode not in (Mode.TAKEOFF, Mode.MISSION)
            and cp.disarm_preflight > 0.0
            and self._descent is None
            and t_s - self._armed_at > cp.disarm_preflight
        ):
            self._disarm(t_s, f"no takeoff within {cp.disarm_preflight:g} s")
            return self.update(t_s, wall_s, nav)
        mode = self.mode
        if mode is Mode.OFFBOARD and not self._offboard_fresh(wall_s):
            self._text(t_s, f"Offboard setpoints lost for {cp.offboard_timeout:g} s: holding", "warning")
            self._enter(Mode.LOITER, t_s, nav)
            mode = Mode.LOITER
        ref: Reference
        if self._descent is not None:
            ref = self._update_descent(t_s, nav)
        elif mode in (Mode.LOITER, Mode.POSCTL):
            ref = _ref(t_s, self._hold, "hold")
        elif mode is Mode.OFFBOARD:
            ref = self._update_offboard(t_s)
        elif self._seq is not None:
            ref = self._update_plan(t_s, nav)
        else:  # mission mode, armed, nothing to fly: hold
            if self._hold is None:
                self._hold = PositionSetpoint(np.array(nav.p_ned, dtype=float), _ZERO3, _ZERO3, nav.yaw)
            ref = _ref(t_s, self._hold, "hold")
        self._last_sp = ref.vehicle
        if self.landed and self._descent is not None and self._descent.t_landed is not None:
            return Setpoints(vehicle=ref.vehicle, armed=False), ref  # motors idle until disarmed
        return self._with_tool(t_s, ref), ref

    def _with_tool(self, t_s: float, ref: Reference) -> Setpoints:
        """The setpoints of ``ref``, with the ground station's tool target in place of the
        mission's outside a mission."""
        if self._tool is not None and (self._seq is None or self.mode is not Mode.MISSION):
            p = np.array(self._tool_now(t_s))
            if self._tool[0] == "frd":
                return Setpoints(vehicle=ref.vehicle, arm_frd=p, contact=ref.contact, armed=True, task=ref.task)
            return Setpoints(
                vehicle=ref.vehicle, ee=EndEffectorSetpoint(p, _ZERO3), contact=ref.contact, armed=True, task=ref.task
            )
        return Setpoints.from_reference(ref)

    def _update_plan(self, t_s: float, nav: NavInput) -> Reference:
        seq = self._seq
        n_aborts = len(seq.status().aborts) if nav.guard_abort is not None else 0
        ref = seq.reference(
            t_s - self._seq_t0,
            in_contact=nav.in_contact,
            vehicle_p_ned=nav.p_ned if nav.valid else None,
            path_rate=nav.path_rate,
            abort=nav.guard_abort,
        )
        if nav.guard_abort is not None and len(seq.status().aborts) > n_aborts:
            _, step, reason = seq.status().aborts[-1]
            self._text(
                t_s,
                f"Contact aborted ({REASON_TEXT.get(reason, reason)}) in mission item {self._seq_of(step)}: retracting",
                "warning",
            )
        mode = self.mode
        if ref.step_index != self._last_step:
            if mode is Mode.MISSION and self._last_step >= 0:
                self._reached(t_s, self._last_step, ref.step_index)
            self._last_step = ref.step_index
            if mode is Mode.MISSION:
                self.mission_current = self._seq_of(max(ref.step_index, 0))
        if mode is Mode.TAKEOFF and self.landed_state is LandedState.TAKEOFF and ref.step_index >= 0:
            if nav.p_ned[2] < (self.home_ned[2] if self.home_ned else 0.0) - 0.1:
                self.landed_state = LandedState.IN_AIR
        if ref.step_type == "land" and mode is Mode.MISSION:
            # Missions land like LAND does: descend until the detector fires.
            v = ref.vehicle
            self._descent = Descent(
                t_s, float(v.p_ned[2]), float(v.p_ned[0]), float(v.p_ned[1]), float(v.yaw), self.params.land_speed
            )
            self.landed_state = LandedState.LANDING
            return self._update_descent(t_s, nav)
        if ref.done:
            st = self._seq.status()
            for w in st.warnings:
                if w not in self.warnings:
                    self.warnings.append(w)
            self.failures += [f for f in st.failures if f not in self.failures]
            hold = PositionSetpoint(np.array(ref.vehicle.p_ned, dtype=float), _ZERO3, _ZERO3, float(ref.vehicle.yaw))
            self._seq = None
            if mode is Mode.MISSION:
                self._reached(t_s, self._last_step, None)
                self.mission_done = True
                self._event(t_s, "mission_done")
                self._text(t_s, "Mission finished: holding")
                self._enter(Mode.LOITER, t_s, nav)
                self._hold = hold
            elif mode is Mode.TAKEOFF:
                self.landed_state = LandedState.IN_AIR
                self._text(t_s, "Takeoff done: holding")
                self._enter(Mode.LOITER, t_s, nav)
                self._hold = hold
            elif mode is Mode.RTL:
                self._descent = Descent(
                    t_s,
                    float(hold.p_ned[2]),
                    float(hold.p_ned[0]),
                    float(hold.p_ned[1]),
                    float(hold.yaw),
                    self.params.land_speed,
                )
                self.landed_state = LandedState.LANDING
                return self._update_descent(t_s, nav)
            return _ref(t_s, hold, "hold")
        return ref

    def _reached(self, t_s: float, step: int, next_step: int | None) -> None:
        seq = self._seq_of(step)
        nxt = None if next_step is None else self._seq_of(next_step)
        if nxt != seq:
            self.events.append(CommanderEvent(t_s, "item_reached", seq=seq))

    def _update_descent(self, t_s: float, nav: NavInput) -> Reference:
        d = self._descent
        sp = d.setpoint(t_s, nav)
        if d.t_landed is None:
            if d.detector.update(t_s, nav.p_ned[2], nav.v_ned[2], float(sp.p_ned[2])):
                d.t_landed = t_s
                self.landed = True
                self.landed_state = LandedState.ON_GROUND
                self._event(t_s, "landed")
                self._text(t_s, "Landing detected")
                if self.mode is Mode.MISSION:
                    self._reached(t_s, self._last_step, None)
                    self.mission_done = True
                    self._seq = None
                    self._event(t_s, "mission_done")
        elif self.params.disarm_land > 0.0 and t_s - d.t_landed >= self.params.disarm_land:
            self._disarm(t_s, "landed")
            self._hold = PositionSetpoint(np.array(nav.p_ned, dtype=float), _ZERO3, _ZERO3, float(nav.yaw))
            if self.mode is not Mode.MISSION:
                self.mode = Mode.LOITER
                self._event(t_s, "mode", Mode.LOITER.value)
        return _ref(t_s, sp, d.kind or self.mode.value, "landed" if d.t_landed is not None else "descend")

    def _update_offboard(self, t_s: float) -> Reference:
        p, v, a, yaw = self._offboard.step(t_s, self._hold.yaw)
        self._hold = PositionSetpoint(p, _ZERO3, _ZERO3, yaw)
        return _ref(t_s, PositionSetpoint(p, v, a, yaw), "offboard")

    # -- events ----------------------------------------------------------------------
    def _event(self, t_s: float, kind: str, text: str = "") -> None:
        self.events.append(CommanderEvent(t_s, kind, text))

    def _text(self, t_s: float, text: str, severity: str = "info") -> None:
        self.events.append(CommanderEvent(t_s, "statustext", text, severity))

    def take_events(self) -> list[CommanderEvent]:
        ev, self.events = self.events, []
        return ev
