"""Fly a YAML mission: plant + flight controller + mission sequencer, in lockstep.

``run_mission`` is the in-process transport (``--transport inproc``): one process, one
thread, simulated time, faster than real time and deterministic for a given seed. It
writes ``metrics.json``, the time-series log ``log.npz`` and the figures to ``out_dir``.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uam_fc.config import VehicleParams, default_vehicle_path, load_vehicle
from uam_fc.control.ablation import ablation_of, apply_ablation
from uam_fc.control.params import ControllerParams, load_controller
from uam_fc.control.touchdown import TouchdownModel
from uam_fc.flight_controller import FlightController, Setpoints
from uam_fc.flight_log import ColumnLog, fc_log_row
from uam_fc.mission import MissionFile, load_mission
from uam_fc.mission_check import check_contact_yaw, check_mission_arm
from uam_fc.model.arm import Arm
from uam_fc.trajectory import MissionSequencer, StartState, mission_time_limit, nominal_duration

from .flight_ulog import finish_ulog, open_flight_ulog, record_tick
from .nav_fit import warn_nav_fit
from .outputs import write_outputs
from .plant import Plant
from .plant_log import plant_log_row
from .world import World, load_world

__all__ = ["RunOptions", "RunResult", "run_mission"]


@dataclass(frozen=True)
class RunOptions:
    transport: str = "inproc"
    ablation: str | None = None  # a preset of uam_fc.control.ablation; None: the controller file's switches
    seed: int | None = None
    out_dir: Path = Path("out")
    engine: str = "mujoco"
    vehicle_path: Path | None = None
    controller_path: Path | None = None
    controller_overlays: tuple = ()  # partial controller files merged over it, in order
    plant_path: Path | None = None  # plant overlay (world: keys replacing the mission's), e.g. config/plants/*.yaml
    progress: bool = True
    write_figures: bool = True
    write_log: bool = True  # log.npz (metrics.json is always written)
    max_time_s: float | None = None  # stop early (tests); the run then does not complete
    max_wall_s: float | None = None  # wall-time limit (campaigns); a run stopped by it has wall_time_limit true
    # rows per second of the log; None: one per controller tick that reads setpoints (100 Hz). A rate
    # above that (1000: every physics step) logs plant rows on its grid, the controller's columns held.
    log_hz: float | None = None
    write_ulog: bool = False  # flight.ulg (the ULog of uam_fc.ulog) beside log.npz


@dataclass(frozen=True)
class RunResult:
    metrics: dict
    out_dir: Path
    log: dict


class _Progress:
    def __init__(self, total_s: float, enabled: bool):
        self.total = max(total_s, 1e-9)
        self.enabled = bool(enabled)
        # On a terminal redraw in place every percent; elsewhere (CI logs) a line per 10 %.
        self.tty = sys.stderr.isatty()
        self.last = -1

    def update(self, t: float) -> None:
        if not self.enabled:
            return
        pct = int(100 * min(1.0, t / self.total))
        if not self.tty:
            pct -= pct % 10
        if pct == self.last:
            return
        self.last = pct
        bar = "#" * (pct // 4) + "." * (25 - pct // 4)
        end = "" if self.tty else "\n"
        sys.stderr.write(f"\r[{bar}] {pct:3d}%  t = {t:6.2f} / {self.total:.2f} s{end}")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _diverged(p_ned, p_ref_ned) -> bool:
    """The safety stop of the in-process loop: the true position is not finite or more than
    2 m from the reference (on floats: the numpy form costs ~8 us per logged tick). The
    metrics' ``diverged`` failure is at 0.5 m (:data:`uam_sitl.metrics.DIVERGED_M`); the
    run goes on past that so its log shows what followed."""
    x0, x1, x2 = p_ned
    r0, r1, r2 = p_ref_ned.tolist() if isinstance(p_ref_ned, np.ndarray) else p_ref_ned
    if not (math.isfinite(x0) and math.isfinite(x1) and math.isfinite(x2)):
        return True
    d0, d1, d2 = x0 - r0, x1 - r1, x2 - r2
    return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) > 2.0


def _steps_per_row(log_hz: float, dt: float) -> int:
    """Physics steps per log row at ``log_hz`` (it must divide the physics rate)."""
    div = round(1.0 / (float(log_hz) * dt))
    if not (math.isfinite(log_hz) and log_hz > 0 and div >= 1 and abs(div * dt * log_hz - 1.0) < 1e-6):
        raise ValueError(f"log rate {log_hz!r} Hz must divide the physics rate {1.0 / dt:g} Hz")
    return div


def run_mission(mission_path: str | Path, opts: RunOptions = RunOptions()) -> RunResult:
    mf: MissionFile = load_mission(mission_path)
    vehicle_path = opts.vehicle_path or mf.mission.vehicle_path or default_vehicle_path()
    vp: VehicleParams = load_vehicle(vehicle_path)
    check_mission_arm(mf, vp.arm)
    cp: ControllerParams = load_controller(opts.controller_path, opts.controller_overlays)
    if opts.ablation is not None:
        cp = apply_ablation(cp, opts.ablation)
    feats = cp.features
    world: World = load_world(mission_path, opts.plant_path)
    seed = int(world.seed if opts.seed is None else opts.seed)
    if opts.transport != "inproc":
        raise ValueError(f"transport {opts.transport!r} is not available in this build; use --transport inproc")

    nav_warnings = warn_nav_fit(world.sensors, cp.nav)
    plant = Plant(vp, world, engine=opts.engine, seed=seed)
    fc = FlightController(vp, cp)
    arm = Arm(vp.arm)
    # A contact path that needs more yaw torque than the rotors have is refused here.
    yaw_warnings = check_contact_yaw(
        mf, vp, start_yaw=float(world.initial_yaw), start_tool_frd=arm.forward_kinematics(world.initial_q_arm)
    )
    start = StartState(
        np.asarray(world.initial_p_ned), float(world.initial_yaw), arm.forward_kinematics(world.initial_q_arm)
    )
    seq = MissionSequencer(mf.mission, start, TouchdownModel.from_params(cp))
    # Nominal duration for the progress bar; event-driven phases may take longer, so the
    # run itself ends when the sequencer is done (or at the safety limit).
    duration = nominal_duration(mf.mission, start)
    t_limit = mission_time_limit(duration)
    if opts.max_time_s is not None:
        t_limit = min(t_limit, opts.max_time_s)
    fc_div = max(1, round(1.0 / (cp.rates.inner_hz * plant.dt)))
    row_div = None if opts.log_hz is None else _steps_per_row(opts.log_hz, plant.dt)
    fc_row = None  # the controller's columns of the last logged tick, held on the plant's rows between
    progress = _Progress(duration, opts.progress)
    log = ColumnLog()
    ulog = open_flight_ulog(opts.out_dir, cp, vp, mission=mf.mission.name, seed=seed) if opts.write_ulog else None
    rec = ulog.recorder if ulog is not None else None
    phase = None  # the sequencer phase the ULog last reported

    odo = imu = arm_meas = None
    meas = plant.sensors_due()
    odo, imu, arm_meas = meas.odometry, meas.imu, meas.arm
    out = None
    ref = None
    k = 0
    tick = 0
    t_wall0 = time.perf_counter()
    safety_stop = wall_stop = nav_stop = False
    max_wall = opts.max_wall_s
    while True:
        t = plant.t_s
        if k % fc_div == 0:
            # The sequencer and the log run on the controller's outer-loop ticks (100 Hz).
            due = fc.setpoints_due()
            if ref is None or due:
                fb = fc.feedback
                ref = seq.reference(
                    t,
                    in_contact=fb.in_contact,
                    vehicle_p_ned=fc.nav.p_ned if fc.nav.initialized else None,
                    path_rate=fb.path_rate,
                    abort=fb.guard_abort,
                )
                sp = Setpoints.from_reference(ref)
            out = fc.update(t, sp, odometry=odo, imu=imu, arm=arm_meas)
            if rec is not None:
                phase = record_tick(rec, t, fc, out, sp, imu, ref, phase)
            odo = imu = arm_meas = None
            # Rows start once the controller has computed a reference of its own (its first
            # outer-loop tick after the first odometry): before that its p_ref is not one.
            if (due or ref.done) and fc.t_outer is not None:
                row = fc_log_row(fc, out.feedback, ref, t, out.actuators.motors)
                if row_div is None:
                    row.update(plant_log_row(plant))
                    log.add(row)
                    if rec is not None:
                        rec.record_truth(t, row)
                    p_now = row["p_ned"]
                else:  # the plant's rows carry it, on their own grid
                    fc_row = row
                    p_now = plant.airframe_state_tuple()[0:3]
                progress.update(t)
                if _diverged(p_now, fc.p_ref_ned):
                    safety_stop = True
                    break
                if row["nav_lost"]:  # no failsafe module in process: end the run (metrics: nav_lost)
                    nav_stop = True
                    break
                if max_wall is not None and time.perf_counter() - t_wall0 > max_wall:
                    wall_stop = True
                    break
            tick += 1
            if ref.done or t >= t_limit:
                break
            act, arm_cmd = out.actuators, out.arm
        else:
            # Between controller ticks the plant holds the last commands (zero-order hold).
            act = arm_cmd = None
        if row_div is not None and fc_row is not None and k % row_div == 0:
            log.add({**fc_row, **plant_log_row(plant)})
        meas = plant.step(act, arm_cmd)
        if meas.odometry is not None:
            odo = meas.odometry
        if meas.imu is not None:
            imu = meas.imu
        if meas.arm is not None:
            arm_meas = meas.arm
        k += 1
    wall = time.perf_counter() - t_wall0
    progress.close()
    if ulog is not None:
        finish_ulog(ulog, plant.t_s, seq.status())
    arrays = log.arrays()
    metrics = {
        "mission": mf.mission.name,
        "transport": opts.transport,
        "engine": opts.engine,
        "ablation": ablation_of(feats),
        "estimator": bool(feats.torque_estimator or feats.force_estimator),
        "seed": seed,
        "safety_stop": safety_stop,
        "wall_time_limit": wall_stop,
        "sim_time_s": float(plant.t_s),
        "wall_time_s": wall,
        "real_time_factor": float(plant.t_s) / wall if wall > 0 else None,
    }
    # One row per tick that reads setpoints (outer or arm loop) and the last one.
    a, b = fc.outer_div, fc.arm_div
    log_hz = cp.rates.inner_hz * (1.0 / a + 1.0 / b - 1.0 / math.lcm(a, b))
    if row_div is not None:
        log_hz = 1.0 / (row_div * plant.dt)
    status = seq.status()
    metrics = write_outputs(
        arrays,
        mf,
        world,
        Path(opts.out_dir),
        metrics,
        sequencer_done=bool(ref is not None and ref.done and not (safety_stop or wall_stop or nav_stop)),
        log_hz=log_hz,
        figures=opts.write_figures,
        log=opts.write_log,
        extra={"sequencer_warnings": yaw_warnings + list(status.warnings), "controller_warnings": nav_warnings},
        sequencer_failures=[f.to_dict() for f in status.failures],
    )
    out_dir = Path(opts.out_dir)
    return RunResult(metrics, out_dir, arrays)
