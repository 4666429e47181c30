"""The onboard loop: what would run on the vehicle's companion computer.

:class:`Onboard` drives one :class:`~uam_fc.flight_controller.FlightController` from the two
HAL links (``docs/links.md``) and, when given a mission, runs the
:class:`~uam_fc.trajectory.MissionSequencer` onboard (as a PX4 mission runs on the
autopilot); :func:`uam_fc.onboard.cli.main` is the command line around it. This module is
the controller half of ``docs/sitl_protocol.md``.

Lockstep (default; the plant owns time; the exchange is ``docs/sitl_protocol.md``)
----------------------------------------------------------------------------------
The clock is a :class:`~uam_fc.hal.base.SimClock` set from the sample stamps; every
``HIL_SENSOR`` (``ImuSample``) at ``t`` is one tick: the vehicle link drained (an odometry
sample is kept until a tick uses it), the arm state due at ``t`` waited for
(:mod:`uam_fc.onboard.arm_intake`), ``FlightController.update(t, ...)`` once, the arm
command sent, then ``HIL_ACTUATOR_CONTROLS`` stamped ``t``. Commands and the first odometry
keep to the grids of :mod:`uam_fc.onboard.lockstep`. Each wait polls for
``lockstep_spin_s`` before it blocks (waking from a sleep costs tens of microseconds per
exchange on a virtual machine). A sample stamped at or before the last tick is dropped and
counted (``duplicate_samples``); an IMU stamp that goes back means the plant restarted: exit
3, as a plant death.

Real time (``lockstep=False``)
------------------------------
A :class:`~uam_fc.scheduler.Scheduler` at ``rates.inner_hz`` on a
:class:`~uam_fc.hal.base.MonotonicClock`; each tick takes the newest samples without
blocking, runs the controller and sends, the commands stamped with the newest vehicle
sample's time (the plant can tell the age of the state each answers). The run records wake
lateness, overruns and the state-to-actuator latency (from the newest vehicle sample's
reception to the return of ``send_actuators``; in lockstep it includes the arm-state wait).

Mission
-------
It starts at the first tick with an odometry sample and an arm state at hand (in lockstep,
on the start grid), from that pose and tool point. ``t_mission`` in the log is controller
time since the start; ``t_plant`` the plant time of the newest sample the tick computed
from, on which the logs merge. Setpoints are refreshed on the ticks that read them and on
log ticks. Done: the last commands sent, the links closed, log and summary written, exit 0;
not done ``max_mission_time_s`` after its start: exit 1. Without a mission the controller
idles on the ground until :meth:`Onboard.stop` (exit 0).

Faults: ``docs/sitl_protocol.md`` ("End of a run, faults") and :mod:`uam_fc.failsafe`. The
timeout base is controller time in lockstep, monotonic wall time in real time, in integer
microseconds. A real bug propagates after the links are closed and the log and summary
written (reason ``internal error``).

Exit codes: :mod:`uam_fc.onboard.result`.
"""

from __future__ import annotations

import math
import signal
import threading
import time

import numpy as np

from ..commander import ArmRequest, Commander, Mode, NavInput, SetMode
from ..config import VehicleParams
from ..control.params import ControllerParams
from ..control.touchdown import TouchdownModel
from ..failsafe import Failsafe
from ..flight_controller import FlightController, Setpoints
from ..flight_log import ColumnLog, fc_log_row
from ..gcs.station import GroundStation
from ..hal.base import ArmLink, MonotonicClock, SimClock, VehicleLink, spin_poll
from ..messages import ActuatorCommand, ArmCommand, ArmState, ImuSample, PositionSetpoint, VehicleState
from ..mission import MissionPlan
from ..scheduler import RingStats, Scheduler
from ..trajectory import Reference, StartState, mission_time_limit, nominal_duration
from ..vectors import yaw_of
from .arm_intake import ArmIntake
from .gcs_bridge import GcsBridge
from .lockstep import ArmCommandAligner, TickGrid, mono_us, us
from .options import OnboardOptions
from .result import (
    EXIT_INCOMPLETE,
    EXIT_INTERNAL,
    EXIT_OK,
    EXIT_PLANT_LOST,
    OnboardEvent,
    OnboardResult,
    OnboardStats,
    TimingStats,
    result_of,
    write_outputs,
)

