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
an arm delay: the step that measures them), which the controller is told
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

This module keeps the two loops and :func:`main`; :mod:`.plant_options` is the command
line, :mod:`.plant_links` the links' side (connecting, publishing, the lockstep exchange of
stamped commands), :mod:`.plant_result` the result, the exit codes (re-exported here) and
the pacing statistics.
"""

from __future__ import annotations

import json
import math
import signal
import sys
import threading
import time
import traceback
from dataclasses import replace
from pathlib import Path

from uam_fc.config import ConfigError, VehicleParams
from uam_fc.flight_log import ColumnLog
from uam_fc.hal import LinkError, MonotonicClock

from .extras import MissingExtra
from .plant import Plant, PlantError
from .plant_links import PlantLinks, us
from .plant_log import plant_log_row
from .plant_options import DEFAULT_ARM_LINK, DEFAULT_VEHICLE_LINK, PlantConfig, build_parser, resolve_config
from .plant_result import (
    EXIT_NO_CONTROLLER,
    EXIT_OK,
    EXIT_PLANT_FAILURE,
    EXIT_USAGE,
    REASON_MAX_TIME,
    REASON_STOPPED,
    LatenessHistogram,
    LoopExit,
    PlantResult,
    RealtimeStats,
)
from .sensor_delay import lockstep_arm_lag_s
from .world import World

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


class PlantProcessError(ValueError):
    """Invalid PlantProcess configuration (rates, timeouts, links)."""


def _steps_per(rate_hz: float, dt: float, what: str) -> int:
    """Whole number of plant steps in one period of ``rate_hz``."""
    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0.0):
        raise PlantProcessError(f"{what} must be a positive rate in Hz, got {rate_hz!r}")
    n = 1.0 / (rate_hz * dt)
    if n < 1.0 - 1e-9 or abs(n - round(n)) > 1e-6:
        raise PlantProcessError(f"{what} = {rate_hz:g} Hz must divide the plant rate {1.0 / dt:g} Hz by a whole number")
    return int(round(n))


def _write(path: Path, write) -> OSError | None:
    """``write(path)`` into a folder made on demand; the OSError it raised, else None."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write(path)
    except OSError as exc:
        return exc
    return None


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
        self._step_us = us(dt)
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
        # Lockstep: arm states wait for the HIL_SENSOR stamped (their stamp + lag), on the
        # arm-state grid, so a delayed arm state never races the controller's ticks.
        s = self.plant.world.sensors
        self.arm_state_lag_s = lockstep_arm_lag_s(s.arm_latency_ms, s.arm_jitter_ms, s.arm_state_rate_hz, dt)
        self.links = PlantLinks(
            vehicle_link,
            arm_link,
            self._stop,
            lockstep=lockstep,
            lockstep_timeout_s=self.lockstep_timeout_s,
            lockstep_spin_s=self.lockstep_spin_s,
            connect_timeout_s=self.connect_timeout_s,
            arm_lag_us=us(self.arm_state_lag_s),
            arm_state_us=us(max(1, int(round(1.0 / (s.arm_state_rate_hz * dt)))) * dt),  # the sensors' arm divisor
        )
        # real-time counters
        self._applied = self._arm_applied = 0
        self._skipped = 0
        self._lateness = None if lockstep else LatenessHistogram(dt)
        self._t_loop0: float | None = None

    # ------------------------------------------------------------------ control
    #: the real-time policy the loop runs with (uam_fc.realtime.Granted.to_dict), set by the CLI
    policy: dict | None = None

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
            self.links.wait_for_controller()
            self._t_loop0 = time.perf_counter()
            if self.lockstep:
                self._run_lockstep()
            else:
                self._run_realtime()
            code, reason = EXIT_OK, REASON_STOPPED  # loops leave through LoopExit only
        except LoopExit as a:
            code, reason = a.code, a.reason
        except (PlantError, ValueError, LinkError, FloatingPointError) as exc:
            code, reason = EXIT_PLANT_FAILURE, f"plant failure at t = {self.plant.t_s:.3f} s: {exc}"
        except Exception as exc:  # a bug: report it, but keep the log
            code, reason = EXIT_PLANT_FAILURE, f"internal error: {type(exc).__name__}: {exc}"
            error = traceback.format_exc()
        t_end = time.perf_counter()
        wall = t_end - t_wall0
        loop_wall = 0.0 if self._t_loop0 is None else t_end - self._t_loop0
        if self.log_path is not None and (exc := _write(self.log_path, self._log.save)) is not None:
            code = code or EXIT_PLANT_FAILURE
            reason = f"{reason}; cannot write the truth log {self.log_path}: {exc}"
        result = self._result(code, reason, wall, loop_wall, error)
        if self.summary_path is not None:
            text = json.dumps(result.to_dict(), indent=2) + "\n"
            if (exc := _write(self.summary_path, lambda path: path.write_text(text))) is not None:
                result = replace(
                    result,
                    exit_code=result.exit_code or EXIT_PLANT_FAILURE,
                    reason=f"{result.reason}; cannot write the summary {self.summary_path}: {exc}",
                )
        return result

    def _result(self, code: int, reason: str, wall: float, loop_wall: float, error: str | None) -> PlantResult:
        st = self.plant.status()
        return PlantResult(
            exit_code=code,
            reason=reason,
            lockstep=self.lockstep,
            steps=st.steps,
            sim_time_s=self.plant.t_s,
            wall_time_s=wall,
            loop_wall_time_s=loop_wall,
            commands_applied=self._applied,
            arm_commands_applied=self._arm_applied,
            rejected_actuator_commands=st.rejected_actuator_commands,
            rejected_arm_commands=st.rejected_arm_commands,
            log_rows=len(self._log),
            realtime=None if self._lateness is None else self._lateness.stats(self._skipped, self.policy),
            error=error,
            **self.links.counts(),
        )

    # ------------------------------------------------------------------ the loops
    def _advance(self, k: int, act, arm_cmd):
        """Step ``k`` of either loop: the physics 1 ms on with ``act`` and ``arm_cmd`` (at
        ``k = 0`` only what is due at t = 0), the measurements out, a truth log row on its
        grid; returns the IMU sample that went out, or None."""
        plant = self.plant
        meas = plant.step(act, arm_cmd) if k > 0 else plant.sensors_due()
        imu = self.links.publish(meas)
        if k % self._log_div == 0:  # in lockstep while the controller works on what was just sent
            self._log.add(plant_log_row(plant))
        return imu

    def _check_end(self, k: int) -> None:
        """Leave the loop after step ``k`` at the time limit, on stop() or when the
        controller has gone."""
        if self._max_k is not None and k >= self._max_k:
            raise LoopExit(EXIT_OK, REASON_MAX_TIME)
        self.links.check_running()

    def _run_lockstep(self) -> None:
        links = self.links
        arm_us = self._arm_div * self._step_us
        act = arm_cmd = None
        k = 0
        while True:
            imu = self._advance(k, act, arm_cmd)
            act = arm_cmd = None
            if imu is not None:
                # The controller's tick is the IMU sample's stamp: the time it was measured
                # (k * step_us without an IMU delay). Its answers carry that stamp.
                t_us = us(imu.t_s)
                act = links.wait_actuator(t_us)
                if t_us % arm_us == 0 and links.arm_released:
                    arm_cmd = links.wait_arm(t_us)
            self._check_end(k)
            k += 1

    def _run_realtime(self) -> None:
        clock = self._clock if self._clock is not None else MonotonicClock()
        dt, links, lateness = self.plant.dt, self.links, self._lateness
        t0 = clock.now_s()
        slot = 0  # deadline of the next step: t0 + slot * dt
        k = 0
        act = arm_cmd = None
        while True:
            deadline = t0 + slot * dt
            clock.sleep_until(deadline)
            lateness.note(clock.now_s() - deadline)
            if k > 0:
                act, arm_cmd = links.newest_commands()
                self._applied += act is not None
                self._arm_applied += arm_cmd is not None
            self._advance(k, act, arm_cmd)
            self._check_end(k)
            k += 1
            slot += 1
            behind = int((clock.now_s() - (t0 + slot * dt)) / dt)
            if behind >= 1:  # a stall: drop the missed deadlines instead of bursting
                self._skipped += behind
                slot += behind


def _say(quiet: bool, msg: str) -> None:
    if not quiet:
        print(f"uam-plant: {msg}", file=sys.stderr, flush=True)


def main(argv=None) -> int:
    """``uam-plant``: exit codes as :mod:`.plant_result`; errors are one line on stderr.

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
        if not cfg.lockstep and (cfg.rt_priority or cfg.cpu is not None):
            from uam_fc.realtime import apply_policy

            granted, warning = apply_policy(cfg.rt_priority, cfg.cpu, who="uam-plant")  # the loop's thread
            if warning is not None:
                print(warning, file=sys.stderr, flush=True)
            proc.policy = granted.to_dict()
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
