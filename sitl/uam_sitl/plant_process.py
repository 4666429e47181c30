"""``uam-plant``: the simulated vehicle as a process, the time master of SITL.

The plant side of ``docs/sitl_protocol.md``. :class:`PlantProcess` owns a
:class:`~uam_sitl.plant.Plant` and the plant ends of the two HAL links (vehicle: MAVLink
over TCP, the plant listens; arm: Zenoh, the plant listens), and runs one of two loops:

**Lockstep** (default). Simulated time starts at 0 and advances 1 ms per step ``k``:

1. ``k > 0``: step the physics 1 ms with the latest accepted commands;
2. publish what :meth:`Plant.step` returned as due at the new time ``t``, in this order:
   arm state (arm link), ``ODOMETRY`` (``send_state``), ``HIL_SENSOR`` (``send_imu``).
   Nothing is due at ``t = 0`` (no step has run), so with the default sensor rates the
   first ``HIL_SENSOR`` is at 2 ms, the first ``ODOMETRY`` at 4 ms, the first arm state at
   10 ms, and the physics runs disarmed until the first answer;
3. after a ``HIL_SENSOR`` stamped ``t``: wait (wall time, at most ``lockstep_timeout_s``)
   for the actuator command stamped ``t``, and when ``t`` is a multiple of
   ``1/arm_cmd_rate_hz`` also for the arm command stamped ``t``. Commands stamped before ``t`` are stale: dropped
   and counted; commands stamped after ``t`` (impossible from a lockstep controller) are
   dropped and counted as ``future_commands``. On timeout the plant keeps the last command,
   counts a ``lockstep_timeouts`` and steps on. Each wait polls its link for up to
   ``lockstep_spin_s`` (``--lockstep-spin-us``, 1 ms from the command line) before it
   blocks (see ``docs/sitl_protocol.md``).

Stamps are compared in integer microseconds (``round(t_s * 1e6)``, as MAVLink carries them).

Delayed sensors (``world.sensors`` latencies, ``docs/sensors.md``): every sample goes out at
the step the plant's sensors deliver it, stamped with the time it was measured. The
controller ticks on the ``HIL_SENSOR`` stamps, so with an IMU delay its ``t`` is the IMU's
measurement time (it trails the plant's by that delay; jitter bunches or spaces the ticks,
one per step at most, and the exchange above is keyed on the stamp, so it never stalls).
Arm states are held until the ``HIL_SENSOR`` stamped ``t_s + lag`` on the arm-state grid
(``lag``: :func:`~uam_sitl.sensor_delay.lockstep_arm_lag_s`, whole arm periods, 0 without
an arm delay: the step that measures them, as before), which the controller is told
(``--arm-state-delay``): it waits for that state at that tick, and no arm state is in flight
at any other tick.

**Real time** (``lockstep=False``). Steps are paced to a :class:`MonotonicClock` at 1 kHz
on absolute deadlines ``t0 + n dt``; the plant never waits for commands and applies the
newest ones polled before each step. After a stall longer than one period the missed
deadlines are skipped and counted (``skipped_steps``), never caught up in a burst, so
simulated time then lags wall time by the skipped periods. Step lateness (start minus
deadline) is measured.

Either loop starts only once the controller is connected (the vehicle link, then the arm
link, each within ``connect_timeout_s``): before that nothing advances. It ends when the
controller closes the vehicle link after having connected ("controller disconnected",
exit 0), at ``max_time_s`` ("max time reached", 0), on :meth:`PlantProcess.stop`
("stopped", 0; thread-safe, the CLI calls it on SIGTERM/SIGINT), when nobody connects
("... did not connect ...", 3) or when the plant fails (non-finite state, 1). On every
exit path the truth log (``log_path``, npz, one :func:`~uam_sitl.plant_log.plant_log_row`
per ``1/log_hz`` of simulated time, at ``t`` multiples of ``1/log_hz`` like the
controller's rows) and the summary (``summary_path``, JSON of :meth:`PlantResult.to_dict`)
are written.

Exit codes: :data:`EXIT_OK` 0, :data:`EXIT_PLANT_FAILURE` 1, :data:`EXIT_USAGE` 2 (bad
arguments, configuration files or link URIs; CLI only), :data:`EXIT_NO_CONTROLLER` 3.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import signal
import sys
import threading
import time
import traceback
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlencode, urlsplit, urlunsplit

from uam_fc.config import ConfigError, VehicleParams, default_vehicle_path, load_vehicle
from uam_fc.flight_log import ColumnLog
from uam_fc.hal import LinkError, LinkStats, MonotonicClock
from uam_fc.hal.base import DEFAULT_LOCKSTEP_SPIN_S, spin_poll
from uam_fc.messages import ActuatorCommand, ArmCommand, ArmState

from .engines import ENGINES
from .extras import MissingExtra, resolve_engine
from .plant import Plant, PlantError
from .plant_log import plant_log_row
from .sensor_delay import lockstep_arm_lag_s
from .world import World, load_world

__all__ = [
    "EXIT_OK",
    "EXIT_PLANT_FAILURE",
    "EXIT_USAGE",
    "EXIT_NO_CONTROLLER",
    "DEFAULT_VEHICLE_LINK",
    "DEFAULT_ARM_LINK",
    "PlantProcessError",
    "RealtimeStats",
    "PlantResult",
    "PlantProcess",
    "PlantConfig",
    "build_parser",
    "resolve_config",
    "main",
]

EXIT_OK = 0
EXIT_PLANT_FAILURE = 1
EXIT_USAGE = 2
EXIT_NO_CONTROLLER = 3

DEFAULT_VEHICLE_LINK = "mavlink+tcp://127.0.0.1:4560"
DEFAULT_ARM_LINK = "zenoh://127.0.0.1:7447"
DEFAULT_ARM_CMD_RATE_HZ = 100.0

REASON_DISCONNECTED = "controller disconnected"
REASON_MAX_TIME = "max time reached"
REASON_STOPPED = "stopped"

# Longest single blocking call: bounds how late stop() and a closed link are noticed.
_SLICE_S = 0.05
# Lateness histogram (real time): 10 us bins up to 100 ms, the last bin collects the rest.
_LATE_BIN_S = 1e-5
_LATE_BINS = 10001


class PlantProcessError(ValueError):
    """Invalid PlantProcess configuration (rates, timeouts, links)."""


@dataclass(frozen=True, slots=True)
class RealtimeStats:
    """Pacing of a real-time run. Lateness = step start minus its deadline (s, >= 0);
    ``late_steps`` started more than one period (1 ms) late; ``skipped_steps`` deadlines
    were dropped after stalls (simulated time lags wall time by that many periods).
    Percentiles come from a 10 us histogram."""

    skipped_steps: int
    late_steps: int
    lateness_mean_s: float
    lateness_p50_s: float
    lateness_p99_s: float
    lateness_max_s: float


@dataclass(frozen=True, slots=True)
class PlantResult:
    """Outcome of :meth:`PlantProcess.run` (also the ``--summary`` JSON, see :meth:`to_dict`).

    ``steps``: physics steps taken (``sim_time_s = steps * dt``). ``wall_time_s``: the
    whole :meth:`PlantProcess.run`; ``loop_wall_time_s``: from the controller's connection
    to the end. ``exchanges``: actuator
    commands accepted with the expected stamp (lockstep), ``arm_exchanges`` likewise for
    arm commands; in real time ``commands_applied``/``arm_commands_applied`` count the
    commands applied. ``lockstep_timeouts = actuator_timeouts + arm_timeouts``.
    ``stale_*``: commands stamped before the step they arrived for (dropped);
    ``future_commands``: stamped after it (dropped). ``vehicle_link``/``arm_link``: the
    plant ends' :class:`LinkStats` at the end. ``rejected_*``: commands the plant refused
    (:class:`~uam_sitl.plant.PlantStatus`). ``peer_lockstep``: lockstep flag of the last
    HIL_ACTUATOR_CONTROLS (MAVLink only, else None). ``error``: traceback of an internal
    error (exit 1), else None.
    """

    exit_code: int
    reason: str
    lockstep: bool
    steps: int
    sim_time_s: float
    wall_time_s: float
    loop_wall_time_s: float
    exchanges: int
    arm_exchanges: int
    commands_applied: int
    arm_commands_applied: int
    lockstep_timeouts: int
    actuator_timeouts: int
    arm_timeouts: int
    stale_actuator_commands: int
    stale_arm_commands: int
    future_commands: int
    rejected_actuator_commands: int
    rejected_arm_commands: int
    log_rows: int
    vehicle_link: LinkStats
    arm_link: LinkStats
    peer_lockstep: bool | None
    realtime: RealtimeStats | None
    error: str | None = None

    @property
    def steps_per_s_wall(self) -> float | None:
        """Plant steps per second of wall time in the loop (connection wait excluded)."""
        return self.steps / self.loop_wall_time_s if self.loop_wall_time_s > 0.0 else None

    def to_dict(self) -> dict:
        """JSON-ready dict: every field (links and real-time stats as nested dicts), plus
        ``exit`` (= ``exit_code``), ``stale_commands`` (their sum) and
        ``steps_per_s_wall``."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["vehicle_link"] = dataclasses.asdict(self.vehicle_link)
        d["arm_link"] = dataclasses.asdict(self.arm_link)
        d["realtime"] = None if self.realtime is None else dataclasses.asdict(self.realtime)
        d["exit"] = self.exit_code
        d["stale_commands"] = self.stale_actuator_commands + self.stale_arm_commands
        d["steps_per_s_wall"] = self.steps_per_s_wall
        return d


