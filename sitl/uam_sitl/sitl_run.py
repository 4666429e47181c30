"""The mavlink transport of ``uam-sitl``: launch both processes, merge, write outputs."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from uam_fc.config import default_vehicle_path, load_vehicle
from uam_fc.control.ablation import ablation_of, apply_ablation
from uam_fc.control.params import load_controller
from uam_fc.flight_log import merge_logs
from uam_fc.mission import load_mission
from uam_fc.mission_check import check_contact_yaw, check_mission_arm
from uam_fc.onboard.cli import build_parser as fc_parser

from .cli import fc_args, plant_args, plant_policy_args
from .extras import resolve_engine
from .extremes import EXTREME_COLUMNS
from .flight_ulog import FLIGHT_ULOG, append_truth
from .launch import ChildSet, LaunchError, free_port, launch
from .nav_fit import warn_nav_fit
from .outputs import write_outputs
from .sensor_delay import lockstep_arm_lag_s
from .world import load_world

__all__ = ["run_sitl", "run_idle"]


def run_sitl(args, out: Path) -> tuple[dict, Path]:
    mf = load_mission(args.mission)
    log_rate = getattr(args, "log_rate", None)
    args.engine = resolve_engine(args.engine, "uam-sitl")[0]  # the plant gets it by name
    plant_path = getattr(args, "plant", None)
    world = load_world(args.mission, plant_path)
    vp = load_vehicle(args.vehicle or mf.mission.vehicle_path or default_vehicle_path())  # fail early, one line
    check_mission_arm(mf, vp.arm)
    for w in check_contact_yaw(mf, vp):  # refuses a contact beyond the yaw authority
        print(f"warning: {w}", file=sys.stderr)
    cp = load_controller(args.controller, getattr(args, "controller_overlay", None) or ())
    nav_warnings = warn_nav_fit(world.sensors, cp.nav)
    if args.ablation is not None:
        cp = apply_ablation(cp, args.ablation)  # what uam-fc flies with --ablation (for the records)
    feats = cp.features
    t0 = time.perf_counter()
    res = launch(
        args.mission,
        out,
        vehicle_path=args.vehicle,
        controller_path=args.controller,
        seed=args.seed,
        engine=args.engine,
        ablation=args.ablation,
        realtime=args.realtime,
        extra_fc_args=fc_args(args) + ["--ulog", str(out / FLIGHT_ULOG)],
        arm_state_rate_hz=world.sensors.arm_state_rate_hz,
        arm_cmd_rate_hz=cp.rates.arm_hz,
        timeout_s=args.timeout,
        arm_state_delay_s=0.0
        if args.realtime
        else lockstep_arm_lag_s(
            world.sensors.arm_latency_ms, world.sensors.arm_jitter_ms, world.sensors.arm_state_rate_hz, 1e-3
        ),
        extra_plant_args=plant_args(args)
        + plant_policy_args(args)
        + ([] if log_rate is None else ["--log-hz", repr(float(log_rate))]),
        plant_path=plant_path,
    )
    wall = time.perf_counter() - t0
    fc_log = dict(np.load(res["fc_log"]))
    plant_log = dict(np.load(res["plant_log"]))
    if (out / FLIGHT_ULOG).exists():  # the plant's truth beside the controller's topics
        append_truth(out / FLIGHT_ULOG, plant_log)
    # Each controller row joins the plant's truth at the plant time it computed from
    # (t_plant), in lockstep and in real time alike.
    # The plant's per-step extremes are folded over the plant rows no controller row joined.
    # A plant logging faster than the controller (--log-rate) gives one row per plant row.
    fc_hz = float(fc_parser().get_default("log_hz"))
    per_plant = log_rate is not None and log_rate > fc_hz
    merge_report: dict = {}
    arrays = merge_logs(fc_log, plant_log, extremes=EXTREME_COLUMNS, per_plant_row=per_plant, report=merge_report)
    fs, ps = res["fc_summary"], res["plant_summary"]
    sim_time = float(ps.get("sim_time_s", 0.0))
    # As --transport inproc does, the real-time factor is taken over the simulation loop:
    # from the controller's connection to the plant's last step. The whole command
    # (interpreters starting, Zenoh sessions opening, logs written) is launch_wall_time_s.
    loop_wall = float(ps.get("loop_wall_time_s") or 0.0) or wall
    head = {
        "mission": mf.mission.name,
        "transport": "mavlink",
        "realtime": bool(args.realtime),
        "engine": args.engine,
        "ablation": ablation_of(feats),
        "estimator": bool(feats.torque_estimator or feats.force_estimator),
        "seed": int(world.seed if args.seed is None else args.seed),
        "sim_time_s": sim_time,
        "wall_time_s": loop_wall,
        "real_time_factor": sim_time / loop_wall if loop_wall > 0 else None,
        "launch_wall_time_s": wall,
    }
    extra = {
        "links": {
            "vehicle_fc": fs.get("links", {}).get("vehicle"),
            "arm_fc": fs.get("links", {}).get("arm"),
            "vehicle_plant": ps.get("vehicle_link"),
            "arm_plant": ps.get("arm_link"),
        },
        "lockstep_timeouts": ps.get("lockstep_timeouts"),
        "stale_commands": ps.get("stale_commands"),
        "fc_rejected_samples": fs.get("fc", {}).get("rejected_samples"),
        "fc_control_faults": fs.get("fc", {}).get("control_faults"),
        "failsafe_events": fs.get("events"),
        "sequencer_warnings": fs.get("sequencer_warnings", []),
        "controller_warnings": nav_warnings,
        "tlog": str(res["tlog"]),
    }
    # uam-fc logs at its default --log-hz (launch does not set it).
    metrics = write_outputs(
        arrays,
        mf,
        world,
        out,
        head,
        sequencer_done=bool(fs.get("completed")) and res["fc_exit"] == 0,
        log_hz=float(log_rate) if per_plant else fc_hz,
        figures=not args.no_figures,
        extra=extra,
        sequencer_failures=fs.get("sequencer_failures", []),
        merge_report=merge_report,
    )
    return metrics, out


def run_idle(args) -> int:
    """An idle vehicle on the ground, in real time, until Ctrl-C/SIGTERM; with
    ``--wait-for-gcs`` the mission is loaded (and its world simulated) for a ground station."""
    import signal
    import sys

    out = args.out or Path("out") / "idle"
    out.mkdir(parents=True, exist_ok=True)
    mav_port, zenoh_port = free_port(), free_port()
    common = ["--vehicle", str(args.vehicle)] if args.vehicle else []
    mission = ["--mission", str(args.mission)] if args.mission is not None else []
    plant_overlay = ["--plant", str(args.plant)] if getattr(args, "plant", None) is not None else []
    children = ChildSet()
    stop: list[int] = []
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda signum, frame: stop.append(signum))

    def links(who: str) -> list:
        """Real time, the two links on loopback, and where ``who`` writes its log and summary."""
        mav, zen = f"mavlink+tcp://127.0.0.1:{mav_port}", f"zenoh://127.0.0.1:{zenoh_port}"
        log, summary = str(out / f"{who}_log.npz"), str(out / f"{who}_summary.json")
        return ["--realtime", "--vehicle-link", mav, "--arm-link", zen, "--log", log, "--summary", summary]

    plant = children.start(
        "uam-plant",
        [
            sys.executable,
            "-m",
            "uam_sitl.plant_process",
            *common,
            *mission,
            *plant_overlay,
            *links("plant"),
            *plant_policy_args(args, realtime=True),
        ],
        out,
    )
    fc_mission = [*mission, "--no-autostart"] if mission else []
    fc_mission += ["--ablation", args.ablation] if args.ablation else []
    fc_mission += ["--no-estimator"] if args.no_estimator else []
    fc = children.start(
        "uam-fc",
        [
            sys.executable,
            "-m",
            "uam_fc.onboard",
            *common,
            *fc_mission,
            *fc_args(args),
            *links("fc"),
            "--tlog",
            str(out / "vehicle_link.tlog"),
        ],
        out,
    )
    if args.no_gcs:
        where = "no ground-station link (--no-gcs)"
    else:
        from uam_fc.gcs.config import load_gcs_config

        urls = args.gcs or [e.url for e in load_gcs_config(args.gcs_config).endpoints]
        where = "ground station: MAVLink 2 to " + ", ".join(urls)
    print(
        f"uam-sitl: idle vehicle on the ground (plant pid {plant.proc.pid}, controller pid {fc.proc.pid}); "
        f"{where}; Ctrl-C to stop",
        file=sys.stderr,
    )
    try:
        while not stop:
            for c in (plant, fc):
                rc = c.proc.poll()
                if rc is not None:
                    raise LaunchError(f"{c.name} exited with code {rc}:\n{c.tail()}")
            time.sleep(0.1)
    finally:
        children.stop()
    return 0
