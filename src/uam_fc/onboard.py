"""``uam-fc``: the onboard process, what would run on the vehicle's companion computer.

:class:`Onboard` drives one :class:`~uam_fc.flight_controller.FlightController` from the two
HAL links (``docs/links.md``) and, when given a mission, runs the
:class:`~uam_fc.trajectory.MissionSequencer` onboard (as a PX4 mission runs on the
autopilot). :func:`main` is the command line around it. The wire protocol with the plant
is ``docs/sitl_protocol.md``; this module is the controller half of it.

Lockstep (default; the plant owns time)
---------------------------------------
The controller's clock is a :class:`~uam_fc.hal.base.SimClock` set from the sample stamps.
Every ``HIL_SENSOR`` (``ImuSample``) at ``t`` is one tick:

1. the vehicle link is drained (the ``ODOMETRY`` of ``t`` precedes the ``HIL_SENSOR`` on
   the same stream; an odometry sample is kept until the next tick uses it);
2. if an arm state is due at ``t`` (``t`` a multiple of ``1 / arm_state_rate_hz``, in
   integer microseconds) the arm link is waited on for it, at most
   ``lockstep_timeout_s`` of wall time. After one such wait times out the controller stops
   waiting (it only polls) until an arm state arrives again, so a dead arm link costs one
   timeout, not one per arm tick;
3. ``FlightController.update(t, ...)`` runs once;
4. the arm command is sent first, then ``HIL_ACTUATOR_CONTROLS`` stamped ``t``.

Arm commands: exactly one per tick whose ``t`` is a multiple of ``1 / rates.arm_hz``
(what the plant waits for), stamped ``t``. The flight controller's own arm loop is made to
fall on those ticks: its tick counter starts with the first odometry it is given, so that
sample is held back until a tick on the common grid of the outer and arm loops (at most one
grid period after the controller is ready). On an arm tick where the controller produced
no command (only possible before the mission starts, or with misaligned rates) the last
setpoint (or, before any, the measured joint angles) is re-sent with zero rate
(``arm_cmd_resent``); a command produced off the grid is kept for the next arm tick
(``arm_cmd_misaligned``). Without any arm state there is nothing to hold and nothing is sent.

Each wait (for the next ``HIL_SENSOR``, for a due arm state) first polls the link for up
to ``lockstep_spin_s`` (``--lockstep-spin-us``, 1 ms from the command line) and only then
blocks: waking from a sleep costs tens of microseconds per exchange on a virtual machine
(``docs/sitl_protocol.md``).

A sample stamped at or before the last tick is dropped and counted
(``duplicate_samples``); an IMU stamp that goes *backwards* means the plant restarted,
which ends the run like a plant death (exit 3).

Real time (``lockstep=False``)
------------------------------
A :class:`~uam_fc.scheduler.Scheduler` at ``rates.inner_hz`` on a
:class:`~uam_fc.hal.base.MonotonicClock`; each tick polls both links without blocking,
takes the newest odometry, IMU and arm state, runs the controller and sends (arm command
first). Commands carry the stamp of the newest vehicle sample received, so the plant can
tell the age of the state each command answers. The run records wake lateness, overruns
(scheduler stats) and the state-to-actuator latency: from the reception of the newest
vehicle sample (``LinkStats.last_rx_monotonic_s``) to the return of ``send_actuators``.
The latency is measured in lockstep too (there it includes the arm-state wait).

Mission
-------
The mission starts at the first tick where an odometry sample and an arm state are at hand
(and, in lockstep, on the loop grid above): :class:`~uam_fc.trajectory.StartState` takes
the position and yaw of the odometry sample the controller starts from and the tool point
``Arm.forward_kinematics(q)`` of the newest arm state. Mission time is controller time
minus that start time (a ``t_mission`` column in the log; ``t`` is controller time, the
plant's in lockstep, so the log merges with the plant's). Setpoints are built from the
reference as ``uam_sitl.runner`` does (the reference is refreshed on ticks where the
controller reads setpoints, and on log ticks; ``vehicle_p_ned`` is not passed, as there).
When the sequencer reports done, the tick's commands are sent (the last actuator message),
the links are closed and the log and summary written: exit 0. A mission that has not
finished ``max_mission_time_s`` after its start (default ``1.5 x`` the nominal duration
``+ 30 s``) ends with exit 1.

Without a mission the controller idles on the ground: disarmed (``Setpoints(armed=False)``,
position and yaw held where it started, arm holding its posture), until :meth:`Onboard.stop`
(exit 0).

Faults (``docs/sitl_protocol.md``, "End of a run, faults")
----------------------------------------------------------
Timeouts count controller time in lockstep (simulated: a fast or slow simulation cannot
trip them) and monotonic wall time in real time; the plant-death, connect and lockstep
waits are always wall time.

* **Odometry timeout** (no ``ODOMETRY`` for ``odometry_timeout_s`` after the mission
  started): failsafe descent. The vehicle setpoint becomes: horizontal position and
  velocity equal to the current estimate (no horizontal correction, so the attitude stays
  level up to the disturbance estimate), vertical ``z0 + 0.5 m/s (t - t0)`` from the
  estimate ``z0`` at the onset with 0.5 m/s feedforward, yaw held; arm held. The navigation
  filter keeps propagating on the IMU. Decision: the failsafe is **latched until the end of
  the run** (PX4 behaviour: a mission is not resumed after a navigation failsafe); odometry
  that comes back is fed to the navigation filter (better descent) and logged as an
  ``odometry_restored`` event, nothing more. Landing is detected when the estimated vertical
  speed stays below 0.1 m/s for 1 s while the reference is more than 0.3 m below the
  estimate; the next tick disarms and the run ends (exit 1, mission incomplete). In idle
  (disarmed) there is no descent: the timeout and the return are only flagged and logged.
* **Arm-link timeout** (no arm state for ``arm_timeout_s`` after the first one): the
  ``arm_link_lost`` flag is set and the arm holds its last setpoint: the flight controller
  gets no arm target (its arm loop then re-issues its last joint setpoint with zero rate,
  re-sent every arm tick) and ``arm=None`` (it keeps its last arm state, so the arm
  feedforward is frozen). The vehicle keeps flying the mission. An arm state that arrives
  again clears the flag (``arm_link_restored``) and the arm resumes the mission. A mission
  that ends while the arm link is lost does not count as completed (exit 1).
* **Plant death**: the vehicle link is not connected for ``plant_timeout_s`` after having
  been connected (or never connects within ``connect_timeout_s``): the log is written,
  exit 3 with the reason.
* Malformed or invalid messages are dropped and counted by the HAL (``LinkStats``, in the
  summary); non-finite samples are also rejected by the flight controller
  (``rejected_samples``). A real bug (an exception from the controller or a
  ``LinkEncodeError`` from a send) propagates: the links are closed and the log and summary
  are written with reason ``internal error`` before it does.

Exit codes (:func:`main`)
-------------------------
``0`` mission completed, or idle run stopped; ``1`` mission not completed (time limit,
failsafe landing, arm link lost at the end, or :meth:`Onboard.stop` without a signal);
``128 + signal`` (130 SIGINT, 143 SIGTERM) mission interrupted by that signal; ``2``
configuration or usage error; ``3`` plant lost (or never connected); ``4`` a link could not
be opened; ``5`` internal error (a bug; traceback on stderr).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import signal
import sys
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

import numpy as np

from .config import ConfigError, VehicleParams, default_vehicle_path, load_vehicle
from .control.params import ControllerParams, load_controller
from .flight_controller import FlightController, Setpoints
from .flight_log import ColumnLog, fc_log_row
from .hal.base import DEFAULT_LOCKSTEP_SPIN_S, ArmLink, LinkError, LinkStats, MonotonicClock, SimClock, VehicleLink, spin_poll
from .messages import ActuatorCommand, ArmCommand, ArmState, ImuSample, PositionSetpoint, VehicleState
from .mission import MissionPlan
from .scheduler import RingStats, Scheduler, SchedulerStats
from .commander import Arm, Commander, Disarm, LandDetector, Mode, NavInput, Reply, Result, SetMode
from .trajectory import Reference, StartState, mission_time_limit, nominal_duration

__all__ = [
    "EXIT_OK",
    "EXIT_INCOMPLETE",
    "EXIT_CONFIG",
    "EXIT_PLANT_LOST",
    "EXIT_LINK",
    "EXIT_INTERNAL",
    "FAILSAFE_DESCENT_RATE",
    "OnboardEvent",
    "TimingStats",
    "OnboardStats",
    "OnboardResult",
    "Onboard",
    "build_parser",
    "main",
]

EXIT_OK = 0
EXIT_INCOMPLETE = 1
EXIT_CONFIG = 2
EXIT_PLANT_LOST = 3
EXIT_LINK = 4
EXIT_INTERNAL = 5

FAILSAFE_DESCENT_RATE = 0.5  # m/s, docs/sitl_protocol.md
_SNAPSHOT_PERIOD_S = 0.02  # wall time between two telemetry snapshots for the GCS link
_GCS_REQUESTS_PER_TICK = 8

_STATS_WINDOW = 1 << 16
_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


# ----------------------------------------------------------------------------------
# Results
# ----------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class OnboardEvent:
    """Something the run reports: ``t_s`` on the controller clock, ``event`` a name
    (``odometry_timeout``, ``failsafe_landed``, ``arm_link_timeout`` ...), a readable detail."""

    t_s: float
    event: str
    detail: str = ""


@dataclass(frozen=True, slots=True)
class TimingStats:
    """Order statistics of a duration (s); NaN when there are no samples."""

    count: int
    p50_s: float
    p99_s: float
    max_s: float

    @classmethod
    def of(cls, r: RingStats, count: int) -> "TimingStats":
        return cls(count, r.percentile(50), r.percentile(99), r.max_all)


@dataclass(frozen=True, slots=True)
class OnboardStats:
    """Timing of a run. ``latency``: state-to-actuator (reception of the newest vehicle
    sample to the return of ``send_actuators``); ``update``: ``FlightController.update``;
    ``scheduler``: wake lateness, overruns, missed ticks (real time only)."""

    mode: str  # "lockstep" | "realtime"
    ticks: int
    t_end_s: float  # controller clock at the last tick
    wall_time_s: float
    ticks_per_s_wall: float
    latency: TimingStats
    update: TimingStats
    scheduler: SchedulerStats | None
    arm_state_wait_timeouts: int  # lockstep waits for a due arm state that timed out
    duplicate_samples: int  # samples stamped at or before the last tick (dropped)
    arm_cmd_resent: int  # arm ticks answered with a re-sent setpoint
    arm_cmd_misaligned: int  # controller arm commands produced off the arm-tick grid


@dataclass(frozen=True)
class OnboardResult:
    """Outcome of :meth:`Onboard.run`; :meth:`summary` is what ``--summary`` stores."""

    completed: bool
    exit_code: int
    reason: str
    ticks: int
    stats: OnboardStats
    events: tuple[OnboardEvent, ...]
    vehicle_link: LinkStats
    arm_link: LinkStats
    rejected_samples: int
    control_faults: int
    sequencer_warnings: tuple[str, ...]
    mission: str | None
    mission_time_s: float | None
    odometry_failsafe: bool
    arm_link_lost: bool
    log: ColumnLog
    gcs_link: dict | None = None  # GcsLink.stats() (counters), None without a ground-station link
    commander: dict | None = None

    def summary(self) -> dict:
        """JSON-ready dict (NaN and inf become null)."""
        return _json_ready(
            {
                "completed": self.completed,
                "exit_code": self.exit_code,
                "reason": self.reason,
                "mode": self.stats.mode,
                "mission": self.mission,
                "mission_time_s": self.mission_time_s,
                "ticks": self.ticks,
                "t_end_s": self.stats.t_end_s,
                "wall_time_s": self.stats.wall_time_s,
                "ticks_per_s_wall": self.stats.ticks_per_s_wall,
                "log_rows": len(self.log),
                "links": {
                    "vehicle": dataclasses.asdict(self.vehicle_link),
                    "arm": dataclasses.asdict(self.arm_link),
                },
                "fc": {"rejected_samples": self.rejected_samples, "control_faults": self.control_faults},
                "timing": {
                    "state_to_actuator_latency_s": dataclasses.asdict(self.stats.latency),
                    "fc_update_s": dataclasses.asdict(self.stats.update),
                    "scheduler": None if self.stats.scheduler is None else dataclasses.asdict(self.stats.scheduler),
                },
                "lockstep": {
                    "arm_state_wait_timeouts": self.stats.arm_state_wait_timeouts,
                    "duplicate_samples": self.stats.duplicate_samples,
                    "arm_cmd_resent": self.stats.arm_cmd_resent,
                    "arm_cmd_misaligned": self.stats.arm_cmd_misaligned,
                },
                "failsafe": {"odometry_failsafe": self.odometry_failsafe, "arm_link_lost": self.arm_link_lost},
                "events": [dataclasses.asdict(e) for e in self.events],
                "sequencer_warnings": list(self.sequencer_warnings),
                "gcs_link": self.gcs_link,
                "commander": self.commander,
            }
        )


def _json_ready(x):
    if isinstance(x, dict):
        return {str(k): _json_ready(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_ready(v) for v in x]
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.ndarray):
        return _json_ready(x.tolist())
    return x


# ----------------------------------------------------------------------------------
# Helpers
# ----------------------------------------------------------------------------------
def _us(t_s: float) -> int:
    return int(round(t_s * 1e6))


def _period_us(rate_hz: float, what: str) -> int:
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ValueError(f"{what} must be finite and > 0 Hz, got {rate_hz!r}")
    p = int(round(1e6 / rate_hz))
    if p < 1:
        raise ValueError(f"{what} {rate_hz} Hz is faster than 1 MHz")
    return p


def _yaw(q) -> float:
    w, x, y, z = (float(v) for v in q)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _positive(value: float, what: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{what} must be finite and > 0, got {value!r}")
    return v


_DISARMED = Setpoints(armed=False)


def _status(t: float, text: str, severity: str):
    from .commander import CommanderEvent

    return CommanderEvent(t, "statustext", text, severity)


def _synthetic_reference(t: float, vehicle: PositionSetpoint, kind: str) -> Reference:
    """A Reference for log rows outside the mission (``kind``: waiting, idle, failsafe)."""
    return Reference(
        t_s=t, step_index=-1, step_type=kind, phase=kind, vehicle=vehicle, yaw_rate=0.0,
        arm_frd=None, ee=None, contact=None, ee_tracking=False, done=False,
    )


# ----------------------------------------------------------------------------------
# The onboard loop
# ----------------------------------------------------------------------------------
class Onboard:
    """The onboard process as a library object; see the module docstring.

    Args:
        vehicle_params, controller_params: as for :class:`FlightController`.
        mission_plan: the mission to fly, or None to idle disarmed until :meth:`stop`.
        vehicle_link, arm_link: controller-side HAL links (owned: closed by :meth:`run`).
        lockstep: follow the plant's clock (``docs/sitl_protocol.md``) or run in real time.
        arm_state_rate_hz: rate of the plant's arm states (lockstep waits for due ones).
        clock: lockstep: a :class:`SimClock` (default ``SimClock(advance_on_sleep=False)``),
            set from the IMU stamps; real time: any clock (default :class:`MonotonicClock`).
        odometry_timeout_s, arm_timeout_s: sample timeouts (controller time, see above).
        plant_timeout_s: vehicle link down this long (wall): plant lost, exit 3.
        lockstep_timeout_s: longest wall-time wait for a due arm state.
        connect_timeout_s: the vehicle link must first connect within this (wall).
        log_hz: log rows per second of controller time.
        max_mission_time_s: mission time limit (default ``1.5 x nominal + 30 s``).
        log_path, summary_path: where :meth:`run` writes the ``.npz`` log and the JSON
            summary at the end (also after a plant death or an internal error).
        poll_interval_s: longest blocking wait on a link, so :meth:`stop` and link loss are
            noticed within about this (wall).
        lockstep_spin_s: lockstep only: poll the links this long (wall) before a blocking
            wait (:func:`~uam_fc.hal.base.spin_poll`). Pays when the plant is another
            process (``uam-fc`` sets ``DEFAULT_LOCKSTEP_SPIN_S``); 0 (default) for a plant
            in this process, whose threads would only fight over the GIL.
    """

    def __init__(
        self,
        vehicle_params: VehicleParams,
        controller_params: ControllerParams,
        mission_plan: MissionPlan | None,
        vehicle_link: VehicleLink,
        arm_link: ArmLink,
        *,
        lockstep: bool,
        arm_state_rate_hz: float = 100.0,
        clock=None,
        odometry_timeout_s: float = 0.1,
        arm_timeout_s: float = 0.2,
        plant_timeout_s: float = 1.0,
        lockstep_timeout_s: float = 2.0,
        connect_timeout_s: float = 30.0,
        log_hz: float = 100.0,
        max_mission_time_s: float | None = None,
        log_path: str | Path | None = None,
        summary_path: str | Path | None = None,
        poll_interval_s: float = 0.05,
        lockstep_spin_s: float = 0.0,
        gcs=None,
        autostart: bool = True,
        mission_converter=None,
    ) -> None:
        self.vp = vehicle_params
        self.cp = controller_params
        self.plan = mission_plan
        self.vehicle_link = vehicle_link
        if isinstance(getattr(type(vehicle_link), "last_rx_monotonic_s", None), property):
            # read every tick: the attribute, not a whole stats snapshot
            self._last_rx_mono = lambda: vehicle_link.last_rx_monotonic_s
        else:
            self._last_rx_mono = lambda: vehicle_link.stats().last_rx_monotonic_s
        self.arm_link = arm_link
        self.lockstep = bool(lockstep)
        if clock is None:
            clock = SimClock(advance_on_sleep=False) if self.lockstep else MonotonicClock()
        if self.lockstep and not hasattr(clock, "advance_to"):
            raise TypeError("lockstep needs a SimClock-like clock (with advance_to)")
        self.clock = clock
        self.odometry_timeout_s = _positive(odometry_timeout_s, "odometry_timeout_s")
        self.arm_timeout_s = _positive(arm_timeout_s, "arm_timeout_s")
        self.plant_timeout_s = _positive(plant_timeout_s, "plant_timeout_s")
        self.lockstep_timeout_s = _positive(lockstep_timeout_s, "lockstep_timeout_s")
        self.connect_timeout_s = _positive(connect_timeout_s, "connect_timeout_s")
        self.poll_interval_s = _positive(poll_interval_s, "poll_interval_s")
        if not (isinstance(lockstep_spin_s, (int, float)) and 0.0 <= lockstep_spin_s <= 1.0):
            raise ValueError(f"lockstep_spin_s must be in [0, 1] s, got {lockstep_spin_s!r}")
        self.lockstep_spin_s = float(lockstep_spin_s) if self.lockstep else 0.0
        self._vehicle_poll0 = lambda: vehicle_link.poll(timeout_s=0.0)
        self._arm_poll0 = lambda: arm_link.poll(timeout_s=0.0)
        self.max_mission_time_s = None if max_mission_time_s is None else _positive(max_mission_time_s, "max_mission_time_s")
        self.log_path = None if log_path is None else Path(log_path)
        self.summary_path = None if summary_path is None else Path(summary_path)
        rates = controller_params.rates
        self._arm_state_us = _period_us(arm_state_rate_hz, "arm_state_rate_hz")
        self._arm_cmd_us = _period_us(rates.arm_hz, "rates.arm_hz")
        outer_us = _period_us(rates.outer_hz, "rates.outer_hz")
        self._grid_us = math.lcm(self._arm_cmd_us, outer_us)
        self._log_us = _period_us(log_hz, "log_hz")
        self._set_timeouts(self.odometry_timeout_s, self.arm_timeout_s, self.plant_timeout_s)
        self.fc = FlightController(vehicle_params, controller_params)
        self.gcs = gcs
        self.autostart = bool(autostart) and mission_plan is not None
        self._convert = mission_converter
        self.commander = Commander(controller_params.commander, mission=mission_plan,
                                   landed=mission_plan is None or mission_plan.start == "ground")
        self._gcs_offboard_seen: float | None = None
        self._next_snapshot = 0.0
        self._tool_frd = (0.0, 0.0, 0.0)
        self._last_update_s = 0.0
        self._stop = threading.Event()
        self._stop_signal: int | None = None
        self._ran = False
        self.log = ColumnLog()
        self.events: list[OnboardEvent] = []
        # -- run state
        self._finished = False
        self._exit_code = EXIT_OK
        self._reason = ""
        self._completed = False
        self._ticks = 0
        self._t = 0.0
        self._last_tick_us = -1
        self._next_log_us = 0
        self._started = False
        self._t_ready: float | None = None
        self._t0 = 0.0  # mission (or idle) start, controller time
        self._ref: Reference | None = None
        self._sp: Setpoints = _DISARMED
        self._sp_arm_lost = False
        self._mission_limit_s = math.inf
        self._odo: VehicleState | None = None  # newest odometry received
        self._arm: ArmState | None = None  # newest arm state received
        self._odo_rx: float | None = None  # reception time (timeout base)
        self._first_odo_rx: float | None = None
        self._arm_rx: float | None = None
        self._odometry_lost = False
        self._arm_lost = False
        self._arm_wait = True
        self._failsafe = False
        self._fs_t0 = 0.0
        self._fs_z0 = 0.0
        self._fs_yaw = 0.0
        self._fs_detector = LandDetector()
        self._landed = False
        self._last_arm_cmd: ArmCommand | None = None
        self._stamp = 0.0  # newest vehicle sample time (real-time command stamps)
        # -- link supervision (wall)
        self._ever_connected = False
        self._down_since: float | None = None
        self._mono0 = 0.0
        # -- statistics
        self._latency = RingStats(_STATS_WINDOW)
        self._update_t = RingStats(_STATS_WINDOW)
        self._n_latency = 0
        self._arm_wait_timeouts = 0
        self._duplicates = 0
        self._arm_resent = 0
        self._arm_misaligned = 0
        self._sched: Scheduler | None = None
        self._wall = 0.0

    def _set_timeouts(self, odometry_s: float, arm_s: float, plant_s: float) -> None:
        """The sample timeouts, also in the unit of the timeout base (see ``_tick``)."""
        self.odometry_timeout_s, self.arm_timeout_s, self.plant_timeout_s = odometry_s, arm_s, plant_s
        if self.lockstep:
            self._odo_timeout, self._arm_timeout = _us(odometry_s), _us(arm_s)
        else:
            self._odo_timeout, self._arm_timeout = odometry_s, arm_s

    # -- control ---------------------------------------------------------------------
    def stop(self, signum: int | None = None) -> None:
        """Ask the loop to end after the current tick (thread- and signal-handler-safe).
        ``signum``: the signal that asked, for the exit code of an interrupted mission."""
        if signum is not None and self._stop_signal is None:
            self._stop_signal = int(signum)
        self._stop.set()

    @property
    def in_failsafe(self) -> bool:
        return self._failsafe

    @property
    def arm_link_lost(self) -> bool:
        return self._arm_lost

    def run(self) -> OnboardResult:
        """Run until the mission ends, :meth:`stop`, or the plant is lost. Closes the links,
        writes the log and summary (if paths were given) and returns the result."""
        if self._ran:
            raise RuntimeError("Onboard.run() can be called only once")
        self._ran = True
        self._mono0 = time.monotonic()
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
                rx_mono = self._last_rx_mono()
                for m in msgs:
                    t_us = _us(m.t_s)
                    if t_us <= self._last_tick_us:
                        if isinstance(m, ImuSample) and t_us < self._last_tick_us:
                            self._finish(
                                EXIT_PLANT_LOST,
                                f"plant restarted: IMU time went back from {self._last_tick_us * 1e-6:.6f} s to {m.t_s:.6f} s",
                            )
                            break
                        self._duplicates += 1
                        continue
                    if isinstance(m, VehicleState):
                        pending_odo = m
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
        t_us = _us(t)
        arm_new = self._drain_arm(0.0)
        if self._arm_wait and t_us % self._arm_state_us == 0:
            newest = arm_new if arm_new is not None else self._arm
            if newest is None or _us(newest.t_s) < t_us:
                deadline = time.monotonic() + self.lockstep_timeout_s
                while True:
                    remaining = deadline - time.monotonic()
                    if remaining <= 0.0:
                        self._arm_wait_timeouts += 1
                        self._arm_wait = False  # until an arm state arrives again
                        break
                    got = self._drain_arm(min(remaining, self.poll_interval_s), spin=True)
                    if got is not None:
                        arm_new = got
                        if _us(got.t_s) >= t_us:
                            break
                    if self._stop.is_set():
                        break
        self._tick(t, t_us, t_us, odo, imu, arm_new, rx_mono)

    def _run_realtime(self) -> None:
        rates = self.cp.rates
        sched = Scheduler(self.clock, rates.inner_hz, stats_window=_STATS_WINDOW)
        sched.add_task("control", rates.inner_hz, self._realtime_task)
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
            rx_mono = self._last_rx_mono()
            for m in msgs:
                if isinstance(m, VehicleState):
                    odo = m
                else:
                    imu = m
                if m.t_s > self._stamp:
                    self._stamp = m.t_s
        arm_new = self._drain_arm(0.0)
        self._supervise_link()
        if self._finished:
            return
        t = tick.now_s
        self._tick(t, _us(t), time.monotonic(), odo, imu, arm_new, rx_mono)

    # -- one tick ----------------------------------------------------------------------
    def _tick(self, t, t_us, now, odo, imu, arm_new, rx_mono) -> None:
        """``t``: controller time; ``now``: the timeout base (controller time in integer
        microseconds in lockstep, so a timeout trips at an exact tick; monotonic seconds in
        real time); ``odo``/``imu``/``arm_new``: samples new this tick."""
        if self._ticks == 0:  # log rows on the log_hz grid of controller time
            self._next_log_us = -(-t_us // self._log_us) * self._log_us
        self._t = t
        self._last_tick_us = t_us
        fc = self.fc
        if odo is not None:
            self._odo = odo
            self._odo_rx = now
            if self._first_odo_rx is None:
                self._first_odo_rx = now
            if self._odometry_lost:
                self._odometry_lost = False
                self._event(t, "odometry_restored", "failsafe stays latched" if self._failsafe else "")
        if arm_new is not None:
            self._arm = arm_new
            self._arm_rx = now
            if self._arm_lost:
                self._arm_lost = False
                self._event(t, "arm_link_restored")
        self._check_timeouts(t, now)
        # Start: the controller sees odometry only from the start tick on (see docstring).
        odo_fc = odo if self._started else None
        if not self._started and self._ready(t, t_us):
            odo_fc = self._odo
            self._start(t)
        # The ground station is serviced on the ticks that read setpoints, after the
        # actuator command went out: its cost stays off the state-to-actuator path, and
        # what it changes is read at the next setpoint tick.
        gcs_due = self.gcs is not None and fc.setpoints_due()
        log_due = t_us >= self._next_log_us
        sp, ref_log = self._setpoints(t, log_due)
        c0 = time.perf_counter()
        out = fc.update(t, sp, odometry=odo_fc, imu=imu, arm=arm_new)
        self._last_update_s = time.perf_counter() - c0
        self._update_t.add(self._last_update_s)
        # Arm command first, then the actuators.
        arm_cmd = self._arm_command(t, t_us, out.arm)
        if arm_cmd is not None:
            self.arm_link.send_command(arm_cmd)
            self._last_arm_cmd = arm_cmd
        act = out.actuators
        if not self.lockstep:
            act = ActuatorCommand(self._stamp, act.motors, act.armed)
        self.vehicle_link.send_actuators(act)
        if rx_mono is not None and (imu is not None or odo is not None):
            self._latency.add(time.monotonic() - rx_mono)
            self._n_latency += 1
        if gcs_due:
            self._service_gcs(t)
        self._ticks += 1
        if log_due:
            self._next_log_us = (t_us // self._log_us + 1) * self._log_us
            row = fc_log_row(fc, ref_log, t, act.motors)
            row["t_mission"] = t - self._t0 if self._started else math.nan
            row["armed"] = bool(act.armed)
            row["mission_active"] = self.commander.mode is Mode.MISSION and self.commander.armed and not self._failsafe
            row["failsafe"] = self._failsafe
            row["odometry_lost"] = self._odometry_lost
            row["arm_link_lost"] = self._arm_lost
            self.log.add(row)
        self._after_tick(t)

    def _ready(self, t: float, t_us: int) -> bool:
        if self._odo is None or (self.plan is not None and self._arm is None):
            return False
        if self._t_ready is None:
            self._t_ready = t
        if not self.lockstep:
            return True
        return t_us % self._grid_us == 0 or (t - self._t_ready) * 1e6 >= self._grid_us

    def _start(self, t: float) -> None:
        self._started = True
        self._t0 = t
        odo = self._odo
        yaw = _yaw(odo.q_wxyz)
        if self._arm is not None:
            self._tool_frd = tuple(self.fc.arm_model.forward_kinematics(self._arm.q).tolist())
        if not self.autostart:
            self._event(t, "idle", "disarmed on the ground, waiting for a ground station"
                        + (f" (mission {self.plan.name} loaded)" if self.plan is not None else ""))
            return
        tool = np.array(self._tool_frd)
        start = StartState(np.array(odo.p_ned, dtype=float), yaw, tool)
        nav = NavInput(tuple(odo.p_ned), tuple(odo.v_ned), yaw, tool_frd=self._tool_frd)
        cm = self.commander
        cm.request(SetMode(Mode.MISSION), t, time.monotonic(), nav)
        cm.request(Arm(force=True), t, time.monotonic(), nav)
        cm.take_events() if self.gcs is None else None
        if self.max_mission_time_s is not None:
            self._mission_limit_s = self.max_mission_time_s
        else:
            self._mission_limit_s = mission_time_limit(nominal_duration(self.plan, start))
        self._event(t, "mission_started", f"{self.plan.name}: start {np.round(odo.p_ned, 4).tolist()}, yaw {yaw:.4f} rad")

    def _setpoints(self, t: float, log_due: bool) -> tuple[Setpoints, Reference | None]:
        if not self._started:
            return _DISARMED, _synthetic_reference(t, PositionSetpoint(_ZERO3), "waiting") if log_due else None
        if self._failsafe:
            sp = self._failsafe_setpoints(t)
            return sp, _synthetic_reference(t, sp.vehicle, "failsafe")
        if self._ref is None or self.fc.setpoints_due() or log_due or self._sp_arm_lost != self._arm_lost:
            sp, self._ref = self.commander.update(t, time.monotonic(), self._nav_input())
            self._sp_arm_lost = self._arm_lost
            if self._arm_lost and (sp.ee is not None or sp.arm_frd is not None or sp.contact is not None):
                # Hold the arm: no arm target, the controller re-issues its last setpoint.
                sp = Setpoints(vehicle=sp.vehicle, armed=sp.armed)
            self._sp = sp
        return self._sp, self._ref

    def _failsafe_setpoints(self, t: float) -> Setpoints:
        nav = self.fc.nav
        p, v = nav.p, nav.v
        z = self._fs_z0 + FAILSAFE_DESCENT_RATE * (t - self._fs_t0)
        vehicle = PositionSetpoint(
            np.array((p[0], p[1], z)), np.array((v[0], v[1], FAILSAFE_DESCENT_RATE)), _ZERO3, self._fs_yaw
        )
        return Setpoints(vehicle=vehicle, armed=not self._landed)

    # -- ground station ------------------------------------------------------------------
    def _service_gcs(self, t: float) -> None:
        """At a tick boundary: apply what the ground station asked, publish a snapshot."""
        gcs, cm = self.gcs, self.commander
        wall = time.monotonic()
        reqs = gcs.take_requests(_GCS_REQUESTS_PER_TICK)  # first: it also brings the newest offboard setpoint
        off = gcs.offboard
        if off is not None and off[1] != self._gcs_offboard_seen:
            self._gcs_offboard_seen = off[1]
            cm.offboard(off[0], off[1])
        if reqs:
            if self._arm is not None:
                self._tool_frd = tuple(self.fc.arm_model.forward_kinematics(self._arm.q).tolist())
            for r in reqs:
                self._gcs_request(r, t, wall)
        if cm.events:
            events = cm.take_events()
            gcs.post_events(events)
            for e in events:
                if e.kind in ("mode", "armed", "disarmed", "landed", "mission_done"):
                    self._event(t, "gcs_" + e.kind, e.text)
                    if e.kind == "armed":
                        self.fc.new_flight()
        if wall >= self._next_snapshot:
            self._next_snapshot = wall + _SNAPSHOT_PERIOD_S
            gcs.publish(self._snapshot(t))

    def _gcs_request(self, r, t: float, wall: float) -> None:
        cm = self.commander
        if r.kind == "command":
            if not self._started:
                reply = Reply(Result.TEMPORARILY_REJECTED, "no vehicle state yet")
            elif self._failsafe and not isinstance(r.payload, Disarm):
                reply = Reply(Result.DENIED, "failsafe descent active")
            else:
                reply = cm.request(r.payload, t, wall, self._nav_input())
            self.gcs.reply(r.token, reply)
        elif r.kind == "params":
            cp = r.payload
            self.fc.set_params(cp)
            cm.set_params(cp.commander)
            self.cp = cp
            fs = cp.failsafe
            self._set_timeouts(fs.odometry_timeout, fs.arm_timeout, fs.plant_timeout)
            self._event(t, "param_set", str(r.token))
        elif r.kind == "mission":
            if not r.payload:
                cm.set_mission(None)
                self._event(t, "mission_cleared")
            elif self._convert is not None:
                items, convert = r.payload, self._convert

                def remake(on_ground: bool, p_ned: tuple):
                    conv = convert(items, on_ground, p_ned, self.cp.commander)
                    return conv.plan, conv.step_seq

                try:
                    plan, step_seq = remake(True, tuple(self.fc.nav.p))
                except ValueError as exc:  # validated on upload; a late failure is reported
                    self.gcs.post_events([_status(t, f"Mission refused: {exc}", "critical")])
                    return
                cm.set_mission(plan, step_seq, converter=remake)
                self._event(t, "mission_uploaded", f"{len(items)} items, {len(plan.steps)} steps")
        elif r.kind == "set_current":
            cm.mission_current = int(r.payload)

    def _snapshot(self, t: float):
        from .gcs.telemetry import Snapshot

        fc, cm, nav = self.fc, self.commander, self.fc.nav
        arm = self._arm
        upd = self._last_update_s
        return Snapshot(
            t_s=t, armed=cm.armed, mode=cm.mode, landed_state=cm.landed_state,
            p_ned=tuple(nav.p), v_ned=tuple(nav.v), q_wxyz=tuple(nav.q), omega_frd=tuple(nav.omega),
            home_ned=cm.home_ned,
            q_arm=tuple(float(v) for v in arm.q) if arm is not None else (0.0, 0.0, 0.0),
            ee_ned=tuple(float(v) for v in fc.ee_est), contact_force_n=float(fc.f_normal_f),
            imu_ok=nav.initialized, odometry_ok=self._odo is not None and not self._odometry_lost,
            arm_ok=arm is not None and not self._arm_lost, nav_ok=nav.initialized,
            armable=cm.landed and nav.initialized and not self._odometry_lost and arm is not None
            and not self._arm_lost and not self._failsafe,
            failsafe=self._failsafe, thrust=fc.thrust_n / max(fc.position.params.thrust_max, 1e-9),
            load=upd * self.cp.rates.inner_hz,
            mission_seq=cm.mission_current, mission_total=cm.mission_total,
            mission_active=cm.mode is Mode.MISSION and cm.armed and not cm.mission_done, mission_done=cm.mission_done,
        )

    def _nav_input(self) -> NavInput:
        nav = self.fc.nav
        return NavInput(tuple(nav.p), tuple(nav.v), _yaw(nav.q), valid=nav.initialized,
                        odometry_ok=self._odo is not None and not self._odometry_lost,
                        arm_ok=self._arm is not None and not self._arm_lost, in_contact=self.fc.in_contact,
                        tool_frd=self._tool_frd, failsafe=self._failsafe)

    def _arm_command(self, t: float, t_us: int, cmd: ArmCommand | None) -> ArmCommand | None:
        if not self.lockstep:
            if cmd is None:
                return None
            return ArmCommand(self._stamp, cmd.q_sp, cmd.qd_sp)
        if t_us % self._arm_cmd_us != 0:
            if cmd is not None:  # rates that do not line up: keep it for the next arm tick
                self._arm_misaligned += 1
                self._last_arm_cmd = cmd
            return None
        if cmd is not None:
            return cmd
        if self._last_arm_cmd is not None:
            q = self._last_arm_cmd.q_sp
        elif self._arm is not None:
            q = self._arm.q
        else:
            return None
        self._arm_resent += 1
        return ArmCommand(t, np.array(q, dtype=float), np.zeros(3))

    def _check_timeouts(self, t: float, now: float) -> None:
        if self._started and not self._odometry_lost and now - self._odo_rx > self._odo_timeout:
            self._odometry_lost = True
            if self._failsafe:
                self._event(t, "odometry_timeout", f"no odometry for {self.odometry_timeout_s} s (failsafe already active)")
            elif self.commander.armed and not self.commander.landed:
                self._enter_failsafe(t)
            else:
                self._event(t, "odometry_timeout", f"no odometry for {self.odometry_timeout_s} s (disarmed: no action)")
        if not self._arm_lost:
            base = self._arm_rx
            if base is None and self.plan is not None:
                base = self._first_odo_rx  # a mission waits for its first arm state
            if base is not None and now - base > self._arm_timeout:
                self._arm_lost = True
                what = "no arm state yet" if self._arm_rx is None else f"no arm state for {self.arm_timeout_s} s"
                self._event(t, "arm_link_timeout", f"{what}: arm setpoint held, arm feedforward frozen")

    def _enter_failsafe(self, t: float) -> None:
        nav = self.fc.nav
        self._failsafe = True
        self._fs_t0 = t
        self._fs_z0 = float(nav.p[2])
        self._fs_yaw = _yaw(nav.q)
        self._event(
            t,
            "odometry_timeout",
            f"no odometry for {self.odometry_timeout_s} s: failsafe descent at {FAILSAFE_DESCENT_RATE} m/s "
            f"from z = {self._fs_z0:.3f} m (estimate)",
        )

    def _after_tick(self, t: float) -> None:
        if self._failsafe:
            if self._landed:
                if self.autostart:
                    self._finish(
                        EXIT_INCOMPLETE,
                        f"failsafe: odometry lost at t = {self._fs_t0:.3f} s; landed and disarmed",
                    )
                else:  # a ground station flies: disarm, clear the failsafe, keep running
                    cm = self.commander
                    cm.request(Disarm(force=True), t, time.monotonic(), self._nav_input())
                    cm.landed = True
                    cm.mode = Mode.LOITER
                    self._failsafe = self._landed = False
                    self._fs_detector.reset()
                    self._event(t, "failsafe_cleared", "disarmed on the ground")
                return
            nav = self.fc.nav
            z_ref = self._fs_z0 + FAILSAFE_DESCENT_RATE * (t - self._fs_t0)
            if self._fs_detector.update(t, nav.p[2], nav.v[2], z_ref):
                self._landed = True
                self._event(t, "failsafe_landed", f"landed at z = {nav.p[2]:.3f} m (estimate): disarming")
            return
        if self.autostart and self._started:
            if self.commander.mission_done:
                if self._arm_lost:
                    self._finish(EXIT_INCOMPLETE, "mission ended with the arm link lost (arm setpoint held)")
                else:
                    self._completed = True
                    self._finish(EXIT_OK, "mission complete")
                return
            if t - self._t0 > self._mission_limit_s:
                self._finish(EXIT_INCOMPLETE, f"mission time limit {self._mission_limit_s:.1f} s reached")

    # -- links -------------------------------------------------------------------------
    def _drain_arm(self, timeout_s: float, spin: bool = False) -> ArmState | None:
        """Newest arm state received (waiting up to ``timeout_s`` for one, after polling
        ``lockstep_spin_s`` if ``spin``), or None."""
        states = spin_poll(self._arm_poll0, self.lockstep_spin_s) if spin and self.lockstep_spin_s else None
        if not states:
            states = self.arm_link.poll(timeout_s=timeout_s)
        if not states:
            return None
        newest = None
        floor_us = _us(self._arm.t_s) if self._arm is not None else -1
        for s in states:
            s_us = _us(s.t_s)
            if s_us <= floor_us and self.lockstep:
                self._duplicates += 1
                continue
            if newest is None or s.t_s >= newest.t_s:
                newest = s
        if newest is not None:
            self._arm_wait = True
        return newest

    def _supervise_link(self) -> None:
        now = time.monotonic()
        if self.vehicle_link.connected:
            if self._down_since is not None:
                self._event(self._t, "vehicle_link_restored", f"after {now - self._down_since:.3f} s")
            self._ever_connected = True
            self._down_since = None
            return
        if not self._ever_connected:
            if now - self._mono0 > self.connect_timeout_s:
                self._finish(EXIT_PLANT_LOST, f"no plant: the vehicle link did not connect within {self.connect_timeout_s} s")
            return
        if self._down_since is None:
            self._down_since = now
            self._event(self._t, "vehicle_link_lost")
        elif now - self._down_since > self.plant_timeout_s:
            self._finish(
                EXIT_PLANT_LOST,
                f"plant lost: vehicle link closed at t = {self._t:.3f} s and not back within {self.plant_timeout_s} s",
            )

    def _close_links(self) -> None:
        for link in (self.arm_link, self.vehicle_link):
            try:
                link.close()
            except Exception:  # closing is best effort; a broken link is already gone
                pass

    # -- ending ------------------------------------------------------------------------
    def _event(self, t: float, event: str, detail: str = "") -> None:
        self.events.append(OnboardEvent(float(t), event, detail))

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
        wall = self._wall if self._wall > 0.0 or not self._ran else time.monotonic() - self._mono0
        return OnboardStats(
            mode="lockstep" if self.lockstep else "realtime",
            ticks=self._ticks,
            t_end_s=self._t,
            wall_time_s=wall,
            ticks_per_s_wall=self._ticks / wall if wall > 0.0 else math.nan,
            latency=TimingStats.of(self._latency, self._n_latency),
            update=TimingStats.of(self._update_t, self._ticks),
            scheduler=None if self._sched is None else self._sched.stats(),
            arm_state_wait_timeouts=self._arm_wait_timeouts,
            duplicate_samples=self._duplicates,
            arm_cmd_resent=self._arm_resent,
            arm_cmd_misaligned=self._arm_misaligned,
        )

    def _result(self) -> OnboardResult:
        stats = self.stats()
        cm = self.commander
        return OnboardResult(
            completed=self._completed,
            exit_code=self._exit_code,
            reason=self._reason,
            ticks=self._ticks,
            stats=stats,
            events=tuple(self.events),
            vehicle_link=self.vehicle_link.stats(),
            arm_link=self.arm_link.stats(),
            rejected_samples=self.fc.rejected_samples,
            control_faults=self.fc.control_faults,
            sequencer_warnings=tuple(cm.warnings) + tuple(w for w in cm.live_warnings() if w not in cm.warnings),
            mission=self.plan.name if self.plan is not None else None,
            mission_time_s=(self._t - self._t0) if self._started and self.autostart else None,
            odometry_failsafe=self._failsafe,
            arm_link_lost=self._arm_lost,
            log=self.log,
            gcs_link=self.gcs.stats() if self.gcs is not None else None,
            commander={"mode": cm.mode.value, "armed": cm.armed, "landed": cm.landed,
                       "mission_current": cm.mission_current, "mission_done": cm.mission_done},
        )

    def _write_outputs(self, result: OnboardResult) -> None:
        if self.log_path is not None:
            self.log_path.parent.mkdir(parents=True, exist_ok=True)
            result.log.save(self.log_path)
        if self.summary_path is not None:
            self.summary_path.parent.mkdir(parents=True, exist_ok=True)
            self.summary_path.write_text(json.dumps(result.summary(), indent=2) + "\n")


# ----------------------------------------------------------------------------------
# Command line
# ----------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="uam-fc",
        description="Onboard flight controller: MAVLink vehicle link, Zenoh arm link, onboard mission.",
        epilog="Exit codes: 0 done (mission completed, or idle run stopped), 1 mission not completed, "
        "128+N interrupted by signal N, 2 configuration error, 3 plant lost, 4 link error, 5 internal error.",
    )
    ap.add_argument("--vehicle", type=Path, default=None, help="vehicle YAML (default: the mission's, else config/vehicle.yaml)")
    ap.add_argument("--controller", type=Path, default=None, help="controller YAML (default: config/controller.yaml)")
    ap.add_argument("--mission", type=Path, default=None, help="mission YAML; without one: idle disarmed until SIGINT/SIGTERM")
    ap.add_argument("--vehicle-link", default="mavlink+tcp://127.0.0.1:4560", help="vehicle link URI (default %(default)s)")
    ap.add_argument("--arm-link", default="zenoh://127.0.0.1:7447", help="arm link URI (default %(default)s)")
    ap.add_argument("--vehicle-name", default=None, help="<vehicle> of the Zenoh keys (default: the vehicle file's name)")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", dest="realtime", action="store_false", help="follow the plant's clock (default)")
    mode.add_argument("--realtime", dest="realtime", action="store_true", help="run on the monotonic clock")
    ap.set_defaults(realtime=False)
    ap.add_argument("--arm-state-rate", type=float, default=None, help="arm state rate of the plant, Hz (default 100)")
    ap.add_argument("--no-estimator", action="store_true", help="ablation: no disturbance estimate, no feedforward")
    ap.add_argument("--log", type=Path, default=None, help="write the time-series log here (.npz)")
    ap.add_argument("--summary", type=Path, default=None, help="write the JSON summary here")
    ap.add_argument("--tlog", type=Path, default=None, help="record the vehicle link as a MAVLink .tlog (added to the URI as tlog=)")
    ap.add_argument("--odometry-timeout", type=float, default=None, help="s (default: failsafe.odometry_timeout, 0.1)")
    ap.add_argument("--arm-timeout", type=float, default=None, help="s (default: failsafe.arm_timeout, 0.2)")
    ap.add_argument("--plant-timeout", type=float, default=None, help="s, wall (default: failsafe.plant_timeout, 1.0)")
    ap.add_argument("--lockstep-timeout", type=float, default=2.0, help="s, wall (default %(default)s)")
    ap.add_argument("--lockstep-spin-us", type=float, default=DEFAULT_LOCKSTEP_SPIN_S * 1e6, metavar="US",
                    help="lockstep: poll the links this long before sleeping on them, us (default %(default)g; "
                         "0: sleep at once; see docs/links.md)")
    ap.add_argument("--connect-timeout", type=float, default=30.0, help="s, wall (default %(default)s)")
    ap.add_argument("--max-time", type=float, default=None, help="mission time limit, s (default 1.5 x nominal + 30)")
    ap.add_argument("--log-hz", type=float, default=100.0, help="log rows per second (default %(default)s)")
    ap.add_argument("--rt-priority", type=int, default=None, metavar="N",
                    help="run the control loop's thread SCHED_FIFO at priority N (1-99; needs CAP_SYS_NICE), "
                         "as flight stacks do on Linux; the link threads keep the normal policy")
    g = ap.add_argument_group("ground station (docs/gcs.md)")
    g.add_argument("--gcs-config", type=Path, default=None, help="GCS link YAML (default: config/gcs.yaml)")
    g.add_argument("--gcs", action="append", default=None, metavar="URL",
                   help="GCS endpoint, repeatable, replaces the file's list: udp://HOST:PORT[?bind=HOST:PORT] or udpin://HOST:PORT")
    g.add_argument("--no-gcs", action="store_true", help="no ground-station link")
    g.add_argument("--sysid", type=int, default=None, help="MAVLink system id (default: the GCS file's, 1)")
    g.add_argument("--signing-key", type=Path, default=None, help="MAVLink 2 signing key file: signing on")
    g.add_argument("--params-overlay", type=Path, default=None,
                   help="parameter overlay YAML: loaded at start if it exists, written on PREFLIGHT_STORAGE")
    g.add_argument("--gcs-thread", action="store_true",
                   help="run the GCS link in a thread of this process instead of its own process (debugging)")
    g.add_argument("--no-autostart", action="store_true",
                   help="with --mission: load it but wait on the ground for a ground station to arm and start it")
    return ap


def build_gcs(args, cp: ControllerParams):
    """(the ground-station link or None, ControllerParams with the overlay applied, mission
    converter). The link runs in its own process (``uam_fc.gcs.process``) unless
    ``--gcs-thread``."""
    if args.no_gcs:
        return None, cp, None
    from .gcs.link import GcsLink, load_gcs_config, load_signing_key, parse_endpoint
    from .gcs.mission_items import items_to_plan
    from .gcs.params import ParamStore, load_overlay
    from .gcs.process import GcsProcess

    cfg = load_gcs_config(args.gcs_config)
    changes = {}
    if args.gcs:
        changes["endpoints"] = tuple(parse_endpoint(u) for u in args.gcs)
    if args.sysid is not None:
        if not 1 <= args.sysid <= 255:
            raise ValueError(f"--sysid {args.sysid}: 1..255")
        changes["system_id"] = args.sysid
    if args.signing_key is not None:
        changes["signing_key"] = args.signing_key
    if args.params_overlay is not None:
        changes["params_overlay"] = args.params_overlay
    cfg = dataclasses.replace(cfg, **changes)
    if cfg.params_overlay is not None and cfg.params_overlay.exists():
        cp = load_overlay(cp, cfg.params_overlay)
    if cfg.signing_key is not None:
        load_signing_key(cfg.signing_key)  # a missing or bad key is a configuration error here
    home = cfg.home

    def convert(items, on_ground: bool, p_ned, commander):
        return items_to_plan(items, home, commander=commander, start_on_ground=on_ground, start_p_ned=p_ned)

    if args.gcs_thread:
        store = ParamStore(cp)

        def validate(items):
            items_to_plan(items, home, commander=store.controller_params().commander, start_on_ground=True)

        return GcsLink(cfg, store, mission_validate=validate), cp, convert
    return GcsProcess(cfg, cp), cp, convert


def _vehicle_uri(uri: str, *, tlog: Path | None, realtime: bool) -> str:
    """``uri`` with ``tlog=`` (and ``lockstep=0`` in real time) added for MAVLink links."""
    from .hal.uri import parse_link_uri

    u = parse_link_uri(uri)
    if u.scheme != "mavlink+tcp":
        if tlog is not None:
            raise ValueError(f"--tlog needs a mavlink+tcp vehicle link, got {uri!r}")
        return uri
    extra = []
    if tlog is not None:
        if "tlog" in u.params:
            raise ValueError(f"{uri!r}: give the tlog either in the URI or with --tlog, not both")
        extra.append("tlog=" + quote(str(tlog), safe="/"))
    if realtime and "lockstep" not in u.params:
        extra.append("lockstep=0")
    if not extra:
        return uri
    return uri + ("&" if "?" in uri else "?") + "&".join(extra)


def _set_realtime_priority(prio: int) -> None:
    """SCHED_FIFO for the calling thread only (Linux applies the policy per thread): set
    after the links opened, so Zenoh's runtime threads stay on the normal policy and only
    the control loop preempts everything else when its tick is due. Refused (no
    privilege, not Linux): say so and go on with the normal policy."""
    if not 1 <= prio <= 99:
        print(f"uam-fc: --rt-priority {prio}: must be 1..99; normal policy kept", file=sys.stderr)
        return
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
    except (AttributeError, OSError) as exc:
        print(f"uam-fc: --rt-priority {prio} refused ({exc}); normal policy kept", file=sys.stderr)


def _close(*links) -> None:
    for link in links:
        if link is not None:
            link.close()


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from .hal.uri import open_arm_link, open_vehicle_link, parse_link_uri
    from .mission import load_mission

    try:
        mf = load_mission(args.mission) if args.mission is not None else None
        plan = mf.mission if mf is not None else None
        vehicle_path = args.vehicle or (plan.vehicle_path if plan is not None else None) or default_vehicle_path()
        vp = load_vehicle(vehicle_path)
        cp = load_controller(args.controller)
        if args.no_estimator:
            cp = dataclasses.replace(cp, features=cp.features.without_estimators())
        arm_rate = 100.0 if args.arm_state_rate is None else args.arm_state_rate
        name = args.vehicle_name or vp.name
        vehicle_uri = _vehicle_uri(args.vehicle_link, tlog=args.tlog, realtime=args.realtime)
        parse_link_uri(args.arm_link)
        if args.no_autostart and plan is None:
            raise ValueError("--no-autostart needs --mission")
        if not 0.0 <= args.lockstep_spin_us <= 1e6:
            raise ValueError(f"--lockstep-spin-us {args.lockstep_spin_us:g}: 0..1000000")
        gcs, cp, convert = build_gcs(args, cp)
    except (ConfigError, ValueError) as exc:
        print(f"uam-fc: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    except OSError as exc:
        print(f"uam-fc: {exc}", file=sys.stderr)
        return EXIT_LINK
    if gcs is not None and not args.gcs_thread:
        gcs.launch()  # its interpreter starts (~1 s) while the vehicle and arm links open
    vehicle = arm = None
    try:
        vehicle = open_vehicle_link(vehicle_uri)
        arm = open_arm_link(args.arm_link, name)
    except (ValueError, LinkError, OSError) as exc:
        _close(vehicle, gcs)
        print(f"uam-fc: {exc}", file=sys.stderr)
        return EXIT_CONFIG if isinstance(exc, ValueError) else EXIT_LINK
    try:
        onboard = Onboard(
            vp, cp, plan, vehicle, arm,
            lockstep=not args.realtime,
            arm_state_rate_hz=arm_rate,
            odometry_timeout_s=cp.failsafe.odometry_timeout if args.odometry_timeout is None else args.odometry_timeout,
            arm_timeout_s=cp.failsafe.arm_timeout if args.arm_timeout is None else args.arm_timeout,
            plant_timeout_s=cp.failsafe.plant_timeout if args.plant_timeout is None else args.plant_timeout,
            lockstep_timeout_s=args.lockstep_timeout,
            lockstep_spin_s=args.lockstep_spin_us * 1e-6,
            connect_timeout_s=args.connect_timeout,
            log_hz=args.log_hz,
            max_mission_time_s=args.max_time,
            log_path=args.log,
            summary_path=args.summary,
            gcs=gcs,
            autostart=not args.no_autostart,
            mission_converter=convert,
        )  # fmt: skip
    except ValueError as exc:
        _close(vehicle, arm, gcs)
        print(f"uam-fc: {exc}", file=sys.stderr)
        return EXIT_CONFIG

    if args.rt_priority is not None:
        _set_realtime_priority(args.rt_priority)

    def on_signal(signum, frame):
        onboard.stop(signum)

    handlers = {}
    if threading.current_thread() is threading.main_thread():
        handlers = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    if gcs is not None:
        if args.gcs_thread:
            sys.setswitchinterval(0.0005)  # the GCS thread hands the interpreter back within 0.5 ms
        try:
            if args.gcs_thread:
                gcs.start()
            else:
                gcs.wait_ready()
        except OSError as exc:
            _close(vehicle, arm)
            print(f"uam-fc: {exc}", file=sys.stderr)
            return EXIT_LINK
    try:
        result = onboard.run()
    except Exception as exc:
        print(f"uam-fc: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        traceback.print_exc()
        return EXIT_INTERNAL
    finally:
        for s, h in handlers.items():
            signal.signal(s, h)
        if gcs is not None:
            gcs.close()
    st = result.stats
    print(
        json.dumps(
            _json_ready(
                {
                    "completed": result.completed,
                    "exit_code": result.exit_code,
                    "reason": result.reason,
                    "mode": st.mode,
                    "ticks": st.ticks,
                    "ticks_per_s_wall": st.ticks_per_s_wall,
                    "latency_p50_s": st.latency.p50_s,
                    "latency_p99_s": st.latency.p99_s,
                    "lateness_p99_s": st.scheduler.lateness_p99_s if st.scheduler is not None else None,
                    "events": [f"{e.t_s:.3f} {e.event}" for e in result.events],
                }
            )
        )
    )
    if result.exit_code != EXIT_OK:
        print(f"uam-fc: {result.reason}", file=sys.stderr)
    return result.exit_code


if __name__ == "__main__":
    sys.exit(main())
