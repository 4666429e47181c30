#!/usr/bin/env python3
"""Regenerate the README's results table and figures from the code.

Flies mission 1 and mission 2 in-process with and without the estimators, on both plant
engines (MuJoCo and the RNEA-based CoupledModel + RK4), writes each run to
``out/results/<mission>-<engine>-<est|noest>/``, copies the figures of the MuJoCo runs
with estimators to ``docs/figures/`` and rewrites the table between the
``<!-- results:begin -->`` and ``<!-- results:end -->`` markers of README.md.

    .venv/bin/python bench/results.py            # all eight runs (a few minutes)
    .venv/bin/python bench/results.py --engine mujoco
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "sitl"))

from uam_sitl.runner import RunOptions, run_mission  # noqa: E402

from calibration import calibration_us  # noqa: E402 - bench/calibration.py, the script folder is on sys.path

MISSIONS = {"mission1": ROOT / "config/missions/mission1.yaml", "mission2": ROOT / "config/missions/mission2.yaml"}
COLUMNS = [
    ("disturbance_max_deviation_m", "disturbance max dev [mm]", 1e3, "{:.1f}"),
    ("pos_rms_error_m", "pos RMS [mm]", 1e3, "{:.1f}"),
    ("ee_rms_error_m", "EE RMS [mm]", 1e3, "{:.1f}"),
    ("ee_max_error_m", "EE max [mm]", 1e3, "{:.1f}"),
    ("contact_force_rms_error_n", "force RMS err [N]", 1.0, "{:.3f}"),
    ("contact_loss_fraction", "contact loss", 100.0, "{:.2f} %"),
    ("torque_step_error_0p5s_nm", "torque err @+0.5 s [N m]", 1.0, "{:.4f}"),
    ("torque_estimate_rmse_nm", "torque est RMSE [N m]", 1.0, "{:.4f}"),
    ("real_time_factor", "real-time factor", 1.0, "{:.1f}"),
]


def fmt(metrics: dict, key: str, scale: float, pattern: str) -> str:
    v = metrics.get(key)
    return "-" if v is None else pattern.format(v * scale)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engine", choices=("mujoco", "rk4", "both"), default="both")
    ap.add_argument("--no-readme", action="store_true", help="print the table, do not edit README.md")
    args = ap.parse_args()
    engines = ("mujoco", "rk4") if args.engine == "both" else (args.engine,)
    calib = [calibration_us()]
    rows = []
    for name, path in MISSIONS.items():
        for engine in engines:
            for est in (True, False):
                out = ROOT / "out" / "results" / f"{name}-{engine}-{'est' if est else 'noest'}"
                print(f"== {name} {engine} {'with' if est else 'without'} estimator", flush=True)
                res = run_mission(path, RunOptions(out_dir=out, engine=engine, ablation=None if est else "pd",
                                                   progress=False, write_figures=(engine == "mujoco")))
                m = res.metrics
                rows.append((name, engine, est, m))
                print("   completed", m["completed"], {k: m.get(k) for k, *_ in COLUMNS}, flush=True)
                if engine == "mujoco" and est:
                    dest = ROOT / "docs" / "figures"
                    dest.mkdir(parents=True, exist_ok=True)
                    for png in out.glob("*.png"):
                        shutil.copy(png, dest / f"{name}_{png.name}")
    head = "| mission | engine | estimators | completed | " + " | ".join(c[1] for c in COLUMNS) + " |"
    sep = "|" + "---|" * (4 + len(COLUMNS))
    lines = [head, sep]
    for name, engine, est, m in rows:
        cells = [name, engine, "on" if est else "off", "yes" if m["completed"] else "no"]
        cells += [fmt(m, key, scale, pat) for key, _, scale, pat in COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    calib.append(calibration_us())
    lines.append("")
    lines.append(f"Real-time factors: single runs on a shared 2-core machine whose speed moves; the "
                 f"calibration (1000 float multiplications) read {min(calib):.1f}-{max(calib):.1f} us "
                 f"before and after these runs (~10.6 us when quiet). `bench/bench_fc.py` gives medians.")
    table = "\n".join(lines)
    print(table)
    if not args.no_readme:
        readme = ROOT / "README.md"
        text = readme.read_text()
        a, b = "<!-- results:begin -->", "<!-- results:end -->"
        if a in text and b in text:
            pre, rest = text.split(a, 1)
            _, post = rest.split(b, 1)
            readme.write_text(pre + a + "\n" + table + "\n" + b + post)
            print("README.md updated")
        else:
            print("README.md has no results markers; table not written", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
