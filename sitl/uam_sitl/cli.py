"""``uam-sitl``: fly a YAML mission in SITL and write metrics, logs and figures.

``--transport mavlink`` (default) runs the plant and the onboard controller as two
processes talking MAVLink (vehicle) and Zenoh (arm), in lockstep unless ``--realtime``;
``--transport inproc`` runs everything in this process. Without a mission, an idle vehicle
waits on the ground for a ground station (real time) until Ctrl-C or SIGTERM.
Exit code 0 only when the mission completed (the sequencer finished and the metrics
recorded no failure: ``uam_sitl.metrics``), 1 otherwise; errors are one line on stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from uam_fc.cli_args import add_config_args
from uam_fc.config import ConfigError
from uam_fc.control.ablation import resolve_ablation
from uam_fc.defaults import file_or_shipped

from .extras import MissingExtra, available, resolve_engine

SUMMARY_KEYS = (
    "completed",
    "failures",
    "sim_time_s",
    "real_time_factor",
    "pos_rms_error_m",
    "ee_rms_error_m",
    "ee_max_error_m",
    "hold_max_deviation_m",
    "disturbance_max_deviation_m",
    "contact_force_rms_error_n",
    "contact_impact_peak_n",
    "contact_loss_fraction",
    "torque_estimate_rmse_nm",
)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="uam-sitl", description=__doc__.splitlines()[0])
    ap.add_argument(
        "mission",
        type=Path,
        nargs="?",
        default=None,
        help="mission YAML (config/missions/*.yaml), or a shipped one by name (mission1); none: idle vehicle",
    )
    ap.add_argument(
        "--transport",
        default="mavlink",
        choices=("mavlink", "inproc"),
        help="mavlink: plant and controller processes over MAVLink + Zenoh; inproc: one process",
    )
    ap.add_argument("--realtime", action="store_true", help="pace to the wall clock (mavlink transport)")
    ap.add_argument(
        "--rt-priority",
        type=int,
        default=None,
        metavar="N",
        help="--realtime: uam-fc's control loop SCHED_FIFO at priority N, uam-plant's at N-1 (mavlink transport; "
        "default 50; 0: the normal policy for both; docs/deploy.md)",
    )
    ap.add_argument(
        "--lockstep-spin-us",
        type=float,
        default=None,
        metavar="US",
        help="lockstep over mavlink: both processes poll their links this long before sleeping "
        "on them, us (default: theirs, 1000; 0: sleep at once)",
    )
    add_config_args(ap, "config/controller/vio.yaml for world.sensors.preset: vio")
    ap.add_argument(
        "--plant",
        type=Path,
        default=None,
        metavar="FILE",
        help="plant overlay YAML whose world: keys replace the mission's, e.g. config/plants/model_errors.yaml "
        "(the plant flies a vehicle the controller is not told about); default: the mission's world",
    )
    ap.add_argument("--seed", type=int, default=None, help="plant seed (default: the mission's world.seed)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default: out/<mission>)")
    ap.add_argument(
        "--engine",
        default=None,
        choices=("mujoco", "rk4"),
        help="plant physics engine (default: mujoco when installed, else rk4)",
    )
    ap.add_argument(
        "--ablation",
        default=None,
        metavar="NAME",
        help="feature preset of the ablation ladder (uam_fc.control.ablation): "
        "pd, pid, kf, ii, thesis, thesis+ff, full (default: the controller file's switches)",
    )
    ap.add_argument("--no-estimator", action="store_true", help="alias of --ablation pd")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument(
        "--log-rate",
        type=float,
        default=None,
        metavar="HZ",
        help="rows per second of the merged log (default: one per controller log tick, 100 Hz); "
        "1000 logs every physics step, the controller's columns held from its last row",
    )
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.add_argument("--timeout", type=float, default=900.0, help="wall-time limit of a mavlink run, s")
    g = ap.add_argument_group("ground station (mavlink transport; docs/gcs.md)")
    g.add_argument(
        "--gcs",
        action="append",
        default=None,
        metavar="URL",
        help="GCS endpoint of the controller, repeatable (default: config/gcs.yaml: UDP 14550 and 14540)",
    )
    g.add_argument("--gcs-config", type=Path, default=None, help="GCS link YAML (default: config/gcs.yaml)")
    g.add_argument("--no-gcs", action="store_true", help="no ground-station link")
    g.add_argument("--signing-key", type=Path, default=None, help="MAVLink 2 signing key file: signing on")
    g.add_argument(
        "--params-overlay", type=Path, default=None, help="parameter overlay YAML (loaded, saved on request)"
    )
    g.add_argument(
        "--wait-for-gcs",
        action="store_true",
        help="with a mission: idle on the ground with it loaded until a ground station starts it (real time)",
    )
    return ap


def fc_args(args) -> list[str]:
    """The options to hand to uam-fc: the controller overlays, the ground-station ones, the
    loop's scheduling policy."""
    out: list[str] = []
    for f in getattr(args, "controller_overlay", None) or ():
        out += ["--controller-overlay", str(f)]
    if args.rt_priority is not None:
        out += ["--rt-priority", str(args.rt_priority)]
    out += plant_args(args)
    for url in args.gcs or ():
        out += ["--gcs", url]
    if args.gcs_config is not None:
        out += ["--gcs-config", str(args.gcs_config)]
    if args.no_gcs:
        out.append("--no-gcs")
    if args.signing_key is not None:
        out += ["--signing-key", str(args.signing_key)]
    if args.params_overlay is not None:
        out += ["--params-overlay", str(args.params_overlay)]
    return out


