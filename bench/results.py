#!/usr/bin/env python3
"""Regenerate docs/results.md from the shipped campaigns (``campaigns/*.yaml``).

Flies each campaign with the campaign runner (``uam-campaign``'s driver: a process pool,
every run stored as it finishes, so a second call only tabulates) and rewrites the text
between the ``<!-- results:begin -->`` and ``<!-- results:end -->`` markers of docs/results.md:

* the ablation ladder (``campaigns/ablation.yaml``: 7 presets x 2 plants x 2 missions x 10
  seeds), every cell the median and, in brackets, the p95 over the seeds, and the
  evaluation's targets on the medians;
* one line per campaign: success rate with its 95 % Wilson interval, median / p95 / max of
  its main metrics, and whether its own ``pass:`` criteria hold.

It copies the mission figures of the worst run of ``mission1_seeds`` and ``mission2_seeds``
and a few campaign figures to ``docs/figures/`` (not with ``--no-readme``).

Seeds: the shipped campaigns use report seeds from 10000 on, which no tuning looked at.
``--tuning`` flies the same campaigns on seeds from 0 (into ``out/campaigns-tuning/``,
never into docs/results.md).

    .venv/bin/python bench/results.py                               # every campaign (~2 h on 2 cores)
    .venv/bin/python bench/results.py --campaigns ablation          # one of them
    .venv/bin/python bench/results.py --tuning --campaigns mission2_seeds
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import shutil
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "sitl"))

from uam_sitl.campaign.summary import failures_of, metric_unit, percentile  # noqa: E402

from calibration import calibration_us  # noqa: E402 - bench/calibration.py, the script folder is on sys.path

CAMPAIGNS = ("ablation", "mission1_seeds", "mission2_seeds", "disturbance_hold", "contact_any_surface")
PLANTS = ("nominal", "model_errors")
LADDER = ("pd", "pid", "kf", "ii", "thesis", "thesis+ff", "full")
REPORT_SEED = 10000  # the shipped campaigns' seed: report seeds from here on

# (metric, header, scale, format) per mission; every one is "smaller is better".
COLUMNS = {
    "mission1": [
        ("settle_max_deviation_m", "settle max [mm]", 1e3, "{:.2f}"),
        ("hold_max_deviation_m", "hold max [mm]", 1e3, "{:.2f}"),
        ("disturbance_max_deviation_m", "after torque step max [mm]", 1e3, "{:.2f}"),
        ("pos_rms_error_m", "pos RMS [mm]", 1e3, "{:.2f}"),
        ("torque_estimate_rmse_nm", "torque est RMSE [N m]", 1.0, "{:.3f}"),
    ],
    "mission2": [
        ("ee_rms_error_m", "EE RMS [mm]", 1e3, "{:.2f}"),
        ("ee_max_error_m", "EE max [mm]", 1e3, "{:.1f}"),
        ("contact_force_rms_error_n", "force RMS err [N]", 1.0, "{:.3f}"),
        ("contact_impact_peak_n", "impact peak (1 kHz) [N]", 1.0, "{:.2f}"),
        ("contact_force_max_n", "force max (1 kHz) [N]", 1.0, "{:.2f}"),
        ("contact_force_over_guard_n", "over guard (1 kHz) [N]", 1.0, "{:+.2f}"),
        ("contact_loss_fraction", "contact loss", 100.0, "{:.1f} %"),
        ("pos_rms_error_m", "vehicle pos RMS [mm]", 1e3, "{:.1f}"),
        ("settle_max_deviation_m", "vehicle settle max [mm]", 1e3, "{:.1f}"),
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


def _finite(values: list) -> list[float]:
    return [float(x) for x in values if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)]


def _stats(values: list) -> tuple[float | None, float | None]:
    """Median and worst (max) of the finite values."""
    v = _finite(values)
    return (statistics.median(v), max(v)) if v else (None, None)


def _p95(values: list) -> float | None:
    """The 95th percentile, as the campaign summary takes it."""
    v = _finite(values)
    return percentile(v, 95.0) if v else None


def _cell(values: list, scale: float, pattern: str) -> str:
    med, p95 = _stats(values)[0], _p95(values)
    if med is None:
        return "-"
    return f"{pattern.format(med * scale)} ({pattern.format(p95 * scale)})"


def tables(runs: list[dict], ablations, plants, n_seeds: int) -> str:
    lines = []
    for mission, cols in COLUMNS.items():
        lines.append(f"**{mission}**, median (p95) of {n_seeds} seeds:")
        lines.append("")
        head = ["plant", "ablation", "ok", *(c[1] for c in cols), f"{HEADLINE[mission].split('_')[0]} / pid"]
        lines.append("| " + " | ".join(head) + " |")
        lines.append("|" + "---|" * len(head))
        for plant in plants:
            pid_med = _stats(
                [
                    r["metrics"].get(HEADLINE[mission])
                    for r in runs
                    if r["mission"] == mission and r["plant"] == plant and r["ablation"] == "pid"
                ]
            )[0]
            for ab in ablations:
                rs = [
                    r["metrics"]
                    for r in runs
                    if r["mission"] == mission and r["plant"] == plant and r["ablation"] == ab
                ]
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
    lines = [
        "| preset | mission | plant | target | median | p95 | worst | met (median) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for ab, mission, plant, key, bound, what in TARGETS:
        for pl in (plant,) if plant else ("nominal", "model_errors"):
            rs = [r["metrics"] for r in runs if r["ablation"] == ab and r["mission"] == mission and r["plant"] == pl]
            if not rs:
                continue
            if key == "impact_ratio":
                vals = [
                    None if m.get("contact_impact_peak_n") is None else m["contact_impact_peak_n"] / M2_FORCE_N
                    for m in rs
                ]
                scale, pat = 1.0, "{:.2f}"
            else:
                vals = [m.get(key) for m in rs]
                scale, pat = (1e3, "{:.2f} mm") if key.endswith("_m") else (1.0, "{:.3f} N")
            med, worst = _stats(vals)
            if med is None:
                lines.append(f"| `{ab}` | {mission} | {pl} | {what} | - | - | - | no data |")
                continue
            lines.append(
                f"| `{ab}` | {mission} | {pl} | {what} | {pat.format(med * scale)} | "
                f"{pat.format(_p95(vals) * scale)} | {pat.format(worst * scale)} | "
                f"{'yes' if med <= bound else '**no**'} |"
            )
    return "\n".join(lines)


def full_vs_thesis_text(runs: list[dict]) -> str:
    """The evaluation's rule: `full` must beat `thesis` on every hold and EE figure (medians)."""
    worse = []
    for mission, keys in (
        ("mission1", ("hold_max_deviation_m", "disturbance_max_deviation_m")),
        ("mission2", ("ee_rms_error_m", "ee_max_error_m")),
    ):
        for plant in ("nominal", "model_errors"):
            for key in keys:
                f = _stats(
                    [
                        r["metrics"].get(key)
                        for r in runs
                        if r["ablation"] == "full" and r["mission"] == mission and r["plant"] == plant
                    ]
                )[0]
                t = _stats(
                    [
                        r["metrics"].get(key)
                        for r in runs
                        if r["ablation"] == "thesis" and r["mission"] == mission and r["plant"] == plant
                    ]
                )[0]
                if f is None or t is None:
                    continue
                if not f < t:
                    worse.append(f"{mission}/{plant} {key}: full {f * 1e3:.2f} mm vs thesis {t * 1e3:.2f} mm")
    if not worse:
        return "`full` beats `thesis` on every hold and EE median."
    return "`full` does **not** beat `thesis` on: " + "; ".join(worse) + "."


