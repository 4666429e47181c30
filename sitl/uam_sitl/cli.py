"""``uam-sitl``: fly a YAML mission and write metrics, a log and figures.

Exit code 0 only when the mission completed; errors are one line on stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from uam_fc.config import ConfigError


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="uam-sitl", description=__doc__.splitlines()[0])
    ap.add_argument("mission", type=Path, help="mission YAML (config/missions/*.yaml)")
    ap.add_argument("--transport", default="inproc", choices=("inproc",), help="inproc: one process, lockstep")
    ap.add_argument("--vehicle", type=Path, default=None, help="vehicle YAML (default: the mission's, else config/vehicle.yaml)")
    ap.add_argument("--controller", type=Path, default=None, help="controller YAML (default: config/controller.yaml)")
    ap.add_argument("--seed", type=int, default=None, help="plant seed (default: the mission's world.seed)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default: out/<mission>)")
    ap.add_argument("--engine", default="mujoco", choices=("mujoco", "rk4"), help="plant physics engine")
    ap.add_argument("--no-estimator", action="store_true", help="ablation: no disturbance estimate, no feedforward")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from .runner import RunOptions, run_mission

    out = args.out or Path("out") / (args.mission.stem + ("-noest" if args.no_estimator else ""))
    opts = RunOptions(
        transport=args.transport,
        estimator=not args.no_estimator,
        seed=args.seed,
        out_dir=out,
        engine=args.engine,
        vehicle_path=args.vehicle,
        controller_path=args.controller,
        progress=not args.quiet,
        write_figures=not args.no_figures,
    )
    try:
        res = run_mission(args.mission, opts)
    except (ConfigError, ValueError, OSError) as exc:
        print(f"uam-sitl: {exc}", file=sys.stderr)
        return 2
    m = res.metrics
    keys = ("completed", "sim_time_s", "real_time_factor", "pos_rms_error_m", "ee_rms_error_m", "ee_max_error_m",
            "hold_max_deviation_m", "contact_force_rms_error_n", "contact_loss_fraction", "torque_estimate_rmse_nm")
    print(json.dumps({k: m.get(k) for k in keys}, indent=2))
    print(f"metrics: {res.out_dir / 'metrics.json'}")
    print(f"log:     {res.out_dir / 'log.npz'}")
    if not args.no_figures:
        print(f"figures: {res.out_dir}/*.png")
    return 0 if m["completed"] else 1


if __name__ == "__main__":
    sys.exit(main())