__all__ = ["Onboard"]

_STATS_WINDOW = 1 << 16
_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)
_DISARMED = Setpoints(armed=False)


class Onboard:
    """The onboard process as a library object; see the module docstring.

    Args:
        vehicle_params, controller_params: as for :class:`FlightController`; the link
            timeouts are ``controller_params.failsafe``.
        mission_plan: the mission to fly, or None to idle disarmed until :meth:`stop`.
        vehicle_link, arm_link: controller-side HAL links (owned: closed by :meth:`run`).
        options: :class:`OnboardOptions`.
        clock: lockstep: a :class:`SimClock` (default ``SimClock(advance_on_sleep=False)``),
            set from the IMU stamps; real time: any clock (default :class:`MonotonicClock`).
        gcs: the ground-station link (``GcsLink`` or ``GcsProcess``), or None.
        mission_converter: ``(items, on_ground, p_ned, commander_params) -> conversion``
            for missions the ground station uploads.
        realtime: the :class:`~uam_fc.realtime.LoopPolicy` the loop runs with (its garbage
            collections run after each real-time tick; its record goes in the summary), or None.
    """

    def __init__(
        self,
        vehicle_params: VehicleParams,
        controller_params: ControllerParams,
        mission_plan: MissionPlan | None,
        vehicle_link: VehicleLink,
        arm_link: ArmLink,
        options: OnboardOptions,
        *,
        clock=None,
        gcs: GroundStation | None = None,
        mission_converter=None,
        realtime=None,
    ) -> None:
        if not isinstance(options, OnboardOptions):
            raise TypeError(f"options must be OnboardOptions, got {type(options).__name__}")
        self.vp = vehicle_params
        self.cp = controller_params
        self.plan = mission_plan
        self.options = options
        self.vehicle_link = vehicle_link
        self.arm_link = arm_link
        self.lockstep = bool(options.lockstep)
        if clock is None:
            clock = SimClock(advance_on_sleep=False) if self.lockstep else MonotonicClock()
        if self.lockstep and not hasattr(clock, "advance_to"):
            raise TypeError("lockstep needs a SimClock-like clock (with advance_to)")
        self.clock = clock
        self.poll_interval_s = options.poll_interval_s
        self.lockstep_spin_s = float(options.lockstep_spin_s) if self.lockstep else 0.0
        self._vehicle_poll0 = lambda: vehicle_link.poll(timeout_s=0.0)
        rates = controller_params.rates
        self.grid = TickGrid.of(options.arm_state_rate_hz, rates.arm_hz, rates.outer_hz, options.log_hz)
        self.arm_intake = ArmIntake(
            arm_link,
            lockstep=self.lockstep,
            spin_s=self.lockstep_spin_s,
            poll_interval_us=us(options.poll_interval_s),
            timeout_us=us(options.lockstep_timeout_s),
            state_us=self.grid.arm_state_us,
            delay_us=us(options.arm_state_delay_s),
        )
        self._aligner = ArmCommandAligner(self.grid.arm_cmd_us)
        self._align = self._aligner.align
        self.failsafe = Failsafe(
            controller_params.failsafe, mission=mission_plan is not None, connect_timeout_s=options.connect_timeout_s
        )
        self.fc = FlightController(vehicle_params, controller_params)
        self.autostart = bool(options.autostart) and mission_plan is not None
        self.commander = Commander(
            controller_params.commander,
            mission=mission_plan,
            landed=mission_plan is None or mission_plan.start == "ground",
            touchdown=TouchdownModel.from_params(controller_params),
        )
        self.gcs = gcs
        self.realtime = realtime
        self._gcs = GcsBridge(gcs, self, mission_converter) if gcs is not None else None
        self.tool_frd = (0.0, 0.0, 0.0)
        self.last_update_s = 0.0
        self._stop = threading.Event()
        self._stop_signal: int | None = None
        self._ran = False
        self.log = ColumnLog()
        self.ulog = None  # an onboard.ulog_stream.OnboardUlog, fed each tick (uam-fc --ulog)
        self.events: list[OnboardEvent] = []
        # -- run state
        self._finished = False
        self._exit_code = EXIT_OK
        self._reason = ""
        self._completed = False
        self._ticks = 0
        self._t = 0.0
        self._last_tick_us = -1
        self._last_odo_us = -1  # odometry may be older than the tick (a delayed sensor)
        self._next_log_us = 0
        self.started = False
        self._t_ready: float | None = None
        self._t0 = 0.0  # mission (or idle) start, controller time
        self._ref: Reference | None = None
        self._sp: Setpoints = _DISARMED
        self._sp_arm_lost = False
        self._mission_limit_s = math.inf
        self._odo: VehicleState | None = None  # newest odometry received
        self._arm: ArmState | None = None  # newest arm state received
        self._stamp = 0.0  # newest vehicle sample time (real-time command stamps)
        self._mono0_us = 0  # wall, when run() started
        # -- statistics
        self._latency = RingStats(_STATS_WINDOW)
        self._update_t = RingStats(_STATS_WINDOW)
        self._n_latency = 0
        self._duplicates = 0
        self._sched: Scheduler | None = None
        self._wall = 0.0

    # -- control ---------------------------------------------------------------------
    def stop(self, signum: int | None = None) -> None:
        """Ask the loop to end after the current tick (thread- and signal-handler-safe).
        ``signum``: the signal that asked, for the exit code of an interrupted mission."""
        if signum is not None and self._stop_signal is None:
            self._stop_signal = int(signum)
        self._stop.set()

    @property
    def arm_state(self) -> ArmState | None:
        """The newest arm state received, or None."""
        return self._arm

    @property
    def odometry_ok(self) -> bool:
        """Odometry received and not timed out."""
        return self._odo is not None and not self.failsafe.odometry_lost

    @property
    def arm_ok(self) -> bool:
        """An arm state received and the arm link not timed out."""
        return self._arm is not None and not self.failsafe.arm_lost

    def run(self) -> OnboardResult:
        """Run until the mission ends, :meth:`stop`, or the plant is lost. Closes the links,
        writes the log and summary (if paths were given) and returns the result."""
        if self._ran:
            raise RuntimeError("Onboard.run() can be called only once")
        self._ran = True
        self._mono0_us = mono_us()
        wall0 = time.perf_counter()
        try:
            if self.lockstep:
                self._run_lockstep()
            else:
                self._run_realtime()
        except BaseException as exc:
            self._wall = time.perf_counter() - wall0
            self._close_links()
            if isinstance(exc, KeyboardInterrupt):  # no signal handler installed (library use)
                self.stop(signal.SIGINT)
                self._finish_stopped()
            elif not self._finished:
                self._finish(EXIT_INTERNAL, f"internal error: {type(exc).__name__}: {exc}")
            try:
                self._write_outputs(self._result())
            except Exception:  # the original error matters more
                pass
            raise
        self._wall = time.perf_counter() - wall0
        self._close_links()
        result = self._result()
        self._write_outputs(result)
        return result

    # -- loops -----------------------------------------------------------------------
    def _run_lockstep(self) -> None:
        vehicle = self.vehicle_link
        pending_odo: VehicleState | None = None
        while not self._finished:
            if self._stop.is_set():
                self._finish_stopped()
                break
            msgs = spin_poll(self._vehicle_poll0, self.lockstep_spin_s) if self.lockstep_spin_s else None
            if not msgs:
                msgs = vehicle.poll(timeout_s=self.poll_interval_s)
            if msgs:
                rx_mono = self.vehicle_link.last_rx_monotonic_s
                for m in msgs:
                    t_us = us(m.t_s)
                    if isinstance(m, VehicleState):
                        if t_us <= self._last_odo_us:
                            self._duplicates += 1
                            continue
                        self._last_odo_us = t_us
                        pending_odo = m
                        continue
                    if t_us <= self._last_tick_us:
                        if isinstance(m, ImuSample) and t_us < self._last_tick_us:
                            self._finish(
                                EXIT_PLANT_LOST,
                                f"plant restarted: IMU time went back from "
                                f"{self._last_tick_us * 1e-6:.6f} s to {m.t_s:.6f} s",
                            )
                            break
                        self._duplicates += 1
                        continue
                    self.clock.advance_to(m.t_s)
                    self._lockstep_tick(m, pending_odo, rx_mono)
                    pending_odo = None
                    if self._finished:
                        break
            if not self._finished:
                self._supervise_link()

    def _lockstep_tick(self, imu: ImuSample, odo: VehicleState | None, rx_mono: float | None) -> None:
        t = imu.t_s
        t_us = us(t)
        arm_new = self.arm_intake.for_tick(t_us, self._arm, self._stop)
        self._tick(t, t_us, t_us, odo, imu, arm_new, rx_mono)

    def _run_realtime(self) -> None:
        rates = self.cp.rates
        sched = Scheduler(self.clock, rates.inner_hz, stats_window=_STATS_WINDOW)
        sched.add_task("control", rates.inner_hz, self._realtime_task)
        if self.realtime is not None and self.realtime.pacer is not None:  # after the commands went out
            sched.add_task("gc", rates.inner_hz, self.realtime.pacer.after_tick)
        self._sched = sched
        sched.run(should_stop=lambda: self._finished)

    def _realtime_task(self, tick) -> None:
        if self._stop.is_set():
            self._finish_stopped()
            return
        odo = imu = None
        rx_mono = None
        msgs = self.vehicle_link.poll(timeout_s=0.0)
        if msgs:
            rx_mono = self.vehicle_link.last_rx_monotonic_s
            for m in msgs:
                if isinstance(m, VehicleState):
                    odo = m
                else:
                    imu = m
                if m.t_s > self._stamp:
                    self._stamp = m.t_s
        arm_new = self.arm_intake.drain(0.0, self._arm)
        self._supervise_link()
        if self._finished:
            return
        t = tick.now_s
        self._tick(t, us(t), mono_us(), odo, imu, arm_new, rx_mono)

    # -- one tick ----------------------------------------------------------------------
    def _tick(self, t, t_us, now_us, odo, imu, arm_new, rx_mono) -> None:
        """``t``: controller time (s), ``t_us`` the same in integer microseconds;
        ``now_us``: the timeout base (module docstring); ``odo``/``imu``/``arm_new``:
        samples new this tick."""
        if self._ticks == 0:  # log rows on the log_hz grid of controller time
            self._next_log_us = self.grid.first_log_us(t_us)
        self._t = t
        self._last_tick_us = t_us
        fc = self.fc
        fs = self.failsafe
        if odo is not None:
            self._odo = odo
        if arm_new is not None:
            self._arm = arm_new
        if fs.update(t, now_us, odo is not None, arm_new is not None, self.started):
            fs.act(self.commander, t, time.monotonic(), self.nav_input())
        if fs.events:
            self._take_failsafe_events()
        # Start: the controller sees odometry only from the start tick on (see docstring).
        odo_fc = odo if self.started else None
        if not self.started and self._ready(t, t_us):
            odo_fc = self._odo
            self._start(t)
        # The ground station is serviced on the ticks that read setpoints, after the
        # actuator command went out: its cost stays off the state-to-actuator path, and
        # what it changes is read at the next setpoint tick.
        gcs_due = self._gcs is not None and fc.setpoints_due()
        log_due = t_us >= self._next_log_us
        sp, ref_log = self._setpoints(t, log_due)
        c0 = time.perf_counter()
        out = fc.update(t, sp, odometry=odo_fc, imu=imu, arm=arm_new)
        self.last_update_s = time.perf_counter() - c0
        self._update_t.add(self.last_update_s)
        # Arm command first, then the actuators.
        if self.lockstep:
            arm_cmd = self._align(t, t_us, out.arm, self._arm)
        else:
            arm_cmd = out.arm
            if arm_cmd is not None:
                arm_cmd = ArmCommand(self._stamp, arm_cmd.q_sp, arm_cmd.qdot_sp)
        if arm_cmd is not None:
            self.arm_link.send_command(arm_cmd)
        act = out.actuators
        if not self.lockstep:
            act = ActuatorCommand(self._stamp, act.motors, act.armed)
        self.vehicle_link.send_actuators(act)
        if rx_mono is not None and (imu is not None or odo is not None):
            self._latency.add(time.monotonic() - rx_mono)
            self._n_latency += 1
        if gcs_due:
            self._gcs.service(t)
        if self.ulog is not None:
            self.ulog.tick(self, t, sp, out, imu)
        self._ticks += 1
        if log_due:
            self._next_log_us = self.grid.next_log_us(t_us)
            # t_plant: the plant time of the newest sample this tick computed from, so the
            # log joins the plant's truth in either mode (flight_log.merge_logs).
            row = fc_log_row(fc, out.feedback, ref_log, t, act.motors, t if self.lockstep else self._stamp)
            row["t_mission"] = t - self._t0 if self.started else math.nan
            row["armed"] = bool(act.armed)
            row["mission_active"] = self.commander.mode is Mode.MISSION and self.commander.armed and not fs.active
            row["failsafe"] = fs.active
            row["odometry_lost"] = fs.odometry_lost
            row["arm_link_lost"] = fs.arm_lost
            self.log.add(row)
        self._after_tick(t)

    def _ready(self, t: float, t_us: int) -> bool:
        if self._odo is None or (self.plan is not None and self._arm is None):
            return False
        if self._t_ready is None:
            self._t_ready = t
        if not self.lockstep:
            return True
        return self.grid.start_due(t, t_us, self._t_ready)

    def refresh_tool(self) -> None:
        """``tool_frd``: the tool point of the newest arm state (FRD, m), if any."""
        if self._arm is not None:
            self.tool_frd = tuple(self.fc.arm_model.forward_kinematics(self._arm.q).tolist())

    def _start(self, t: float) -> None:
        self.started = True
        self._t0 = t
        odo = self._odo
        yaw = yaw_of(odo.q_wxyz)
        self.refresh_tool()
        if not self.autostart:
            self.event(
                t,
                "idle",
                "disarmed on the ground, waiting for a ground station"
                + (f" (mission {self.plan.name} loaded)" if self.plan is not None else ""),
            )
            return
        tool = np.array(self.tool_frd)
        start = StartState(np.array(odo.p_ned, dtype=float), yaw, tool)
        nav = NavInput(tuple(odo.p_ned), tuple(odo.v_ned), yaw, tool_frd=self.tool_frd)
        cm = self.commander
        cm.request(SetMode(Mode.MISSION), t, time.monotonic(), nav)
        cm.request(ArmRequest(force=True), t, time.monotonic(), nav)
        cm.take_events() if self.gcs is None else None
        if self.options.max_mission_time_s is not None:
            self._mission_limit_s = self.options.max_mission_time_s
        else:
            self._mission_limit_s = mission_time_limit(nominal_duration(self.plan, start))
        self.event(
            t, "mission_started", f"{self.plan.name}: start {np.round(odo.p_ned, 4).tolist()}, yaw {yaw:.4f} rad"
        )

    def _setpoints(self, t: float, log_due: bool) -> tuple[Setpoints, Reference | None]:
        if not self.started:
            return _DISARMED, Reference.vehicle_only(t, PositionSetpoint(_ZERO3), "waiting") if log_due else None
        arm_lost = self.failsafe.arm_lost
        if self._ref is None or self.fc.setpoints_due() or log_due or self._sp_arm_lost != arm_lost:
            sp, self._ref = self.commander.update(t, time.monotonic(), self.nav_input())
            self._sp_arm_lost = arm_lost
            if arm_lost and (sp.ee is not None or sp.arm_frd is not None or sp.contact is not None):
                # Hold the arm: no arm target, the controller re-issues its last setpoint.
                sp = Setpoints(vehicle=sp.vehicle, armed=sp.armed)
            self._sp = sp
        return self._sp, self._ref

    def nav_input(self) -> NavInput:
        """What the commander is told of the vehicle now."""
        nav, fs, fb = self.fc.nav, self.failsafe, self.fc.feedback
        return NavInput(
            tuple(nav.p_ned),
            tuple(nav.v_ned),
            yaw_of(nav.q_wxyz),
            valid=nav.initialized,
            odometry_ok=self._odo is not None and not fs.odometry_lost,
            arm_ok=self._arm is not None and not fs.arm_lost,
            in_contact=fb.in_contact,
            path_rate=fb.path_rate,
            guard_abort=fb.guard_abort,
            tool_frd=self.tool_frd,
            failsafe=fs.active,
        )

    def set_params(self, cp: ControllerParams) -> None:
        """New controller parameters at a tick boundary (from the ground station)."""
        self.fc.set_params(cp)
        self.commander.set_params(cp.commander)
        self.commander.touchdown = TouchdownModel.from_params(cp)
        self.cp = cp
        self.failsafe.set_params(cp.failsafe)

    def _after_tick(self, t: float) -> None:
        fs = self.failsafe
        if fs.active:
            cm = self.commander
            if fs.descent_over(cm):
                fs.land(cm, t, time.monotonic(), self.nav_input(), clear=not self.autostart)
                self._take_failsafe_events()
                if self.autostart:
                    self._finish(
                        EXIT_INCOMPLETE, f"failsafe: odometry lost at t = {fs.t_onset_s:.3f} s; landed and disarmed"
                    )
            return
        if self.autostart and self.started:
            if self.commander.mission_done:
                if fs.arm_lost:
                    self._finish(EXIT_INCOMPLETE, "mission ended with the arm link lost (arm setpoint held)")
                else:
                    self._completed = True
                    self._finish(EXIT_OK, "mission complete")
                return
            if t - self._t0 > self._mission_limit_s:
                self._finish(EXIT_INCOMPLETE, f"mission time limit {self._mission_limit_s:.1f} s reached")

    # -- links -------------------------------------------------------------------------
    def _supervise_link(self) -> None:
        fs = self.failsafe
        lost = fs.vehicle_link(self._t, mono_us(), self._mono0_us, self.vehicle_link.connected)
        if fs.events:
            self._take_failsafe_events()
        if lost is not None:
            self._finish(EXIT_PLANT_LOST, lost)

    def _close_links(self) -> None:
        for link in (self.arm_link, self.vehicle_link):
            try:
                link.close()
            except Exception:  # closing is best effort; a broken link is already gone
                pass

    # -- ending ------------------------------------------------------------------------
    def event(self, t: float, event: str, detail: str = "") -> None:
        """Report ``event`` at controller time ``t``."""
        self.events.append(OnboardEvent(float(t), event, detail))

    def _take_failsafe_events(self) -> None:
        for e in self.failsafe.take_events():
            self.events.append(OnboardEvent(float(e.t_s), e.event, e.detail))

    def _finish(self, code: int, reason: str) -> None:
        if self._finished:
            return
        self._finished = True
        self._exit_code = code
        self._reason = reason

    def _finish_stopped(self) -> None:
        sig = self._stop_signal
        by = f"signal {signal.Signals(sig).name}" if sig is not None else "stop()"
        if not self.autostart:
            self._finish(EXIT_OK, f"stopped by {by} (idle)")
        elif sig is not None:
            self._finish(128 + sig, f"mission interrupted by {by}")
        else:
            self._finish(EXIT_INCOMPLETE, f"mission interrupted by {by}")

    def stats(self) -> OnboardStats:
        """Timing statistics so far (may be read from another thread while running)."""
        wall = self._wall if self._wall > 0.0 or not self._ran else (mono_us() - self._mono0_us) * 1e-6
        return OnboardStats(
            mode="lockstep" if self.lockstep else "realtime",
            ticks=self._ticks,
            t_end_s=self._t,
            wall_time_s=wall,
            ticks_per_s_wall=self._ticks / wall if wall > 0.0 else math.nan,
            latency=TimingStats.of(self._latency, self._n_latency),
            update=TimingStats.of(self._update_t, self._ticks),
            scheduler=None if self._sched is None else self._sched.stats(),
            arm_state_wait_timeouts=self.arm_intake.wait_timeouts,
            duplicate_samples=self._duplicates + self.arm_intake.duplicates,
            arm_cmd_resent=self._aligner.resent,
            arm_cmd_misaligned=self._aligner.misaligned,
        )

    def _result(self) -> OnboardResult:
        return result_of(self, self.stats())

    def _write_outputs(self, result: OnboardResult) -> None:
        write_outputs(result, self.options.log_path, self.options.summary_path)
