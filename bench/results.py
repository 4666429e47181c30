#!/usr/bin/env python3
"""Regenerate the README's results: the ablation ladder over many plant seeds.

Flies mission 1 and mission 2 in-process for every preset of the ablation ladder
(``uam_fc.control.ablation``) on the nominal plant and on the ``model_errors`` plant
(``config/plants/``), each over a range of plant seeds, on a process pool. Every cell of the
tables is the median and the worst over the seeds. It writes ``out/results/results.json``
(every run's metrics), copies the figures of one reference run to ``docs/figures/`` and
rewrites the text between the ``<!-- results:begin -->`` and ``<!-- results:end -->``
markers of README.md (neither with ``--no-readme``).

Seeds: the report uses seeds 10000-10009, which no tuning looked at; tune on 0-999
(``--seeds 0:10 --no-readme``).

    .venv/bin/python bench/results.py                      # 7 x 2 x 2 x 10 runs, ~20 min on 2 cores
    .venv/bin/python bench/results.py --seeds 0:10 --no-readme --ablations thesis,full
    .venv/bin/python bench/results.py --from-json out/results/results.json   # re-tabulate, no flying
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "sitl"))

from calibration import calibration_us  # noqa: E402 - bench/calibration.py, the script folder is on sys.path

MISSIONS = {"mission1": ROOT / "config/missions/mission1.yaml", "mission2": ROOT / "config/missions/mission2.yaml"}
PLANTS = {"nominal": ROOT / "config/plants/nominal.yaml", "model_errors": ROOT / "config/plants/model_errors.yaml"}
LADDER = ("pd", "pid", "kf", "ii", "thesis", "thesis+ff", "full")
REPORT_SEEDS = range(10000, 10010)

# (metric, header, scale, format) per mission; every one is "smaller is better".
COLUMNS = {
    "mission1": [
        ("hold_max_deviation_m", "hold max [mm]", 1e3, "{:.2f}"),
        ("disturbance_max_deviation_m", "after torque step max [mm]", 1e3, "{:.2f}"),
        ("pos_rms_error_m", "pos RMS [mm]", 1e3, "{:.2f}"),
        ("torque_estimate_rmse_nm", "torque est RMSE [N m]", 1.0, "{:.3f}"),
    ],
    "mission2": [
        ("ee_rms_error_m", "EE RMS [mm]", 1e3, "{:.2f}"),
        ("ee_max_error_m", "EE max [mm]", 1e3, "{:.1f}"),
        ("contact_force_rms_error_n", "force RMS err [N]", 1.0, "{:.3f}"),
        ("contact_impact_peak_n", "impact peak [N]", 1.0, "{:.2f}"),
        ("contact_loss_fraction", "contact loss", 100.0, "{:.1f} %"),
        ("pos_rms_error_m", "vehicle pos RMS [mm]", 1e3, "{:.1f}"),
        ("hold_max_deviation_m", "vehicle hold max [mm]", 1e3, "{:.1f}"),
        ("torque_estimate_rmse_nm", "torque est RMSE [N m]", 1.0, "{:.3f}"),
    ],
}
# The metric the ratio to the `pid` row is given for.
HEADLINE = {"mission1": "hold_max_deviation_m", "mission2": "ee_rms_error_m"}

# The targets: (ablation, mission, plant or None for both, metric, bound, what it is).
TARGETS = [
    ("thesis", "mission1", "nominal", "hold_max_deviation_m", 0.003, "hold <= 3 mm"),
    ("thesis", "mission1", "model_errors", "hold_max_deviation_m", 0.005, "hold <= 5 mm"),
    ("thesis", "mission2", None, "ee_rms_error_m", 0.005, "EE RMS <= 5 mm"),
    ("thesis", "mission2", None, "contact_force_rms_error_n", 0.5, "force RMS <= 0.5 N (sensorless)"),
    ("full", "mission1", "nominal", "hold_max_deviation_m", 0.002, "hold <= 2 mm"),
    ("full", "mission1", "model_errors", "hold_max_deviation_m", 0.004, "hold <= 4 mm"),
    ("full", "mission2", None, "ee_rms_error_m", 0.003, "EE RMS <= 3 mm"),
    ("full", "mission2", None, "ee_max_error_m", 0.010, "EE max <= 10 mm"),
    ("full", "mission2", None, "contact_force_rms_error_n", 0.15, "force RMS <= 0.15 N"),
    ("full", "mission2", None, "impact_ratio", 1.5, "impact peak <= 1.5 x commanded"),
]
M2_FORCE_N = 2.0  # mission 2's commanded force, for the impact ratio


def _run(job: tuple) -> tuple:
    """One run in a worker process: returns the job and its metrics (or the error)."""
    mission, plant, ablation, seed, out_dir, figures = job
    from uam_sitl.runner import RunOptions, run_mission

    t0 = time.perf_counter()
    try:
        res = run_mission(MISSIONS[mission], RunOptions(
            seed=seed, ablation=ablation, plant_path=PLANTS[plant], out_dir=Path(out_dir), progress=False,
            write_figures=figures))
        m = dict(res.metrics)
    except Exception as exc:  # a run that raises is a failed run, not a crashed table
        m = {"completed": False, "failures": [{"kind": "exception", "t_s": None, "detail": repr(exc)}]}
    m["wall_s"] = time.perf_counter() - t0
    return job, m


def _stats(values: list) -> tuple[float | None, float | None]:
    v = [x for x in values if x is not None and math.isfinite(x)]
    return (statistics.median(v), max(v)) if v else (None, None)


def _cell(values: list, scale: float, pattern: str) -> str:
    med, worst = _stats(values)
    if med is None:
        return "-"
    return f"{pattern.format(med * scale)} ({pattern.format(worst * scale)})"


def tables(runs: list[dict], ablations, plants, n_seeds: int) -> str:
    lines = []
    for mission, cols in COLUMNS.items():
        lines.append(f"**{mission}**, median (worst) of {n_seeds} seeds:")
        lines.append("")
        head = ["plant", "ablation", "ok", *(c[1] for c in cols), f"{HEADLINE[mission].split('_')[0]} / pid"]
        lines.append("| " + " | ".join(head) + " |")
        lines.append("|" + "---|" * len(head))
        for plant in plants:
            pid_med = _stats([r["metrics"].get(HEADLINE[mission]) for r in runs
                              if r["mission"] == mission and r["plant"] == plant and r["ablation"] == "pid"])[0]
            for ab in ablations:
                rs = [r["metrics"] for r in runs if r["mission"] == mission and r["plant"] == plant and r["ablation"] == ab]
                ok = sum(bool(m.get("completed")) for m in rs)
                cells = [plant, f"`{ab}`", f"{ok}/{len(rs)}"]
                cells += [_cell([m.get(k) for m in rs], s, p) for k, _, s, p in cols]
                med = _stats([m.get(HEADLINE[mission]) for m in rs])[0]
                cells.append("-" if med is None or not pid_med else f"{med / pid_med:.2f}")
                lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def failures_text(runs: list[dict]) -> str:
    counts: dict[tuple, int] = {}
    for r in runs:
        for f in r["metrics"].get("failures") or []:
            key = (r["mission"], r["plant"], r["ablation"], f.get("kind"))
            counts[key] = counts.get(key, 0) + 1
    if not counts:
        return "No run recorded a failure."
    items = [f"{m} / {p} / `{a}`: {k} in {n} run{'s' if n > 1 else ''}" for (m, p, a, k), n in sorted(counts.items())]
    return "Failures recorded: " + "; ".join(items) + "."


def targets_text(runs: list[dict]) -> str:
    lines = ["| preset | mission | plant | target | median | worst | met (median) |", "|---|---|---|---|---|---|---|"]
    for ab, mission, plant, key, bound, what in TARGETS:
        for pl in ((plant,) if plant else ("nominal", "model_errors")):
            rs = [r["metrics"] for r in runs if r["ablation"] == ab and r["mission"] == mission and r["plant"] == pl]
            if not rs:
                continue
            if key == "impact_ratio":
                vals = [None if m.get("contact_impact_peak_n") is None else m["contact_impact_peak_n"] / M2_FORCE_N
                        for m in rs]
                scale, pat = 1.0, "{:.2f}"
            else:
                vals = [m.get(key) for m in rs]
                scale, pat = (1e3, "{:.2f} mm") if key.endswith("_m") else (1.0, "{:.3f} N")
            med, worst = _stats(vals)
            if med is None:
                lines.append(f"| `{ab}` | {mission} | {pl} | {what} | - | - | no data |")
                continue
            lines.append(f"| `{ab}` | {mission} | {pl} | {what} | {pat.format(med * scale)} | "
                         f"{pat.format(worst * scale)} | {'yes' if med <= bound else '**no**'} |")
    return "\n".join(lines)


def full_vs_thesis_text(runs: list[dict]) -> str:
    """The issue's rule: `full` must beat `thesis` on every hold and EE figure (medians)."""
    worse = []
    for mission, keys in (("mission1", ("hold_max_deviation_m", "disturbance_max_deviation_m")),
                          ("mission2", ("ee_rms_error_m", "ee_max_error_m"))):
        for plant in ("nominal", "model_errors"):
            for key in keys:
                f = _stats([r["metrics"].get(key) for r in runs if r["ablation"] == "full" and r["mission"] == mission
                            and r["plant"] == plant])[0]
                t = _stats([r["metrics"].get(key) for r in runs if r["ablation"] == "thesis" and r["mission"] == mission
                            and r["plant"] == plant])[0]
                if f is None or t is None:
                    continue
                if not f < t:
                    worse.append(f"{mission}/{plant} {key}: full {f * 1e3:.2f} mm vs thesis {t * 1e3:.2f} mm")
    if not worse:
        return "`full` beats `thesis` on every hold and EE median."
    return "`full` does **not** beat `thesis` on: " + "; ".join(worse) + "."