def ladder_runs(rows: list[dict]) -> list[dict]:
    """The ablation campaign's rows in the ladder tables' shape (variant "mission/preset/plant")."""
    out = []
    for r in rows:
        mission, ablation, plant = r["variant"].split("/")
        m = dict(r)
        m["completed"] = bool(r.get("completed")) and r.get("status") == "ok"
        m["failures"] = failures_of(r)
        out.append({"mission": mission, "plant": plant, "ablation": ablation, "seed": r["seed"], "metrics": m})
    return out


def ladder_text(rows: list[dict]) -> str:
    runs = ladder_runs(rows)
    seeds = sorted({r["seed"] for r in runs})
    return "\n".join(
        [
            tables(runs, LADDER, PLANTS, len(seeds)),
            "The evaluation's targets, on the medians:",
            "",
            targets_text(runs),
            "",
            full_vs_thesis_text(runs),
            "",
            failures_text(runs),
            "",
            f"Plant seeds {seeds[0]}-{seeds[-1]}"
            + (" (report seeds: no tuning looked at them)." if seeds[0] >= REPORT_SEED else " (tuning seeds)."),
        ]
    )


def campaigns_text(results: list[tuple]) -> str:
    """One line per campaign: success, its main metrics, its pass criteria."""
    lines = [
        "| campaign | runs | success [95 % interval] | main metrics: median / p95 / max (over every run unless 'of N') "
        "| own pass criteria |",
        "|---|---|---|---|---|",
    ]
    for spec, summary in results:
        lo, hi = summary.get("wilson95") or (float("nan"), float("nan"))
        rate = summary.get("success_rate")
        succ = "-" if rate is None else f"{100 * rate:.1f} % [{100 * lo:.1f}-{100 * hi:.1f}]"
        cells = []
        for k in (summary.get("key_metrics") or []) if len(spec.variants) == 1 else ():  # a matrix: its own tables
            st = (summary.get("metrics") or {}).get(k)
            if not st or st.get("median") is None:
                continue
            unit, scale = metric_unit(k)
            n = st.get("n")
            runs = "" if n is None or n == summary.get("n") else f" (of {n} runs)"
            cells.append(
                f"`{k}` {st['median'] * scale:.3g} / {st['p95'] * scale:.3g} / {st['max'] * scale:.3g} {unit}{runs}"
            )
        crit = summary.get("pass") or []
        held = sum(bool(c.get("holds")) for c in crit)
        crit_text = (
            "none"
            if not crit
            else (
                f"{held} of {len(crit)} hold"
                + (
                    ""
                    if held == len(crit)
                    else ": fails "
                    + "; ".join(f"`{c['text']}` ({_value(c.get('value'))})" for c in crit if not c.get("holds"))
                )
            )
        )
        lines.append(
            f"| `{spec.name}` ({spec.runs} draws x {len(spec.variants)} variants, seed {spec.seed}) | "
            f"{summary.get('n')} | {succ} | {'<br>'.join(cells) or 'per variant: the tables above'} | {crit_text} |"
        )
    return "\n".join(lines)


