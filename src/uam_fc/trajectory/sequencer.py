"""The mission sequencer: :class:`MissionSequencer` runs a :class:`~uam_fc.mission.MissionPlan`
step by step and phase by phase and gives the references of each instant; what it does is
described in :mod:`uam_fc.trajectory`.

It holds the state at the last step or phase boundary (the vehicle reference, its yaw and the
tool reference in its frame), builds each step's phases (:mod:`uam_fc.trajectory.phases`) from
it, and on every call samples the current phase and turns the sample into a
:class:`~uam_fc.trajectory.reference.Reference`. Events (contact, arrival within a tolerance,
a contact guard abort) take the time of the call that reports them. The rules for where a
takeoff, goto, land or ``ee_path`` takes the references, and for the tool's body-fixed form,
are those of :mod:`uam_fc.trajectory.step_state`, whose
:func:`~uam_fc.trajectory.step_state.step_states` applies them to a plan without flying it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..messages import ContactSetpoint, ContactTask, PositionSetpoint
from ..mission import (
    DEFAULTS,
    ArmMoveStep,
    EePathStep,
    GotoStep,
    HoldStep,
    LandStep,
    MissionPlan,
    TakeoffStep,
)
from ..vectors import add3, dist3, rz, sub3, wrap_angle
from .phases import Blend, OnPlane, PhaseSample, TurnBlend, const_uvw, slowed_sample, turn_duration, w_profile
from .plane_path import PlanePath
from .profiles import YAW_ACCEL, TwoSpeedProfile, minjerk_1d, minjerk_duration
from .reference import ArmTarget, EeReference, Reference, SequencerFailure, SequencerStatus, StartState
from .step_state import body_fixed_tool, ee_path_pose, vehicle_move_end

_STOP_MIN = 0.1  # s, the contact phase: the tool held where contact was reported, force 0
ABORT_RAMP_S = 0.2  # s, force ramp to 0 after the contact guard trips (the controller's default)


@dataclass(frozen=True, slots=True)
class _EePathState:
    """What the phases of the current ``ee_path`` step share, fixed when it starts: the step,
    the path start ``(start_u, start_v)`` in plane coordinates (m), the tool's offset from the
    vehicle ``offset_ned`` (the step's posture turned to its heading, level; m) and that
    heading ``yaw`` (rad)."""

    step: EePathStep
    start_u: float
    start_v: float
    offset_ned: tuple[float, float, float]
    yaw: float


class MissionSequencer:
    """Runs a mission plan: ``reference(t_s, ...)`` -> :class:`Reference`.

    Construct with the plan and the :class:`StartState` measured at t = 0. Call
    :meth:`reference` with non-decreasing mission times; it advances through steps and
    phases (see :mod:`uam_fc.trajectory`). :meth:`status` reports internals; :meth:`reset`
    restarts the mission (optionally from a new start state).
    """

    def __init__(self, plan: MissionPlan, start: StartState, touchdown=None):
        """``touchdown``: the controller's touchdown model
        (:class:`uam_fc.control.touchdown.TouchdownModel`, its ``approach(force_n, v_fast,
        k_max) -> (band_m, v_touch)``): the approach slows to ``v_touch`` ``band_m`` above the
        commanded plane; None: it keeps ``approach_speed`` to the end."""
        self.plan = plan
        self._touchdown = touchdown
        ground = plan.start == "ground"
        for i, step in enumerate(plan.steps):
            if isinstance(step, TakeoffStep):
                ground = True
            if isinstance(step, LandStep) and step.ground_z is None and not ground:
                raise ValueError(f"steps[{i}] (land): no takeoff precedes it and no ground_z is given")
        self.reset(start)

    # -- lifecycle ------------------------------------------------------------------
    def reset(self, start: StartState | None = None) -> None:
        """Restart at t = 0 from ``start`` (default: the previous start state)."""
        if start is not None:
            p = np.asarray(start.p_ned, dtype=float)
            tool = np.asarray(start.tool_frd, dtype=float)
            if p.shape != (3,) or tool.shape != (3,) or not (np.all(np.isfinite(p)) and np.all(np.isfinite(tool))):
                raise ValueError(
                    f"start state must hold finite 3-vectors, got p_ned={start.p_ned!r}, tool_frd={start.tool_frd!r}"
                )
            if not math.isfinite(float(start.yaw)):
                raise ValueError(f"start yaw must be finite, got {start.yaw!r}")
            self._start = start
        s = self._start
        self._veh = tuple(float(x) for x in s.p_ned)
        self._yaw = wrap_angle(float(s.yaw))
        self._frame = "frd"
        self._tool = tuple(float(x) for x in s.tool_frd)
        self._ground_z = self._veh[2]
        self._warnings: list[str] = []
        self._failures: list[SequencerFailure] = []
        self._t_last = 0.0
        self._contact_s = None
        self._index = -1
        self._step_t0 = 0.0
        self._wait_tol = None
        self._aborts: list[tuple[float, int, str]] = []
        self._after_abort = None  # what follows the aborted step: "continue" | "hold" | "land"
        self._landing = False  # the land an abort with on_abort: land started
        self._ee: _EePathState | None = None  # set at each ee_path start
        self._start_step(0, 0.0)

    def status(self) -> SequencerStatus:
        return SequencerStatus(
            step_index=self._ref_index(),
            step_type=self._ref_type(),
            phase=self._phase.name,
            step_start_s=self._step_t0,
            phase_start_s=self._phase_t0,
            contact_s=self._contact_s,
            done=self._index >= len(self.plan.steps),
            warnings=tuple(self._warnings),
            aborts=tuple(self._aborts),
            failures=tuple(self._failures),
        )

    @property
    def done(self) -> bool:
        return self._index >= len(self.plan.steps)

    # -- main entry -----------------------------------------------------------------
    def reference(
        self,
        t_s: float,
        *,
        in_contact: bool = False,
        vehicle_p_ned=None,
        path_rate: float = 1.0,
        abort: tuple[int, str] | None = None,
    ) -> Reference:
        """References at mission time ``t_s`` (s, >= 0, non-decreasing between calls).

        ``in_contact``: the tool touches a surface (acted upon during ``ee_path`` approach);
        ``vehicle_p_ned`` (3,) measured CoM position, m (only steps with ``tolerance``).
        ``path_rate`` (0..1): how fast an ``ee_path``'s ``path`` phase advances since the last
        call (1: as planned; the controller lowers it when the yaw runs out, see
        ``FlightController.path_rate``): its clock runs at that rate and its velocity and
        acceleration references scale with it. ``abort``: ``(step, reason)``, the contact
        guard of the controller tripped while watching step ``step`` (its
        ``ContactTask.step``) for ``reason`` (``uam_fc.control.contact_guard.REASONS``): if
        that is the current step, the ``ee_path`` lets go (force to 0 in :data:`ABORT_RAMP_S`), retracts along the
        normal to its standoff, settles and skips the rest of its path; then the mission
        goes on as the step's ``on_abort`` says. Ignored outside an ``ee_path`` step and after
        the step's first abort.
        """
        t = float(t_s)
        if not math.isfinite(t) or t < 0.0:
            raise ValueError(f"t_s must be finite and >= 0, got {t_s!r}")
        if t < self._t_last:
            raise ValueError(f"t_s must not decrease: got {t} after {self._t_last}")
        dt = t - self._t_last
        self._t_last = t
        if abort is not None and abort[0] == self._index:
            self._abort(t, str(abort[1]))
        slowed = self._phase.name == "path" and path_rate < 1.0
        if slowed:
            path_rate = max(0.0, float(path_rate)) if math.isfinite(path_rate) else 0.0
            self._phase_t0 += (1.0 - path_rate) * dt  # the path's clock runs at path_rate
        while True:
            ph, t0 = self._phase, self._phase_t0
            tau = t - t0
            if ph.name == "approach":
                if in_contact:
                    self._on_contact(t, min(tau, ph.duration))
                    continue
                if tau >= ph.duration:
                    self._approach_failed(t0 + ph.duration)
                    continue
                break
            if ph.name in ("settle", "wait"):
                # waiting for the vehicle: after an ee_path's retract (settle: back at its
                # reference; without a measured position there is nothing to wait for) or at
                # the end of a step with a tolerance (wait)
                if ph.name == "settle":
                    tol, fail = self._ee.step.release_tolerance, self._ee.step.on_timeout != "continue"
                    arrived = vehicle_p_ned is None or dist3(vehicle_p_ned, self._veh) <= tol
                else:
                    arrived = vehicle_p_ned is not None and dist3(vehicle_p_ned, self._wait_target) <= self._wait_tol
                    fail = self._wait_fail
                if arrived:
                    self._end_step(t)
                    continue
                if tau >= ph.duration:
                    what = (
                        f"vehicle not within {tol} m of its reference {ph.duration} s after the retract"
                        if ph.name == "settle"
                        else f"not within {self._wait_tol} m of {list(self._wait_target)} "
                        f"{ph.duration} s after its profile ended"
                    )
                    self._warnings.append(f"{self._label()}: {what}; continuing")
                    if fail:
                        self._failures.append(
                            SequencerFailure("timeout", t0 + ph.duration, self._index, f"{self._label()}: {what}")
                        )
                    self._end_step(t0 + ph.duration)
                    continue
                break
            if ph.duration is not None and tau >= ph.duration:
                self._end_phase(t0 + ph.duration)
                continue
            break
        smp = ph.sample(tau)
        if slowed and ph.name == "path":
            smp = slowed_sample(smp, path_rate)
        return self._make_reference(t, smp)

    # -- helpers ---------------------------------------------------------------------
    def _label(self) -> str:
        return f"steps[{self._index}] ({self.plan.steps[self._index].type})"

    def _ref_index(self) -> int:
        return min(self._index, len(self.plan.steps) - 1)

    def _ref_type(self) -> str:
        if self._landing and self._index < len(self.plan.steps):
            return "land"
        return self.plan.steps[self._ref_index()].type

    def _make_reference(self, t: float, smp: PhaseSample) -> Reference:
        ph = self._phase
        vehicle = PositionSetpoint(
            np.array(smp.vehicle_p_ned), np.array(smp.vehicle_v_ned), np.array(smp.vehicle_a_ned), float(smp.yaw)
        )
        if ph.frame == "frd":
            arm, ee = ArmTarget(np.array(smp.tool_p), np.array(smp.tool_v), np.array(smp.tool_a)), None
        else:
            arm, ee = None, EeReference(np.array(smp.tool_p), np.array(smp.tool_v), np.array(smp.tool_a))
        force = smp.force_n
        contact = None if force is None else ContactSetpoint(ph.normal, float(force))
        done = self._index >= len(self.plan.steps)
        task = None
        if not done and not self._landing:
            step = self.plan.steps[self._index]
            if isinstance(step, EePathStep):
                task = ContactTask(self._index, float(step.force))
        return Reference(
            t_s=t,
            step_index=self._ref_index(),
            step_type=self._ref_type(),
            phase=ph.name,
            vehicle=vehicle,
            yaw_rate=float(smp.yaw_rate),
            arm_frd=arm,
            ee=ee,
            contact=contact,
            ee_tracking=ee is not None,
            done=done,
            task=task,
        )

    def _set_phase(self, phase, t0: float) -> None:
        self._phase, self._phase_t0 = phase, t0

    def _rest_from_phase(self, tau) -> None:
        """Take the rest state (end of the current phase) as the new step-boundary state."""
        smp = self._phase.sample(tau)
        self._veh, self._yaw, self._tool, self._frame = smp.vehicle_p_ned, smp.yaw, smp.tool_p, self._phase.frame

    def _tool_frd(self) -> tuple:
        return body_fixed_tool(self._frame, self._tool, self._veh, self._yaw)

    def _tool_ned(self) -> tuple:
        if self._frame == "ned":
            return self._tool
        return add3(self._veh, rz(self._yaw, self._tool))

    def _hold_phase(self, name, duration, force=None, normal=None):
        return Blend(
            name,
            duration,
            self._veh,
            self._veh,
            self._yaw,
            self._yaw,
            self._frame,
            self._tool,
            self._tool,
            force,
            force,
            normal,
        )

    # -- step transitions -------------------------------------------------------------
    def _end_phase(self, t_end: float) -> None:
        """The current fixed-duration phase ended at ``t_end``: next phase or next step."""
        ph = self._phase
        nxt = self._pending.pop(0) if self._pending else None
        if nxt is None:
            self._rest_from_phase(ph.duration if ph.duration is not None else 0.0)
            if ph.name == "move" and self._wait_tol is not None:
                self._set_phase(self._hold_phase("wait", self._wait_timeout), t_end)
                return
            if ph.name == "retract":
                self._set_phase(self._hold_phase("settle", self._ee.step.release_timeout), t_end)
                return
            self._end_step(t_end)
            return
        if callable(nxt):
            self._rest_from_phase(ph.duration)
            nxt = nxt()
        self._set_phase(nxt, t_end)

    def _end_step(self, t_end: float) -> None:
        after, self._after_abort = self._after_abort, None
        if self._landing:  # the abort's land is down: the mission ends
            self._landing = False
            self._start_step(len(self.plan.steps), t_end)
        elif after == "hold":
            self._set_phase(self._hold_phase("aborted", None), t_end)
        elif after == "land":
            self._landing = True
            step = LandStep(
                DEFAULTS["land.speed"], None, DEFAULTS["vehicle.accel"], None, None, DEFAULTS["settle.timeout"]
            )
            self._pending = []
            self._wait_tol = None
            self._start_vehicle_move(step, t_end)
        else:
            self._start_step(self._index + 1, t_end)

    def _abort(self, t: float, reason: str) -> None:
        """The contact guard tripped: let go where the tool is now, retract, settle, skip."""
        if self._index >= len(self.plan.steps) or self._landing or self._after_abort is not None:
            return
        step = self.plan.steps[self._index]
        ph = self._phase
        if not isinstance(step, EePathStep) or ph.name in ("retract", "settle", "aborted"):
            return
        smp = ph.sample(max(0.0, t - self._phase_t0))
        tool, force = smp.tool_p, smp.force_n
        self._veh, self._yaw, self._tool, self._frame = smp.vehicle_p_ned, smp.yaw, tool, "ned"
        u, v, w = (float(c) for c in step.plane.coords(tool))
        self._aborts.append((t, self._index, reason))
        self._warnings.append(
            f"{self._label()}: contact guard tripped ({reason}) at t = {t:.2f} s; "
            "letting go, retracting and skipping the rest of the path"
        )
        self._after_abort = step.on_abort
        e = self._ee
        let_go = OnPlane(
            "abort",
            ABORT_RAMP_S if force is not None else 0.0,
            step.plane,
            e.offset_ned,
            e.yaw,
            const_uvw(u, v, w),
            force=None if force is None else (float(force), 0.0, ABORT_RAMP_S),
        )
        self._set_phase(let_go, t)
        self._pending = [lambda: self._retract_phase((u, v), w)]

    def _start_step(self, i: int, t0: float) -> None:
        self._index, self._step_t0 = i, t0
        self._pending = []
        self._wait_tol = None
        self._contact_s = None
        steps = self.plan.steps
        if i >= len(steps):
            self._set_phase(self._hold_phase("done", None), t0)
            return
        step = steps[i]
        if isinstance(step, HoldStep):
            self._set_phase(self._hold_phase("hold", step.duration), t0)
        elif isinstance(step, (TakeoffStep, GotoStep, LandStep)):
            self._start_vehicle_move(step, t0)
        elif isinstance(step, ArmMoveStep):
            self._start_arm_move(step, t0)
        elif isinstance(step, EePathStep):
            self._start_ee_path(step, t0)
        else:  # pragma: no cover - the loader only produces the types above
            raise TypeError(f"unknown step {step!r}")

    def _start_vehicle_move(self, step, t0: float) -> None:
        tool = self._tool_frd()  # the arm rides with the vehicle while it flies
        self._frame, self._tool = "frd", tool
        p0, yaw0 = self._veh, self._yaw
        p1, yaw1, self._ground_z = vehicle_move_end(step, p0, yaw0, self._ground_z)
        if step.duration is not None:
            T = step.duration
        else:
            T = minjerk_duration(dist3(p0, p1), step.speed, step.accel)
            if yaw1 != yaw0:
                dyaw = wrap_angle(yaw1 - yaw0)
                T = max(T, minjerk_duration(dyaw, step.yaw_rate, YAW_ACCEL))
        self._set_phase(Blend("move", T, p0, p1, yaw0, yaw1, "frd", tool, tool), t0)
        if step.tolerance is not None:
            self._wait_tol, self._wait_timeout, self._wait_target = step.tolerance, step.timeout, p1
            self._wait_fail = step.on_timeout != "continue"

    def _start_arm_move(self, step: ArmMoveStep, t0: float) -> None:
        if step.target_frd is not None:
            frame, p0, p1 = "frd", self._tool_frd(), tuple(float(x) for x in step.target_frd)
        else:
            frame, p0, p1 = "ned", self._tool_ned(), tuple(float(x) for x in step.target_ned)
        T = step.duration if step.duration is not None else minjerk_duration(dist3(p0, p1), step.speed, step.accel)
        self._set_phase(Blend("move", T, self._veh, self._veh, self._yaw, self._yaw, frame, p0, p1), t0)

    def _start_ee_path(self, step: EePathStep, t0: float) -> None:
        P = step.plane
        yaw0 = self._yaw
        posture0 = self._tool_frd()
        # The step's heading: given, or the one that puts the normal force in the arm's plane
        # (a level surface keeps yaw0 itself, so its references are those of a fixed heading,
        # dyaw 0.0).
        yaw, posture1 = ee_path_pose(step, yaw0, posture0)
        dyaw = wrap_angle(yaw - yaw0)
        tool0 = self._tool_ned()
        if step.start_uv is not None:
            su, sv = float(step.start_uv[0]), float(step.start_uv[1])
        else:
            c = P.coords(tool0)
            su, sv = float(c[0]), float(c[1])
        tool1 = tuple(float(x) for x in P.to_ned(su, sv, step.standoff))
        offset = rz(yaw, posture1)
        veh1 = sub3(tool1, offset)
        vs, va = step.transfer_speed, step.accel
        T = max(
            minjerk_duration(dist3(tool0, tool1), vs, va),
            minjerk_duration(dist3(self._veh, veh1), vs, va),
            minjerk_duration(dist3(posture0, posture1), vs, va),
        )
        self._ee = _EePathState(step, su, sv, offset, yaw)
        if dyaw == 0.0:
            transfer = Blend("transfer", T, self._veh, veh1, yaw, yaw, "ned", tool0, tool1)
        else:
            T = max(T, turn_duration(posture0, posture1, dyaw, vs, va))
            transfer = TurnBlend("transfer", T, self._veh, veh1, yaw0, yaw, tool0, tool1, posture0, posture1)
        self._set_phase(transfer, t0)
        self._pending = [self._approach_phase]

    def _approach_phase(self):
        e = self._ee
        step = e.step
        v_fast = step.approach_speed
        band, v_touch = (
            (0.0, v_fast)
            if self._touchdown is None
            else self._touchdown.approach(step.force, v_fast, step.max_stiffness)
        )
        w0 = step.standoff
        prof = TwoSpeedProfile(w0 + step.search_depth, w0 - band, v_fast, v_touch, step.accel)

        def w_of(tau):
            s, sd, sdd = prof.sample(tau)
            return w0 - s, -sd, -sdd

        return OnPlane(
            "approach", prof.duration, step.plane, e.offset_ned, e.yaw, w_profile(e.start_u, e.start_v, w_of)
        )

    def _on_contact(self, t: float, tau: float) -> None:
        e = self._ee
        step = e.step
        self._contact_s = t
        # The tool reference stops at once where it is: a stop that eases out keeps pushing
        # into a surface already touched (half the approach speed times the stop's duration).
        (_, _, w_stop), _, _ = self._phase.profile(tau)
        T = _STOP_MIN
        u, v, P, off, yaw = e.start_u, e.start_v, step.plane, e.offset_ned, e.yaw
        F = step.force
        self._set_phase(OnPlane("contact", T, P, off, yaw, const_uvw(u, v, w_stop), force=0.0), t)
        path = PlanePath(step.segments, (u, v), step.speed, step.accel)
        end_uv = path.sample(path.duration)[0]

        def path_profile(tau):
            (pu, pv), (du, dv), (ddu, ddv) = path.sample(tau)
            return (pu, pv, w_stop), (du, dv, 0.0), (ddu, ddv, 0.0)

        self._pending = [
            OnPlane("press", step.force_ramp, P, off, yaw, const_uvw(u, v, w_stop), force=(0.0, F, step.force_ramp)),
            OnPlane("dwell", step.settle, P, off, yaw, const_uvw(u, v, w_stop), force=F),
            OnPlane("path", path.duration, P, off, yaw, path_profile, force=F),
            OnPlane(
                "release",
                step.force_ramp,
                P,
                off,
                yaw,
                const_uvw(end_uv[0], end_uv[1], w_stop),
                force=(F, 0.0, step.force_ramp),
            ),
            lambda: self._retract_phase(end_uv, w_stop),
        ]

    def _approach_failed(self, t_end: float) -> None:
        e = self._ee
        step = e.step
        what = f"{self._label()}: no contact within {step.search_depth} m past the commanded plane"
        self._warnings.append(f"{what}; skipping the path and retracting")
        self._failures.append(SequencerFailure("contact_not_found", t_end, self._index, what))
        w_end = -step.search_depth
        self._rest_from_phase(self._phase.duration)
        self._pending = []
        self._set_phase(self._retract_phase((e.start_u, e.start_v), w_end), t_end)

    def _retract_phase(self, uv, w_end):
        e = self._ee
        step = e.step
        w1 = max(w_end + step.retract, step.standoff)
        T = minjerk_duration(w1 - w_end, step.transfer_speed, step.accel)
        return OnPlane("retract", T, step.plane, e.offset_ned, e.yaw, w_profile(uv[0], uv[1], minjerk_1d(w_end, w1, T)))


def nominal_duration(plan: MissionPlan, start: StartState) -> float:
    """Nominal mission duration (s): a throw-away sequencer run to its end, reporting contact
    at once (event-driven phases can take longer in flight)."""
    seq = MissionSequencer(plan, start)
    t, dt = 0.0, 0.05
    while not seq.reference(t, in_contact=True).done and t < 3600.0:
        t += dt
    return t


def mission_time_limit(nominal_s: float) -> float:
    """Safety limit (s) after which a mission that has not finished counts as incomplete."""
    return 1.5 * nominal_s + 30.0