class _Abort(Exception):
    """Leave the loop: ``reason`` and exit code."""

    def __init__(self, code: int, reason: str) -> None:
        super().__init__(reason)
        self.code = code
        self.reason = reason


def _us(t_s: float) -> int:
    return int(round(t_s * 1e6))


def _steps_per(rate_hz: float, dt: float, what: str) -> int:
    """Whole number of plant steps in one period of ``rate_hz``."""
    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0.0):
        raise PlantProcessError(f"{what} must be a positive rate in Hz, got {rate_hz!r}")
    n = 1.0 / (rate_hz * dt)
    if n < 1.0 - 1e-9 or abs(n - round(n)) > 1e-6:
        raise PlantProcessError(
            f"{what} = {rate_hz:g} Hz must divide the plant rate {1.0 / dt:g} Hz by a whole number"
        )
    return int(round(n))


class PlantProcess:
    """The plant loop over the HAL (see the module docstring for the protocol).

    Args:
        vp: vehicle parameters; ``world``: :class:`~uam_sitl.world.World`; ``seed``: sensor noise seed;
            ``engine``: ``"mujoco"`` or ``"rk4"`` (passed to :class:`Plant`).
        vehicle_link: plant side :class:`~uam_fc.hal.PlantVehicleLink` (e.g.
            ``open_plant_vehicle_link(uri)``); ``arm_link``: plant side
            :class:`~uam_fc.hal.PlantArmLink`. The caller owns and closes both.
        lockstep: True for lockstep, False for real time (keyword, required).
        arm_cmd_rate_hz: rate of the controller's arm loop (Hz); lockstep waits for an arm
            command at every ``HIL_SENSOR`` whose time is a multiple of its period, which
            must therefore be a multiple of the IMU period.
        lockstep_timeout_s: bound of each lockstep wait (s, wall time).
        lockstep_spin_s: poll the links this long (s, wall) before each blocking lockstep
            wait (:func:`~uam_fc.hal.base.spin_poll`); ``uam-plant`` sets
            ``DEFAULT_LOCKSTEP_SPIN_S``, 0 (default) for a controller in this process.
        connect_timeout_s: how long to wait for the controller on each link (s).
        max_time_s: stop once simulated time reaches this (s), None: no limit.
        log_hz: truth log rate (Hz of simulated time; divides 1 kHz).
        log_path, summary_path: where :meth:`run` writes the truth log (npz) and the
            summary (JSON) on exit; None: not written.
        clock: real-time pacing clock (default: a new :class:`MonotonicClock`).
    """

    def __init__(
        self,
        vp: VehicleParams,
        world: World | None,
        seed: int,
        engine: str,
        vehicle_link,
        arm_link,
        *,
        lockstep: bool,
        arm_cmd_rate_hz: float,
        lockstep_timeout_s: float = 2.0,
        lockstep_spin_s: float = 0.0,
        connect_timeout_s: float = 10.0,
        max_time_s: float | None = None,
        log_hz: float = 100.0,
        log_path: str | Path | None = None,
        summary_path: str | Path | None = None,
        clock=None,
    ) -> None:
        if not isinstance(lockstep, bool):
            raise PlantProcessError(f"lockstep must be True or False, got {lockstep!r}")
        for name, v in (("lockstep_timeout_s", lockstep_timeout_s), ("connect_timeout_s", connect_timeout_s)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise PlantProcessError(f"{name} must be > 0 s, got {v!r}")
        if not (isinstance(lockstep_spin_s, (int, float)) and 0.0 <= lockstep_spin_s <= 1.0):
            raise PlantProcessError(f"lockstep_spin_s must be in [0, 1] s, got {lockstep_spin_s!r}")
        if max_time_s is not None and not (
            isinstance(max_time_s, (int, float)) and math.isfinite(max_time_s) and max_time_s >= 0.0
        ):
            raise PlantProcessError(f"max_time_s must be >= 0 s or None, got {max_time_s!r}")
        if vehicle_link is None or arm_link is None:
            raise PlantProcessError("PlantProcess needs both a vehicle link and an arm link")
        self.plant = Plant(vp, world, engine=engine, seed=seed)
        dt = self.plant.dt
        self._step_us = _us(dt)
        self._arm_div = _steps_per(arm_cmd_rate_hz, dt, "arm_cmd_rate_hz")
        self._log_div = _steps_per(log_hz, dt, "log_hz")
        imu_div = max(1, int(round(1.0 / (self.plant.world.sensors.imu_rate_hz * dt))))
        if lockstep and self._arm_div % imu_div:
            raise PlantProcessError(
                f"lockstep: the arm command period ({self._arm_div * dt * 1e3:g} ms) must be a "
                f"multiple of the IMU period ({imu_div * dt * 1e3:g} ms), or arm ticks fall "
                "between controller ticks"
            )
        self.vehicle_link = vehicle_link
        self.arm_link = arm_link
        self.lockstep = lockstep
        self.arm_cmd_rate_hz = float(arm_cmd_rate_hz)
        self.lockstep_timeout_s = float(lockstep_timeout_s)
        self.lockstep_spin_s = float(lockstep_spin_s) if lockstep else 0.0
        self.connect_timeout_s = float(connect_timeout_s)
        self.max_time_s = None if max_time_s is None else float(max_time_s)
        self._max_k = None if max_time_s is None else int(math.floor(max_time_s / dt + 1e-9))
        self.log_path = None if log_path is None else Path(log_path)
        self.summary_path = None if summary_path is None else Path(summary_path)
        self._clock = clock
        self._stop = threading.Event()
        self._ran = False
        self._log = ColumnLog()
        self._backlog: deque[ActuatorCommand] = deque()
        self._arm_backlog: deque[ArmCommand] = deque()
        # Lockstep: arm states wait for the HIL_SENSOR stamped (their stamp + lag), on the
        # arm-state grid, so a delayed arm state never races the controller's ticks.
        s = self.plant.world.sensors
        self.arm_state_lag_s = lockstep_arm_lag_s(s.arm_latency_ms, s.arm_jitter_ms, s.arm_rate_hz, dt)
        self._arm_lag_us = _us(self.arm_state_lag_s)
        self._arm_state_us = _us(max(1, int(round(1.0 / (s.arm_rate_hz * dt)))) * dt)  # the sensors' arm divisor
        self._arm_held: deque[ArmState] = deque()
        # No arm command can come before the controller has an arm state (lockstep.py): the
        # plant waits for arm commands only once it has sent one (at once without a lag).
        self._arm_released = False
        self._connected_once = False
        # counters
        self._exchanges = self._arm_exchanges = 0
        self._applied = self._arm_applied = 0
        self._act_timeouts = self._arm_timeouts = 0
        self._stale_act = self._stale_arm = self._future = 0
        self._skipped = self._late = 0
        self._late_sum = self._late_max = 0.0
        self._late_hist = [0] * _LATE_BINS if not lockstep else None
        self._late_count = 0
        self._t_loop0: float | None = None

    # ------------------------------------------------------------------ control
    def stop(self) -> None:
        """Ask :meth:`run` to finish (log written, exit 0); safe from any thread or a
        signal handler. Noticed within ~50 ms, also while waiting for the controller."""
        self._stop.set()

    def truth_log(self) -> dict:
        """The truth log so far, one numpy array per column (``t`` in s)."""
        return self._log.arrays()

    # ------------------------------------------------------------------ run
    def run(self) -> PlantResult:
        """Connect, run the loop until an end condition, write log and summary; never
        raises for link or plant trouble (the result says what happened)."""
        if self._ran:
            raise PlantProcessError("PlantProcess.run() can be called only once")
        self._ran = True
        t_wall0 = time.perf_counter()
        self._t_loop0 = None
        error = None
        try:
            self._wait_for_controller()
            self._t_loop0 = time.perf_counter()
            if self.lockstep:
                self._run_lockstep()
            else:
                self._run_realtime()
            code, reason = EXIT_OK, REASON_STOPPED  # loops leave through _Abort only
        except _Abort as a:
            code, reason = a.code, a.reason
        except (PlantError, ValueError, LinkError, FloatingPointError) as exc:
            code, reason = EXIT_PLANT_FAILURE, f"plant failure at t = {self.plant.t_s:.3f} s: {exc}"
        except Exception as exc:  # a bug: report it, but keep the log
            code, reason = EXIT_PLANT_FAILURE, f"internal error: {type(exc).__name__}: {exc}"
            error = traceback.format_exc()
        t_end = time.perf_counter()
        wall = t_end - t_wall0
        loop_wall = 0.0 if self._t_loop0 is None else t_end - self._t_loop0
        if self.log_path is not None:
            try:
                self.log_path.parent.mkdir(parents=True, exist_ok=True)
                self._log.save(self.log_path)
            except OSError as exc:
                code = code or EXIT_PLANT_FAILURE
                reason = f"{reason}; cannot write the truth log {self.log_path}: {exc}"
        result = self._result(code, reason, wall, loop_wall, error)
        if self.summary_path is not None:
            try:
                self.summary_path.parent.mkdir(parents=True, exist_ok=True)
                self.summary_path.write_text(json.dumps(result.to_dict(), indent=2) + "\n")
            except OSError as exc:
                result = dataclasses.replace(
                    result,
                    exit_code=result.exit_code or EXIT_PLANT_FAILURE,
                    reason=f"{result.reason}; cannot write the summary {self.summary_path}: {exc}",
                )
        return result

    def _result(self, code: int, reason: str, wall: float, loop_wall: float, error: str | None) -> PlantResult:
        st = self.plant.status()
        rt = None
        if not self.lockstep:
            n = self._late_count
            rt = RealtimeStats(
                skipped_steps=self._skipped,
                late_steps=self._late,
                lateness_mean_s=self._late_sum / n if n else 0.0,
                lateness_p50_s=self._late_percentile(0.50),
                lateness_p99_s=self._late_percentile(0.99),
                lateness_max_s=self._late_max,
            )
        return PlantResult(
            exit_code=code,
            reason=reason,
            lockstep=self.lockstep,
            steps=st.steps,
            sim_time_s=self.plant.t_s,
            wall_time_s=wall,
            loop_wall_time_s=loop_wall,
            exchanges=self._exchanges,
            arm_exchanges=self._arm_exchanges,
            commands_applied=self._applied,
            arm_commands_applied=self._arm_applied,
            lockstep_timeouts=self._act_timeouts + self._arm_timeouts,
            actuator_timeouts=self._act_timeouts,
            arm_timeouts=self._arm_timeouts,
            stale_actuator_commands=self._stale_act,
            stale_arm_commands=self._stale_arm,
            future_commands=self._future,
            rejected_actuator_commands=st.rejected_actuator_commands,
            rejected_arm_commands=st.rejected_arm_commands,
            log_rows=len(self._log),
            vehicle_link=self.vehicle_link.stats(),
            arm_link=self.arm_link.stats(),
            peer_lockstep=getattr(self.vehicle_link, "peer_lockstep", None),
            realtime=rt,
            error=error,
        )

    # ------------------------------------------------------------------ connecting
    def _wait_link(self, link, what: str) -> None:
        deadline = time.monotonic() + self.connect_timeout_s
        wait = getattr(link, "wait_connected", None)
        while not link.connected:
            if self._stop.is_set():
                raise _Abort(EXIT_OK, REASON_STOPPED)
            if self._connected_once:
                # Service the vehicle link meanwhile so a closed connection is noticed.
                self._backlog.extend(self.vehicle_link.poll_actuators())
                if not self.vehicle_link.connected:
                    raise _Abort(EXIT_OK, REASON_DISCONNECTED)
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                raise _Abort(
                    EXIT_NO_CONTROLLER,
                    f"{what} did not connect within {self.connect_timeout_s:g} s",
                )
            if wait is not None:
                wait(min(remaining, _SLICE_S))
            else:
                time.sleep(min(remaining, 0.005))

    def _wait_for_controller(self) -> None:
        self._wait_link(self.vehicle_link, "controller (vehicle link)")
        self._connected_once = True
        self._wait_link(self.arm_link, "controller (arm link)")

    def _check_running(self) -> None:
        if self._stop.is_set():
            raise _Abort(EXIT_OK, REASON_STOPPED)
        if not self.vehicle_link.connected:
            raise _Abort(EXIT_OK, REASON_DISCONNECTED)

    # ------------------------------------------------------------------ lockstep
    def _wait_actuator(self, t_us: int) -> ActuatorCommand | None:
        veh = self.vehicle_link
        return self._wait_stamped(t_us, self._backlog, veh.poll_actuators, veh.wait_actuators,
                                  self._check_running, "_exchanges", "_act_timeouts", "_stale_act")

    def _wait_arm(self, t_us: int) -> ArmCommand | None:
        return self._wait_stamped(t_us, self._arm_backlog, self.arm_link.poll_commands, self.arm_link.wait_command,
                                  self._service_vehicle, "_arm_exchanges", "_arm_timeouts", "_stale_arm")

    def _service_vehicle(self) -> None:
        """While waiting for an arm command: service the vehicle link (notices a closed
        connection); what it brings is kept for the next actuator wait."""
        self._backlog.extend(self.vehicle_link.poll_actuators())
        self._check_running()

    def _wait_stamped(self, t_us: int, backlog: deque, poll_all, wait_one, on_empty,
                      exchanged: str, timed_out: str, stale: str):
        """The command stamped ``t_us``: from ``backlog`` first, then from the link, polled
        (``poll_all``) for ``lockstep_spin_s`` and then waited on (``wait_one``) in slices,
        calling ``on_empty`` after each empty slice, ``lockstep_timeout_s`` in all (then
        None). Older commands are stale, newer ones future: dropped. The three names are
        the counters of an exchange, a timeout and a stale command."""
        if not backlog and self.lockstep_spin_s:
            backlog.extend(spin_poll(poll_all, self.lockstep_spin_s))
        deadline = time.monotonic() + self.lockstep_timeout_s
        while True:
            if backlog:
                cmd = backlog.popleft()
            else:
                remaining = deadline - time.monotonic()
                if remaining <= 0.0:
                    setattr(self, timed_out, getattr(self, timed_out) + 1)
                    return None
                cmd = wait_one(min(remaining, _SLICE_S))
                if cmd is None:
                    on_empty()
                    continue
            c_us = _us(cmd.t_s)
            if c_us == t_us:
                setattr(self, exchanged, getattr(self, exchanged) + 1)
                return cmd
            if c_us < t_us:
                setattr(self, stale, getattr(self, stale) + 1)
            else:
                self._future += 1

    def _publish(self, meas):
        """Send the delivered measurements (arm state, odometry, IMU), each stamped with the
        time it was measured; returns the IMU sample that went out, or None.

        Lockstep: an arm state is held until the ``HIL_SENSOR`` stamped ``t_s + lag`` on
        the arm-state grid (:func:`~uam_sitl.sensor_delay.lockstep_arm_lag_s`; without a
        delay lag 0: the step that measures it) and sent just before it."""
        if meas.arm is not None:
            if self.lockstep:
                self._arm_held.append(meas.arm)
            else:
                self.arm_link.send_state(meas.arm)
        odo, imu = meas.odometry, meas.imu
        if self.lockstep and self._arm_held and imu is not None:
            t_us = _us(imu.t_s)
            if t_us % self._arm_state_us == 0:
                held, floor = self._arm_held, t_us - self._arm_lag_us
                while held and _us(held[0].t_s) <= floor:
                    self.arm_link.send_state(held.popleft())
                    self._arm_released = True
        if odo is None and imu is None:
            return None
        vl = self.vehicle_link
        with vl.batch():
            if odo is not None:
                vl.send_state(odo)
            if imu is not None:
                vl.send_imu(imu)
        return imu

    def _run_lockstep(self) -> None:
        plant, log = self.plant, self._log
        log_div, max_k = self._log_div, self._max_k
        arm_us = self._arm_div * self._step_us
        act = arm_cmd = None
        k = 0
        while True:
            meas = plant.step(act, arm_cmd) if k > 0 else plant.sensors_due()
            act = arm_cmd = None
            imu = self._publish(meas)
            if k % log_div == 0:  # while the controller works on what was just sent
                log.add(plant_log_row(plant))
            if imu is not None:
                # The controller's tick is the IMU sample's stamp: the time it was measured
                # (k * step_us without an IMU delay). Its answers carry that stamp.
                t_us = _us(imu.t_s)
                act = self._wait_actuator(t_us)
                if t_us % arm_us == 0 and self._arm_released:
                    arm_cmd = self._wait_arm(t_us)
            if max_k is not None and k >= max_k:
                raise _Abort(EXIT_OK, REASON_MAX_TIME)
            self._check_running()
            k += 1

    # ------------------------------------------------------------------ real time
    def _note_lateness(self, late: float) -> None:
        late = max(0.0, late)
        self._late_count += 1
        self._late_sum += late
        if late > self._late_max:
            self._late_max = late
        if late > self.plant.dt:
            self._late += 1
        self._late_hist[min(_LATE_BINS - 1, int(late / _LATE_BIN_S))] += 1

    def _late_percentile(self, p: float) -> float:
        n = self._late_count
        if not n or self._late_hist is None:
            return 0.0
        target = p * n
        acc = 0
        for i, c in enumerate(self._late_hist):
            acc += c
            if acc >= target:
                return min((i + 1) * _LATE_BIN_S, self._late_max)
        return self._late_max

    def _run_realtime(self) -> None:
        plant, log, veh, arm = self.plant, self._log, self.vehicle_link, self.arm_link
        clock = self._clock if self._clock is not None else MonotonicClock()
        dt, log_div, max_k = plant.dt, self._log_div, self._max_k
        t0 = clock.now_s()
        slot = 0  # deadline of the next step: t0 + slot * dt
        k = 0
        while True:
            deadline = t0 + slot * dt
            clock.sleep_until(deadline)
            self._note_lateness(clock.now_s() - deadline)
            if k > 0:
                acts = veh.poll_actuators()
                if self._backlog:
                    acts = [*self._backlog, *acts]
                    self._backlog.clear()
                cmds = arm.poll_commands()
                act = acts[-1] if acts else None
                arm_cmd = cmds[-1] if cmds else None
                self._applied += act is not None
                self._arm_applied += arm_cmd is not None
                meas = plant.step(act, arm_cmd)
            else:
                meas = plant.sensors_due()
            self._publish(meas)
            if k % log_div == 0:
                log.add(plant_log_row(plant))
            if max_k is not None and k >= max_k:
                raise _Abort(EXIT_OK, REASON_MAX_TIME)
            self._check_running()
            k += 1
            slot += 1
            behind = int((clock.now_s() - (t0 + slot * dt)) / dt)
            if behind >= 1:  # a stall: drop the missed deadlines instead of bursting
                self._skipped += behind
                slot += behind


# ---------------------------------------------------------------------- command line
@dataclass(frozen=True)
class PlantConfig:
    """What the command line resolves to (see :func:`resolve_config`)."""

    vp: VehicleParams
    world: World
    seed: int
    engine: str
    vehicle_name: str
    vehicle_link_uri: str
    arm_link_uri: str
    lockstep: bool
    arm_cmd_rate_hz: float
    lockstep_timeout_s: float
    lockstep_spin_s: float
    connect_timeout_s: float
    max_time_s: float | None
    log_path: Path | None
    summary_path: Path | None
    mission_source: str | None
    log_hz: float = 100.0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="uam-plant",
        description="Simulated aerial manipulator (SITL plant): listens for uam-fc on the "
        "vehicle (MAVLink/TCP) and arm (Zenoh) links and is the time master in lockstep.",
    )
    ap.add_argument("--mission", type=Path, default=None,
                    help="mission YAML: its world: section (and its vehicle unless --vehicle); "
                    "omitted: ground only, default sensors (idle vehicle)")
    ap.add_argument("--vehicle", type=Path, default=None,
                    help="vehicle YAML (default: the mission's, else config/vehicle.yaml)")
    ap.add_argument("--plant", type=Path, default=None, metavar="FILE",
                    help="plant overlay YAML: its world: keys replace the mission's (config/plants/*.yaml)")
    ap.add_argument("--controller", type=Path, default=None,
                    help="controller YAML, read for rates.arm_hz (default: config/controller.yaml)")
    ap.add_argument("--engine", default=None, choices=ENGINES,
                    help="physics engine (default: mujoco when installed, else rk4)")
    ap.add_argument("--seed", type=int, default=None,
                    help="sensor noise seed (default: the mission's world.seed, else 0)")
    ap.add_argument("--vehicle-link", default=DEFAULT_VEHICLE_LINK, metavar="URI",
                    help=f"plant side of the vehicle link, listens (default {DEFAULT_VEHICLE_LINK})")
    ap.add_argument("--arm-link", default=DEFAULT_ARM_LINK, metavar="URI",
                    help=f"plant side of the arm link, listens (default {DEFAULT_ARM_LINK})")
    ap.add_argument("--vehicle-name", default=None, metavar="NAME",
                    help="<vehicle> in the Zenoh keys uam/<vehicle>/arm/... "
                    "(default: the vehicle file's name)")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", dest="lockstep", action="store_true", default=True,
                      help="the plant is the time master and waits for the controller (default)")
    mode.add_argument("--realtime", dest="lockstep", action="store_false",
                      help="pace to the monotonic clock at 1 kHz, never wait for commands")
    ap.add_argument("--arm-cmd-rate", type=float, default=None, metavar="HZ",
                    help="controller arm loop rate (default: the controller file's rates.arm_hz, else 100)")
    ap.add_argument("--lockstep-timeout", type=float, default=2.0, metavar="S",
                    help="bound of each lockstep wait, wall time (default 2)")
    ap.add_argument("--lockstep-spin-us", type=float, default=DEFAULT_LOCKSTEP_SPIN_S * 1e6, metavar="US",
                    help="lockstep: poll the links this long before sleeping on them, us "
                    "(default %(default)g; 0: sleep at once)")
    ap.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                    help="wait this long for the controller on each link (default 10)")
    ap.add_argument("--max-time", type=float, default=None, metavar="S", help="stop at this simulated time")
    ap.add_argument("--log", type=Path, default=None, metavar="PATH", help="truth log (npz, --log-hz rows per second)")
    ap.add_argument("--log-hz", type=float, default=100.0, metavar="HZ",
                    help="truth log rows per second of simulated time, dividing the 1 kHz step (default "
                    "%(default)g; 1000: every physics step). Each row carries the extremes of the steps since "
                    "the row before, whatever the rate")
    ap.add_argument("--summary", type=Path, default=None, metavar="PATH", help="summary JSON")
    ap.add_argument("--tlog", type=Path, default=None, metavar="PATH",
                    help="MAVLink .tlog of the vehicle link (tlog= of the URI)")
    ap.add_argument("--quiet", action="store_true", help="no status lines on stderr")
    return ap