def _yaw_demand_ratios(spec) -> dict[int, float]:
    """Per run of the contact campaign: the peak yaw moment its contact needs, with the
    surface's *true* friction (which the controller does not know), over the vehicle's yaw
    authority at hover (``uam_fc.mission_check.contact_yaw_demands``, the load-time check's
    own walk through the steps): above 1 the path is beyond what the rotors have whatever the
    controller does."""
    from uam_fc.config import load_vehicle
    from uam_fc.contact_plan import yaw_authority_nm
    from uam_fc.mission import mission_from_dict
    from uam_fc.mission_check import contact_yaw_demands
    from uam_fc.model.arm import Arm
    from uam_sitl.campaign.scenario import build_tasks

    out, authority, arm = {}, None, None
    for task in build_tasks(spec, validate=False):
        doc = task.mission_doc
        plan = mission_from_dict({"mission": doc["mission"]}, base_dir=spec.base.parent).mission
        if authority is None:
            vehicle = load_vehicle(plan.vehicle_path)
            authority, arm = yaw_authority_nm(vehicle), Arm(vehicle.arm)
        initial = doc["world"].get("initial") or {}
        mu = float(doc["world"]["contact_planes"][0].get("friction", 0.0))
        demands = contact_yaw_demands(
            plan,
            start_yaw=float(initial.get("yaw", 0.0)),
            start_tool_frd=arm.forward_kinematics(initial.get("q_arm", (0.0, 0.0, 0.0))),
            friction=mu,
        )
        out[task.run] = max((d.peak_nm / authority for _, _, d, _ in demands if d is not None), default=0.0)
    return out


def _share(rows: list[dict]) -> str:
    ok = sum(bool(r.get("completed")) for r in rows)
    return f"{ok} of {len(rows)}" + (f" ({100 * ok / len(rows):.0f} %)" if rows else "")