def parse_seeds(text: str) -> range:
    a, _, b = text.partition(":")
    return range(int(a), int(b)) if b else range(int(a), int(a) + 1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default=f"{REPORT_SEEDS.start}:{REPORT_SEEDS.stop}",
                    help="plant seeds A:B (half open; default %(default)s, the report seeds)")
    ap.add_argument("--ablations", default=",".join(LADDER), help="comma-separated presets (default: the ladder)")
    ap.add_argument("--missions", default=",".join(MISSIONS))
    ap.add_argument("--plants", default=",".join(PLANTS))
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "results")
    ap.add_argument("--no-readme", action="store_true", help="print the tables, do not edit README.md")
    ap.add_argument("--from-json", type=Path, default=None, metavar="FILE",
                    help="tabulate the runs of an earlier results.json instead of flying them")
    args = ap.parse_args()
    seeds = parse_seeds(args.seeds)
    ablations = args.ablations.split(",")
    missions = args.missions.split(",")
    plants = args.plants.split(",")
    ref = ("nominal", "full", seeds.start)  # the run whose figures go into docs/figures
    jobs = []
    for mission in missions:
        for plant in plants:
            for ab in ablations:
                for seed in seeds:
                    out = args.out / f"{mission}-{plant}-{ab}-{seed}"
                    jobs.append((mission, plant, ab, seed, str(out), (plant, ab, seed) == ref))
    if args.from_json is not None:
        meta = args.from_json.with_name("results_meta.json")
        how = json.loads(meta.read_text()).get("how") if meta.exists() else None
        return tabulate(json.loads(args.from_json.read_text()), args, seeds, ablations, plants, missions, how)
    calib = [calibration_us()]
    t0 = time.perf_counter()
    runs = []
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        for k, (job, m) in enumerate(ex.map(_run, jobs), 1):
            mission, plant, ab, seed, out, _ = job
            runs.append({"mission": mission, "plant": plant, "ablation": ab, "seed": seed, "metrics": m})
            fails = ",".join(f.get("kind", "?") for f in m.get("failures") or []) or "-"
            print(f"[{k}/{len(jobs)}] {mission} {plant} {ab} seed {seed}: completed {m.get('completed')} "
                  f"failures {fails} ({m['wall_s']:.1f} s)", flush=True)
    wall = time.perf_counter() - t0
    calib.append(calibration_us())
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps(runs, indent=1, default=str) + "\n")
    for mission in missions if not args.no_readme else ():
        src = args.out / f"{mission}-nominal-full-{seeds.start}"
        if src.is_dir():
            dest = ROOT / "docs" / "figures"
            dest.mkdir(parents=True, exist_ok=True)
            for png in src.glob("*.png"):
                shutil.copy(png, dest / f"{mission}_{png.name}")
    how = (f"{len(jobs)} runs in {wall / 60:.1f} min on {args.workers} workers; calibration "
           f"{min(calib):.1f}-{max(calib):.1f} us (~10.6 us when quiet)")
    (args.out / "results_meta.json").write_text(json.dumps({"how": how}) + "\n")
    return tabulate(runs, args, seeds, ablations, plants, missions, how)