def _with_tlog(uri: str, tlog: Path | None) -> str:
    if tlog is None:
        return uri
    parts = urlsplit(uri)
    if parts.scheme.lower() != "mavlink+tcp":
        raise ValueError(f"--tlog needs a mavlink+tcp vehicle link, got {uri!r}")
    query = "&".join(q for q in (parts.query, urlencode({"tlog": str(tlog)})) if q)
    return urlunsplit(parts._replace(query=query))


def resolve_config(args: argparse.Namespace) -> PlantConfig:
    """Load the files named by ``args`` (from :func:`build_parser`); raises
    :class:`~uam_fc.config.ConfigError` or ``ValueError`` with a readable message."""
    world, mission_vehicle, source = World(), None, None
    plant_path = getattr(args, "plant", None)
    if args.mission is not None:
        from uam_fc.mission import load_mission

        mf = load_mission(args.mission)
        world = load_world(args.mission, plant_path)
        mission_vehicle, source = mf.mission.vehicle_path, mf.source
    elif plant_path is not None:
        world = load_world(None, plant_path)
    if not 0.0 <= args.lockstep_spin_us <= 1e6:
        raise ValueError(f"--lockstep-spin-us {args.lockstep_spin_us:g}: 0..1000000")
    seed = world.seed if args.seed is None else int(args.seed)
    vp = load_vehicle(args.vehicle or mission_vehicle or default_vehicle_path())
    if args.arm_cmd_rate is not None:
        arm_hz = float(args.arm_cmd_rate)
    else:
        from uam_fc.control.params import default_controller_path, load_controller

        path = args.controller
        if path is None and not default_controller_path().is_file():
            arm_hz = DEFAULT_ARM_CMD_RATE_HZ
        else:
            arm_hz = float(load_controller(path).rates.arm_hz)
    return PlantConfig(
        vp=vp,
        world=world,
        seed=seed,
        engine=_engine(args.engine),
        vehicle_name=args.vehicle_name or vp.name,
        vehicle_link_uri=_with_tlog(args.vehicle_link, args.tlog),
        arm_link_uri=args.arm_link,
        lockstep=bool(args.lockstep),
        arm_cmd_rate_hz=arm_hz,
        lockstep_timeout_s=float(args.lockstep_timeout),
        lockstep_spin_s=float(args.lockstep_spin_us) * 1e-6,
        connect_timeout_s=float(args.connect_timeout),
        max_time_s=args.max_time,
        log_path=args.log,
        summary_path=args.summary,
        mission_source=source,
        log_hz=float(args.log_hz),
    )