def _mpm(values: list, scale: float, fmt: str = "{:.3g}") -> str:
    """median / p95 / max of the finite values, scaled."""
    v = _finite(values)
    if not v:
        return "-"
    return " / ".join(fmt.format(x * scale) for x in (statistics.median(v), percentile(v, 95), max(v)))


def contact_targets_text(spec, rows: list[dict]) -> str:
    """The contact targets over the contact campaign (motion capture; both plants together and
    each on its own), the guard's trips by reason, and success against the yaw the path needs."""
    ratio = _yaw_demand_ratios(spec)
    reasons: dict[str, int] = {}
    for r in rows:
        for f in failures_of(r):
            if f.get("kind") == "contact_aborted":
                reasons[f.get("reason", "?")] = reasons.get(f.get("reason", "?"), 0) + 1
    plants = sorted({r["variant"] for r in rows})
    groups = [("both plants", rows)] + (
        [(p, [r for r in rows if r["variant"] == p]) for p in plants] if len(plants) > 1 else []
    )
    ok = lambda rs: sum(bool(r.get("completed")) for r in rs)  # noqa: E731
    lines = [
        "| contact_any_surface | target | " + " | ".join(name for name, _ in groups) + " | met (both) |",
        "|---|---|" + "---|" * len(groups) + "---|",
    ]

    def row(what: str, target: str, cell, met: bool) -> None:
        lines.append(
            f"| {what} | {target} | " + " | ".join(cell(rs) for _, rs in groups) + f" | {'yes' if met else '**no**'} |"
        )

    within = lambda rs: [r for r in rs if ratio.get(r["run"], 0.0) <= 0.8]  # noqa: E731
    row("success (completed, no guard trip), all paths", ">= 95 %", _share, ok(rows) >= 0.95 * len(rows))
    w = within(rows)
    row(
        "success, paths within 80 % of the yaw authority",
        ">= 99 %",
        lambda rs: _share(within(rs)),
        bool(w) and ok(w) >= 0.99 * len(w),
    )
    for key, bound, scale, unit in (
        ("ee_rms_error_m", 0.005, 1e3, "mm"),
        ("contact_force_rms_error_n", 0.3, 1.0, "N"),
        ("contact_impact_ratio", 1.5, 1.0, "x F"),
    ):
        p95 = _p95([r.get(key) for r in rows])
        row(
            f"`{key}` (median / p95 / max)",
            f"p95 <= {bound * scale:g} {unit}",
            lambda rs, key=key, scale=scale: _mpm([r.get(key) for r in rs], scale),
            p95 is not None and p95 <= bound,
        )
    over = _finite([r.get("contact_force_over_guard_n") for r in rows])
    row(
        "true force above the guard's limit (median / p95 / max, N)",
        "<= 1 N, every run",
        lambda rs: (
            _mpm([r.get("contact_force_over_guard_n") for r in rs], 1.0)
            + f", {sum((r.get('contact_force_over_guard_n') or -1.0) > 1.0 for r in rs)} runs above"
        ),
        bool(over) and max(over) <= 1.0,
    )
    near = [r for r in rows if 0.8 < ratio.get(r["run"], 0.0) <= 1.0]
    beyond = [r for r in rows if ratio.get(r["run"], 0.0) > 1.0]
    lines += [
        "",
        "Guard trips by reason: " + (", ".join(f"{k} {v}" for k, v in sorted(reasons.items())) or "none") + ".",
        "Success against the yaw the path needs (its peak yaw moment with the surface's true friction over the "
        f"rotors' authority at hover): within 80 % {_share(w)}; 80-100 % {_share(near)}; beyond {_share(beyond)}.",
    ]
    return "\n".join(lines)