def tabulate(runs: list[dict], args, seeds: range, ablations, plants, missions, how: str | None) -> int:
    """Print the tables of ``runs`` and (unless ``--no-readme``) write them into README.md."""
    runs = [r for r in runs if r["ablation"] in ablations and r["plant"] in plants and r["mission"] in missions
            and r["seed"] in seeds]
    seed_note = ("report seeds: no tuning looked at them" if seeds.start >= REPORT_SEEDS.start else "tuning seeds")
    text = "\n".join([
        tables(runs, ablations, plants, len(seeds)),
        "Targets of the evaluation issue, on the medians:",
        "",
        targets_text(runs),
        "",
        full_vs_thesis_text(runs),
        "",
        failures_text(runs),
        "",
        f"Seeds {seeds.start}-{seeds.stop - 1} ({seed_note})" + (f"; {how}." if how else "."),
    ])
    print(text)
    if not args.no_readme:
        readme = ROOT / "README.md"
        body = readme.read_text()
        a, b = "<!-- results:begin -->", "<!-- results:end -->"
        if a in body and b in body:
            pre, rest = body.split(a, 1)
            _, post = rest.split(b, 1)
            readme.write_text(pre + a + "\n" + text + "\n" + b + post)
            print("README.md updated")
        else:
            print("README.md has no results markers; tables not written", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