def _engine(asked: str | None) -> str:
    """The engine to fly (:func:`uam_sitl.extras.resolve_engine`); its note on stderr."""
    engine, note = resolve_engine(asked, "uam-plant")
    if note:
        print(note, file=sys.stderr, flush=True)
    return engine


def _say(quiet: bool, msg: str) -> None:
    if not quiet:
        print(f"uam-plant: {msg}", file=sys.stderr, flush=True)


def main(argv=None) -> int:
    """``uam-plant``: exit codes as the module docstring; errors are one line on stderr.

    SIGTERM and SIGINT stop the run cleanly (truth log and summary written, exit 0), also
    while the links open or the controller is awaited.
    """
    args = build_parser().parse_args(argv)
    from uam_fc.hal import open_plant_arm_link, open_plant_vehicle_link

    stop_requested = threading.Event()
    holder: list[PlantProcess] = []

    def _on_signal(signum, frame):
        stop_requested.set()
        if holder:
            holder[0].stop()

    previous = {}
    for sig in (signal.SIGTERM, signal.SIGINT):
        try:
            previous[sig] = signal.signal(sig, _on_signal)
        except ValueError:  # not the main thread: PlantProcess.stop() is still available
            pass
    vehicle = arm = None
    try:
        try:
            cfg = resolve_config(args)
            vehicle = open_plant_vehicle_link(cfg.vehicle_link_uri)
            arm = open_plant_arm_link(cfg.arm_link_uri, cfg.vehicle_name)
            proc = PlantProcess(
                cfg.vp, cfg.world, cfg.seed, cfg.engine, vehicle, arm,
                lockstep=cfg.lockstep,
                arm_cmd_rate_hz=cfg.arm_cmd_rate_hz,
                lockstep_timeout_s=cfg.lockstep_timeout_s,
                lockstep_spin_s=cfg.lockstep_spin_s,
                connect_timeout_s=cfg.connect_timeout_s,
                max_time_s=cfg.max_time_s,
                log_path=cfg.log_path,
                summary_path=cfg.summary_path,
                log_hz=cfg.log_hz,
            )  # fmt: skip
        except MissingExtra as exc:  # one line naming the extra
            print(exc, file=sys.stderr, flush=True)
            return EXIT_USAGE
        except (ConfigError, ValueError, LinkError, OSError) as exc:
            print(f"uam-plant: {exc}", file=sys.stderr, flush=True)
            return EXIT_USAGE
        holder.append(proc)
        if stop_requested.is_set():
            proc.stop()
        _say(args.quiet, f"{'lockstep' if cfg.lockstep else 'real time'}, {cfg.engine}, seed {cfg.seed}, "
             f"world {cfg.mission_source or 'default (ground only)'}"
             f"{f' with plant overlay {args.plant}' if args.plant is not None else ''}; waiting for the controller on "
             f"{cfg.vehicle_link_uri} and {cfg.arm_link_uri}")  # fmt: skip
        res = proc.run()
    finally:
        for link in (arm, vehicle):
            if link is not None:
                link.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if res.error:
        print(res.error, file=sys.stderr, end="", flush=True)
    quiet = args.quiet and res.exit_code == EXIT_OK  # a failure is always reported
    _say(quiet, f"{res.reason} at t = {res.sim_time_s:.3f} s ({res.steps} steps, "
         f"{res.lockstep_timeouts} lockstep timeouts, wall {res.wall_time_s:.2f} s)")  # fmt: skip
    return res.exit_code


if __name__ == "__main__":
    sys.exit(main())