def hold_targets_text(rows: list[dict], authority_nm: float = 0.29) -> str:
    """The disturbance-hold targets: within the yaw authority and beyond it."""
    within = [r for r in rows if abs(float(r.get("vary.disturbance.torque_z") or 0.0)) <= authority_nm]
    beyond = [r for r in rows if r not in within]
    dev_w = [r.get("hold_max_deviation_m") for r in within]
    dev_b = [r.get("hold_max_deviation_m") for r in beyond]
    given = sum(bool(r.get("yaw_given_up")) for r in beyond)
    p95 = _p95(dev_w)
    mx = max(_finite(dev_b)) if _finite(dev_b) else None
    return "\n".join(
        [
            "| disturbance_hold | target | runs | median / p95 / max [mm] | met |",
            "|---|---|---|---|---|",
            f"| tip yaw torque within the authority (<= {authority_nm} N m) | p95 <= 15 mm | {len(within)} | "
            f"{_mpm(dev_w, 1e3)} | {'yes' if p95 is not None and p95 <= 0.015 else '**no**'} |",
            f"| beyond it | every run <= 5 cm, the yaw given up (and reported) where it must be | {len(beyond)} | "
            f"{_mpm(dev_b, 1e3)} | {'yes' if mx is not None and mx <= 0.05 else '**no**'}: the heading was given up "
            f"(`yaw_given_up`) in {given} of them; in the others its error stayed within `attitude.yaw_error_max` |",
        ]
    )


def _value(v) -> str:
    return "no value" if v is None else f"{v:.4g}"


def _copy_figures(out_root: Path, results: list[tuple]) -> None:
    dest = ROOT / "docs" / "figures"
    dest.mkdir(parents=True, exist_ok=True)
    for spec, summary in results:
        if spec.name in ("mission1_seeds", "mission2_seeds") and summary.get("worst"):
            mission = spec.name.split("_")[0]
            src = out_root / spec.name / "runs" / str(summary["worst"][0]["run"])
            for png in src.glob("*.png"):
                shutil.copy(png, dest / f"{mission}_{png.name}")
        for name in FIGURES.get(spec.name, ()):
            src = out_root / spec.name / "figures" / name
            if src.exists():
                shutil.copy(src, dest / f"{spec.name}_{name}")


#: Campaign figures shown in docs/results.md (copied to docs/figures/<campaign>_<name>).
FIGURES = {
    "contact_any_surface": ("success_vs_surface.tilt_deg.png", "cdf_ee_rms_error_m.png"),
    "disturbance_hold": ("cdf_hold_max_deviation_m.png",),
}