def plant_policy_args(args, realtime: bool | None = None) -> list[str]:
    """``--rt-priority`` for uam-plant in real time: one below uam-fc's (1 at least; 0 when
    uam-fc runs the normal policy). The plant stands for the physical world, which never runs
    late, so it too preempts the normal processes; one below the controller, so that on a
    shared core the loop under test is the one that keeps its deadline and the plant's own
    lateness is measured (its summary's ``realtime.kept_clock``) rather than hidden in the
    controller's figures (docs/deploy.md)."""
    if not (args.realtime if realtime is None else realtime):
        return []
    from uam_fc.realtime import DEFAULT_PRIORITY

    fc = DEFAULT_PRIORITY if args.rt_priority is None else int(args.rt_priority)
    return ["--rt-priority", str(0 if fc <= 0 else max(1, fc - 1))]


def plant_args(args) -> list[str]:
    """The options to hand to uam-plant (uam-fc takes them too)."""
    if getattr(args, "lockstep_spin_us", None) is not None:
        return ["--lockstep-spin-us", repr(float(args.lockstep_spin_us))]
    return []


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        args.engine, note = resolve_engine(args.engine, "uam-sitl")
    except MissingExtra as exc:
        print(exc, file=sys.stderr)
        return 2
    if note:
        print(note, file=sys.stderr)
    if not args.no_figures and not available("matplotlib"):
        print("uam-sitl: matplotlib is not installed (pip install 'uam-fc[sim]'): no figures", file=sys.stderr)
        args.no_figures = True
    args.mission = file_or_shipped(args.mission)
    if args.mission is None or args.wait_for_gcs:
        return _idle(args)
    try:
        args.ablation = resolve_ablation(args.ablation, args.no_estimator)
        out = args.out or Path("out") / (args.mission.stem + ("" if args.ablation is None else f"-{args.ablation}"))
        if args.transport == "inproc":
            from .runner import RunOptions, run_mission

            res = run_mission(
                args.mission,
                RunOptions(
                    transport="inproc",
                    ablation=args.ablation,
                    seed=args.seed,
                    out_dir=out,
                    engine=args.engine,
                    vehicle_path=args.vehicle,
                    controller_path=args.controller,
                    plant_path=args.plant,
                    progress=not args.quiet,
                    controller_overlays=tuple(args.controller_overlay),
                    write_figures=not args.no_figures,
                    log_hz=args.log_rate,
                    write_ulog=True,
                ),
            )
            metrics, out_dir = res.metrics, res.out_dir
        else:
            from .sitl_run import run_sitl

            metrics, out_dir = run_sitl(args, out)
    except (ConfigError, ValueError, OSError, RuntimeError) as exc:
        print(f"uam-sitl: {exc}", file=sys.stderr)
        return 2 if isinstance(exc, (ConfigError, ValueError)) else 1
    print(json.dumps({k: metrics.get(k) for k in SUMMARY_KEYS}, indent=2))
    print(f"metrics: {out_dir / 'metrics.json'}")
    print(f"log:     {out_dir / 'log.npz'}")
    if (out_dir / "flight.ulg").exists():
        print(f"ulog:    {out_dir / 'flight.ulg'}")
    if (out_dir / "vehicle_link.tlog").exists():
        print(f"tlog:    {out_dir / 'vehicle_link.tlog'}")
    if not args.no_figures:
        print(f"figures: {out_dir}/*.png")
    return 0 if metrics["completed"] else 1


def _idle(args) -> int:
    from .sitl_run import run_idle

    try:
        return run_idle(args)
    except (ConfigError, ValueError, OSError, RuntimeError) as exc:
        print(f"uam-sitl: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