def main() -> int:
    from uam_sitl.campaign.driver import CampaignOptions, run_campaign
    from uam_sitl.campaign.spec import load_campaign
    from uam_sitl.campaign.store import ResultStore

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaigns", default=",".join(CAMPAIGNS), help="comma-separated names of campaigns/*.yaml")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--dask", default=None, metavar="ADDRESS|local", help="fly them on Dask (uam-campaign --dask)")
    ap.add_argument("--tuning", action="store_true", help="seeds from 0, not the report seeds; results.md untouched")
    ap.add_argument("--no-readme", action="store_true", help="print the tables, do not edit docs/results.md")
    args = ap.parse_args()
    names = args.campaigns.split(",")
    out_root = ROOT / "out" / ("campaigns-tuning" if args.tuning else "campaigns")
    calib = [calibration_us()]
    t0 = time.perf_counter()
    results, ladder, extra, commits = [], None, [], {}
    for name in names:
        spec = load_campaign(ROOT / "campaigns" / f"{name}.yaml")
        if args.tuning:
            spec = dataclasses.replace(spec, seed=0)
        print(f"== {name}: {spec.n_total} runs", flush=True)
        commits[name] = flown_commit(out_root / name)
        summary = run_campaign(
            spec, CampaignOptions(out_dir=out_root / name, workers=args.workers, dask=args.dask, resume=True)
        )
        commits[name] = flown_commit(out_root / name, int(summary.get("runs_flown_now") or 0), spec.n_total)
        results.append((spec, summary))
        if name == "ablation":
            ladder = [ResultStore(out_root / name).load()[k] for k in range(spec.n_total)]
        if name in ("contact_any_surface", "disturbance_hold"):
            rows = [ResultStore(out_root / name).load()[k] for k in range(spec.n_total)]
            if name == "disturbance_hold":
                extra.append(hold_targets_text(rows))
            else:
                slopes = [r for r in rows if not r.get("vary.surface.wall")]
                extra.append(contact_targets_text(spec, rows))
                extra.append(
                    f"The same over the {len(slopes)} slopes, the walls left out:\n\n"
                    + contact_targets_text(spec, slopes)
                )
    wall = time.perf_counter() - t0
    calib.append(calibration_us())
    n_runs = sum(int(sm.get("n") or 0) for _, sm in results)
    worker_h = sum(float((sm.get("cost") or {}).get("wall_time_total_s") or 0.0) for _, sm in results) / 3600.0
    parts = []
    if ladder is not None:
        parts += [ladder_text(ladder), ""]
    parts += (
        [
            "Campaigns (`uam-campaign campaigns/NAME.yaml`; each one's full report is its `summary.md`):",
            "",
            campaigns_text(results),
            "",
        ]
        + [x + "\n" for x in extra]
        + [
            commits_text(commits)
            + " "
            + f"Regenerated by `.venv/bin/python bench/results.py`: {n_runs} runs, {worker_h:.1f} h of worker time "
            f"(the sum of the runs' wall times, flown on {args.workers} workers); this call took {wall / 60:.1f} min "
            f"(runs on disk are not flown again), calibration {min(calib):.1f}-{max(calib):.1f} us "
            "(~10.6 us when quiet)."
        ]
    )
    text = "\n".join(parts)
    print(text)
    if args.no_readme or args.tuning:
        return 0
    _copy_figures(out_root, results)
    return write_readme_block("results", text)


def code_commit() -> str:
    """The commit of the checkout (short hash), ``+changes`` when what flies (``src/``,
    ``sitl/``, ``config/``, ``campaigns/``) differs from it."""
    import subprocess

    def git(*a):
        return subprocess.run(["git", *a], cwd=ROOT, capture_output=True, text=True).stdout.strip()

    head = git("rev-parse", "--short", "HEAD") or "unknown"
    dirty = git("status", "--porcelain", "--", "src", "sitl", "config", "campaigns")
    return head + ("+changes" if dirty else "")


def flown_commit(out_dir: Path, flown_now: int = 0, total: int = 0) -> str:
    """The commit a campaign's runs on disk were flown on: written to ``flown_commit.txt`` when
    its first run is flown, read back afterwards (a second call only re-tabulates). After a call
    that flew ``flown_now`` of its ``total`` runs (the store flies again the runs whose scenario
    changed), the record is this commit when it flew them all, and says so when it flew some."""
    f = out_dir / "flown_commit.txt"
    if flown_now and total and f.exists():
        old = f.read_text().strip()
        now = code_commit()
        f.write_text(
            (now if flown_now >= total or old == now else f"{old} and {now} ({flown_now} of {total} runs)") + "\n"
        )
    if f.exists():
        return f.read_text().strip()
    out_dir.mkdir(parents=True, exist_ok=True)
    results = out_dir / "results"
    if results.exists() and any(results.glob("*.json")):
        return "unknown (flown before the commit was recorded)"
    f.write_text(code_commit() + "\n")
    return f.read_text().strip()


def commits_text(commits: dict[str, str]) -> str:
    """Which commit flew which campaign: one line when they agree."""
    distinct = sorted(set(commits.values()))
    if len(distinct) == 1:
        return f"Flown on commit `{distinct[0]}` ({', '.join(commits)})."
    return "Flown on: " + "; ".join(f"`{k}` at `{v}`" for k, v in commits.items()) + "."


#: The page the results are written into.
RESULTS_PAGE = ROOT / "docs" / "results.md"


def write_readme_block(name: str, text: str) -> int:
    """Replace the text between docs/results.md's ``<!-- NAME:begin -->`` and ``<!-- NAME:end -->``;
    0, or 1 (and a message) when the markers are missing."""
    readme = RESULTS_PAGE
    body = readme.read_text()
    a, b = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    if a not in body or b not in body:
        print(f"{readme} has no {name} markers; text not written", file=sys.stderr)
        return 1
    pre, rest = body.split(a, 1)
    _, post = rest.split(b, 1)
    readme.write_text(pre + a + "\n" + text + "\n" + b + post)
    print(f"{readme} updated")
    return 0


if __name__ == "__main__":
    sys.exit(main())
