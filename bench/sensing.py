#!/usr/bin/env python3
"""Sensing as flown: fly the sensing campaigns and write the sensing results of docs/results.md.

Flies, with the campaign runner (a process pool; every run stored as it finishes, so a second
call only tabulates):

* ``campaigns/sensing.yaml``: missions 1 and 2 under the ``mocap``, ``vio`` and ``degraded``
  sensor suites, and under ``vio`` with the navigation filter's delay compensation, its bias
  estimation, and the wrist sensor's handling switched off in turn (10 report seeds, paired);
* ``campaigns/odometry_latency.yaml``: mission 2 under ``vio`` with the odometry latency swept
  0-60 ms in 15 ms steps, delay compensation on and off (10 report seeds at each latency);
* ``campaigns/contact_sensing.yaml``: the first 30 draws of the contact campaign under
  ``mocap``, ``vio`` (delay compensation on and off) and ``degraded``;

and rewrites the text between ``<!-- sensing:begin -->`` and ``<!-- sensing:end -->`` of
docs/results.md: the figures per suite (median and worst over the seeds), the sensing targets under
``vio``, what each part is worth (paired, seed by seed), the ``mocap`` figures beside the
evaluation campaigns' on the same seeds, and the latency figure
(``docs/figures/sensing_latency.png``).

Seeds: report seeds from 10000 on, which no tuning looked at; ``--tuning`` flies the same
campaigns from seed 0 into ``out/campaigns-tuning/`` and never touches docs/results.md.

    .venv/bin/python bench/sensing.py                         # all three (~45 min on 2 cores)
    .venv/bin/python bench/sensing.py --campaigns sensing     # one of them
    .venv/bin/python bench/sensing.py --tuning --no-readme
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "sitl"))

from results import (  # noqa: E402 - bench/results.py, the other results
    _finite,
    _mpm,
    _share,
    _yaw_demand_ratios,
    commits_text,
    flown_commit,
    percentile,
    write_readme_block,
)

from calibration import calibration_us  # noqa: E402 - bench/calibration.py, the script folder is on sys.path

CAMPAIGNS = ("sensing", "odometry_latency", "contact_sensing")
SUITES = ("mocap", "vio", "vio_no_delay_comp", "vio_no_bias_est", "vio_no_ft_handling", "degraded")
# The part each "off" variant takes away from `vio`.
PARTS = {
    "vio_no_delay_comp": "delay compensation",
    "vio_no_bias_est": "IMU bias estimation",
    "vio_no_ft_handling": "wrist F/T tare, tool compensation and bias tracking",
}

# (metric, header, scale, format) per mission; "smaller is better" for each.
COLUMNS = {
    "mission1": [
        ("hold_max_deviation_m", "hold max [mm]", 1e3, "{:.2f}"),
        ("disturbance_max_deviation_m", "after torque step max [mm]", 1e3, "{:.2f}"),
        ("pos_rms_error_m", "pos RMS [mm]", 1e3, "{:.2f}"),
        ("nav_pos_rms_error_m", "nav pos error RMS [mm]", 1e3, "{:.2f}"),
    ],
    "mission2": [
        ("ee_rms_error_m", "EE RMS [mm]", 1e3, "{:.2f}"),
        ("ee_max_error_m", "EE max [mm]", 1e3, "{:.1f}"),
        ("contact_force_rms_error_n", "force RMS err [N]", 1.0, "{:.3f}"),
        ("contact_force_meas_rms_error_n", "force reading err RMS [N]", 1.0, "{:.3f}"),
        ("contact_loss_fraction", "contact loss", 100.0, "{:.2f} %"),
        ("nav_pos_rms_error_m", "nav pos error RMS [mm]", 1e3, "{:.2f}"),
    ],
}
# The sensing targets under `vio`: (mission, metric, bound, text); on the median of the seeds.
TARGETS = [
    ("mission1", "hold_max_deviation_m", 0.008, "hold <= 8 mm", 1e3, "mm"),
    ("mission2", "ee_rms_error_m", 0.006, "EE RMS <= 6 mm", 1e3, "mm"),
    ("mission2", "contact_force_rms_error_n", 0.3, "force RMS error <= 0.3 N", 1.0, "N"),
]
# The evaluation campaigns the `mocap` rows are compared with (same missions, same plant seeds).
EVALUATION = {
    "mission1": ("mission1_seeds", ("hold_max_deviation_m", "disturbance_max_deviation_m")),
    "mission2": ("mission2_seeds", ("ee_rms_error_m", "ee_max_error_m", "contact_force_rms_error_n")),
}


def _ok(row: dict) -> bool:
    return row.get("status") == "ok" and bool(row.get("completed"))


def _med(values: list) -> float | None:
    v = _finite(values)
    return statistics.median(v) if v else None


def _mw(values: list, scale: float, pattern: str) -> str:
    """median / worst of the finite values, scaled."""
    v = _finite(values)
    if not v:
        return "-"
    return f"{pattern.format(statistics.median(v) * scale)} / {pattern.format(max(v) * scale)}"


def _split(rows: list[dict]) -> dict[tuple, list[dict]]:
    """The sensing campaign's rows by (mission, suite), each list in draw order."""
    out: dict[tuple, list[dict]] = {}
    for r in sorted(rows, key=lambda r: r["run"]):
        mission, suite = r["variant"].split("/")
        out.setdefault((mission, suite), []).append(r)
    return out


def suites_text(rows: list[dict]) -> str:
    by = _split(rows)
    lines = []
    for mission, cols in COLUMNS.items():
        n = len(by.get((mission, "vio"), []))
        lines += [f"**{mission}**, median / worst of {n} seeds:", ""]
        head = ["sensors", "ok", *(c[1] for c in cols), "failures"]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for suite in SUITES:
            rs = by.get((mission, suite))
            if not rs:
                continue
            kinds: dict[str, int] = {}
            for r in rs:
                for k in (r.get("failure_kinds") or "").split(","):
                    if k:
                        kinds[k] = kinds.get(k, 0) + 1
            cells = [f"`{suite}`", f"{sum(_ok(r) for r in rs)}/{len(rs)}"]
            cells += [_mw([r.get(k) for r in rs], s, p) for k, _, s, p in cols]
            cells.append(", ".join(f"{k} x{v}" for k, v in sorted(kinds.items())) or "none")
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def targets_text(rows: list[dict]) -> str:
    by = _split(rows)
    lines = ["| under `vio` | median | worst | met (median) |", "|---|---|---|---|"]
    for mission, key, bound, what, scale, unit in TARGETS:
        vals = [r.get(key) for r in by.get((mission, "vio"), [])]
        med = _med(vals)
        if med is None:
            lines.append(f"| {mission}: {what} | - | - | no data |")
            continue
        lines.append(
            f"| {mission}: {what} | {med * scale:.3g} {unit} | {max(_finite(vals)) * scale:.3g} {unit} | "
            f"{'yes' if med <= bound else '**no**'} |"
        )
    rs = by.get(("mission2", "vio"), [])
    if rs:
        loss = _finite([r.get("contact_loss_fraction") for r in rs])
        lost = sum(v > 0.0 for v in loss)
        lines.append(
            f"| mission2: no contact loss | {100 * statistics.median(loss):.2f} % | {100 * max(loss):.2f} % | "
            f"{'yes' if lost == 0 else f'**no**: {lost} of {len(rs)} runs lost contact'} |"
        )
        ok = sum(_ok(r) for r in rs)
        lines.append(
            f"| mission2: no failures | {ok}/{len(rs)} completed | - | {'yes' if ok == len(rs) else '**no**'} |"
        )
    return "\n".join(lines)


def parts_text(rows: list[dict]) -> str:
    """What each part is worth: every `vio` seed flown again with it off, seed by seed."""
    by = _split(rows)
    lines = [
        "| switched off (under `vio`) | mission | metric | with it (median) | without (median) | "
        "without / with (median of the seeds' ratios) | seeds worse without |",
        "|---|---|---|---|---|---|---|",
    ]
    for suite, part in PARTS.items():
        for mission, cols in COLUMNS.items():
            on, off = by.get((mission, "vio"), []), by.get((mission, suite), [])
            if not on or not off:
                continue
            for key, header, scale, pattern in cols[:1] + ([cols[2]] if mission == "mission2" else []):
                pairs = [
                    (a.get(key), b.get(key)) for a, b in zip(on, off) if _finite([a.get(key)]) and _finite([b.get(key)])
                ]
                if not pairs:
                    continue
                ratios = [b / a for a, b in pairs if a > 0.0]
                worse = sum(b > a for a, b in pairs)
                lines.append(
                    f"| {part} | {mission} | {header} | {pattern.format(_med([a for a, _ in pairs]) * scale)} | "
                    f"{pattern.format(_med([b for _, b in pairs]) * scale)} | "
                    f"{statistics.median(ratios):.2f} | {worse} of {len(pairs)} |"
                )
    return "\n".join(lines)


def mocap_text(rows: list[dict], out_root: Path) -> str:
    """`mocap` beside the evaluation campaigns' figures on the same plant seeds."""
    from uam_sitl.campaign.store import ResultStore

    by = _split(rows)
    lines = [
        "| mission | metric | evaluation campaign, same seeds (median / worst) | `mocap` now (median / worst) | "
        "now / then (median) |",
        "|---|---|---|---|---|",
    ]
    for mission, (campaign, keys) in EVALUATION.items():
        now = by.get((mission, "mocap"), [])
        path = out_root / campaign
        if not now or not (path / "results").exists():
            continue
        then_rows = {r["seed"]: r for r in ResultStore(path).load().values()}
        for key in keys:
            then = [then_rows[r["seed"]].get(key) for r in now if r["seed"] in then_rows]
            cur = [r.get(key) for r in now if r["seed"] in then_rows]
            a, b = _med(then), _med(cur)
            if a is None or b is None:
                continue
            scale, unit, fmt = (1e3, "mm", "{:.3f}") if key.endswith("_m") else (1.0, "N", "{:.4f}")
            lines.append(
                f"| {mission} | `{key}` | {_mw(then, scale, fmt)} {unit} | {_mw(cur, scale, fmt)} {unit} | "
                f"{b / a:.3f} |"
            )
    return "\n".join(lines)


def latency_series(rows: list[dict]) -> dict[str, list[tuple]]:
    """Per delay-compensation setting (``on``, ``off``): (latency ms, EE RMS values, force RMS
    values, completed, runs) per latency; variants are named ``on_20ms``."""
    out: dict[str, dict[float, list[dict]]] = {}
    for r in rows:
        comp, latency = r["variant"].split("_")  # "on_20ms": compensation on, 20 ms
        out.setdefault(comp, {}).setdefault(float(latency.removesuffix("ms")), []).append(r)
    return {
        v: [
            (
                lat,
                [r.get("ee_rms_error_m") for r in rs],
                [r.get("contact_force_rms_error_n") for r in rs],
                sum(_ok(r) for r in rs),
                len(rs),
            )
            for lat, rs in sorted(d.items())
        ]
        for v, d in out.items()
    }


def latency_text(rows: list[dict]) -> str:
    series = latency_series(rows)
    lats = sorted({lat for s in series.values() for lat, *_ in s})
    lines = ["| odometry latency [ms] | " + " | ".join(f"{v:g}" for v in lats) + " |", "|---|" + "---|" * len(lats)]
    for variant in ("on", "off"):
        s = {lat: rest for lat, *rest in series.get(variant, [])}
        lines.append(
            f"| EE RMS [mm], compensation {variant} | "
            + " | ".join(_mw(s[lat][0], 1e3, "{:.2f}") if lat in s else "-" for lat in lats)
            + " |"
        )
        lines.append(
            f"| force RMS err [N], compensation {variant} | "
            + " | ".join(_mw(s[lat][1], 1.0, "{:.3f}") if lat in s else "-" for lat in lats)
            + " |"
        )
        lines.append(
            f"| completed, compensation {variant} | "
            + " | ".join(f"{s[lat][2]}/{s[lat][3]}" if lat in s else "-" for lat in lats)
            + " |"
        )
    return "\n".join(lines)


def latency_figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series = latency_series(rows)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for variant, color in (("on", "tab:blue"), ("off", "tab:red")):
        s = series.get(variant)
        if not s:
            continue
        lat = [x[0] for x in s]
        for ax, idx, scale in ((axes[0], 1, 1e3), (axes[1], 2, 1.0)):
            med = [(_med(x[idx]) or math.nan) * scale for x in s]
            worst = [max(_finite(x[idx]) or [math.nan]) * scale for x in s]
            ax.plot(lat, med, "o-", color=color, label=f"delay compensation {variant}: median")
            ax.plot(lat, worst, "--", color=color, alpha=0.6, label=f"delay compensation {variant}: worst")
    axes[0].set_ylabel("EE RMS error [mm]")
    axes[1].set_ylabel("contact force RMS error [N]")
    for ax in axes:
        ax.set_xlabel("odometry latency [ms]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    n = len(next(iter(series.values()))[0][1]) if series else 0
    fig.suptitle(f"Mission 2 under vio sensing, odometry latency swept (no jitter), {n} report seeds each")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


#: The contact targets per suite: (success within 80 % of the yaw authority, over all paths,
#: EE RMS p95 [m], force RMS error p95 [N]); every suite: true force <= guard limit + 1 N and,
#: for mocap and vio, the touchdown peak p95 <= 1.5 x the commanded force.
CONTACT_TARGETS = {"mocap": (0.99, 0.95, 0.005, 0.3), "vio": (0.95, 0.90, 0.008, 0.5)}


def _suite_plant(variant: str) -> tuple[str, str]:
    """``"vio/model_errors"`` -> ``("vio", "model_errors")``; a one-axis variant is nominal."""
    suite, _, plant = variant.partition("/")
    return suite, plant or "nominal"


def contact_text(rows: list[dict], yaw_ratio: dict | None = None) -> str:
    """Contact on any surface per suite and plant, and the targets per suite (both plants
    together). ``yaw_ratio``: run -> the path's peak yaw moment with the true friction over
    the authority (bench/results.py), for the success within 80 % of it."""
    by: dict[tuple, list[dict]] = {}
    for r in sorted(rows, key=lambda r: r["run"]):
        suite, plant = _suite_plant(r["variant"])
        by.setdefault((suite, plant), []).append(r)
        by.setdefault((suite, "both"), []).append(r)
    lines = [
        "| sensors | plant | success | EE RMS [mm] | force RMS err [N] | impact / commanded | above guard limit [N] |",
        "|---|---|---|---|---|---|---|",
    ]
    for suite in SUITES:
        for plant in ("nominal", "model_errors"):
            rs = by.get((suite, plant))
            if not rs:
                continue
            col = lambda k, rs=rs: [r.get(k) for r in rs]  # noqa: E731
            lines.append(
                f"| `{suite}` | {plant} | {_share([{'completed': _ok(r)} for r in rs])} | "
                f"{_mpm(col('ee_rms_error_m'), 1e3)} | {_mpm(col('contact_force_rms_error_n'), 1.0)} | "
                f"{_mpm(col('contact_impact_ratio'), 1.0)} | {_mpm(col('contact_force_over_guard_n'), 1.0)} |"
            )
    lines += [
        "",
        "Each cell: median / p95 / max over the draws (the same surfaces, paths and forces in every row).",
        "",
    ]
    lines += [
        "| sensors (both plants) | target | figure | met |",
        "|---|---|---|---|",
    ]
    for suite in SUITES:
        rs = by.get((suite, "both"))
        if not rs:
            continue
        over = _finite([r.get("contact_force_over_guard_n") for r in rs])
        worst = max(over) if over else None
        lines.append(
            f"| `{suite}` | true force <= guard limit + 1 N, every run | worst {_num(worst, 'N')}, "
            f"{sum(v > 1.0 for v in over)} runs above | {_met(worst is not None and worst <= 1.0)} |"
        )
        if suite not in CONTACT_TARGETS:
            continue
        within_t, all_t, ee_t, f_t = CONTACT_TARGETS[suite]
        impact = _p(rs, "contact_impact_ratio")
        lines.append(
            f"| `{suite}` | touchdown peak p95 <= 1.5 x F | {_num(impact, 'x F')} | "
            f"{_met(impact is not None and impact <= 1.5)} |"
        )
        ok = sum(_ok(r) for r in rs)
        lines.append(
            f"| `{suite}` | success, all paths >= {all_t:.0%} | {_share_of(ok, len(rs))} | "
            f"{_met(ok >= all_t * len(rs))} |"
        )
        if yaw_ratio is not None:
            w = [r for r in rs if yaw_ratio.get(r["run"], 0.0) <= 0.8]
            okw = sum(_ok(r) for r in w)
            lines.append(
                f"| `{suite}` | success, paths within 80 % of the yaw authority >= {within_t:.0%} | "
                f"{_share_of(okw, len(w))} | {_met(bool(w) and okw >= within_t * len(w))} |"
            )
        ee, fr = _p(rs, "ee_rms_error_m"), _p(rs, "contact_force_rms_error_n")
        lines.append(
            f"| `{suite}` | EE RMS p95 <= {ee_t * 1e3:g} mm | {_num(None if ee is None else ee * 1e3, 'mm')} | "
            f"{_met(ee is not None and ee <= ee_t)} |"
        )
        lines.append(
            f"| `{suite}` | force RMS error p95 <= {f_t:g} N | {_num(fr, 'N')} | {_met(fr is not None and fr <= f_t)} |"
        )
    return "\n".join(lines)


def _p(rows: list[dict], key: str) -> float | None:
    v = _finite([r.get(key) for r in rows])
    return percentile(v, 95) if v else None


def _num(v, unit: str) -> str:
    return "-" if v is None else f"{v:.3g} {unit}"


def _met(ok: bool) -> str:
    return "yes" if ok else "**no**"


def _share_of(k: int, n: int) -> str:
    return f"{k} of {n}" + (f" ({100 * k / n:.1f} %)" if n else "")


def main() -> int:
    from uam_sitl.campaign.driver import CampaignOptions, run_campaign
    from uam_sitl.campaign.spec import load_campaign
    from uam_sitl.campaign.store import ResultStore

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaigns", default=",".join(CAMPAIGNS), help="comma-separated names of campaigns/*.yaml")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--dask", default=None, metavar="ADDRESS|local", help="fly them on Dask (uam-campaign --dask)")
    ap.add_argument("--tuning", action="store_true", help="seeds from 0, not the report seeds; results.md untouched")
    ap.add_argument("--no-readme", action="store_true", help="print the text, do not edit docs/results.md")
    ap.add_argument("--no-fly", action="store_true", help="tabulate the runs on disk only (a campaign cut short)")
    args = ap.parse_args()
    out_root = ROOT / "out" / ("campaigns-tuning" if args.tuning else "campaigns")
    calib = [calibration_us()]
    t0 = time.perf_counter()
    rows: dict[str, list[dict]] = {}
    commits: dict[str, str] = {}
    worker_s = 0.0
    for name in args.campaigns.split(","):
        spec = load_campaign(ROOT / "campaigns" / f"{name}.yaml")
        if args.tuning:
            spec = dataclasses.replace(spec, seed=0)
        print(f"== {name}: {spec.n_total} runs", flush=True)
        commits[name] = flown_commit(out_root / name)
        if not args.no_fly:
            summary = run_campaign(
                spec, CampaignOptions(out_dir=out_root / name, workers=args.workers, dask=args.dask, resume=True)
            )
            worker_s += float((summary.get("cost") or {}).get("wall_time_total_s") or 0.0)
            commits[name] = flown_commit(out_root / name, int(summary.get("runs_flown_now") or 0), spec.n_total)
        rows[name] = list(ResultStore(out_root / name).load().values()) if (out_root / name).exists() else []
        if len(rows[name]) < spec.n_total:
            print(f"   {name}: {len(rows[name])} of {spec.n_total} runs on disk", flush=True)
    calib.append(calibration_us())
    parts = []
    if "sensing" in rows:
        parts += [
            "Missions 1 and 2 (`campaigns/sensing.yaml`):",
            "",
            suites_text(rows["sensing"]),
            "The sensing targets under `vio`:",
            "",
            targets_text(rows["sensing"]),
            "",
            "What each part is worth: the same `vio` seeds flown with it switched off:",
            "",
            parts_text(rows["sensing"]),
            "",
            "`mocap` against the evaluation campaigns on the same plant seeds:",
            "",
            mocap_text(rows["sensing"], out_root),
            "",
        ]
    if "odometry_latency" in rows:
        figure = ROOT / "docs" / "figures" / "sensing_latency.png"
        if not (args.no_readme or args.tuning):
            latency_figure(rows["odometry_latency"], figure)
        parts += [
            "Mission 2 against the odometry latency (`campaigns/odometry_latency.yaml`, `vio` without jitter; "
            "median / worst of the seeds):",
            "",
            latency_text(rows["odometry_latency"]),
            "",
            "![EE and force RMS against odometry latency](figures/sensing_latency.png)",
            "",
        ]
    if "contact_sensing" in rows:
        parts += [
            "Contact on any surface under each suite (`campaigns/contact_sensing.yaml`):",
            "",
            contact_text(
                rows["contact_sensing"], _yaw_demand_ratios(load_campaign(ROOT / "campaigns" / "contact_sensing.yaml"))
            ),
            "",
        ]
    n = sum(len(v) for v in rows.values())
    short = [
        f"`{k}` {len(v)} of {load_campaign(ROOT / 'campaigns' / f'{k}.yaml').n_total}"
        for k, v in rows.items()
        if len(v) < load_campaign(ROOT / "campaigns" / f"{k}.yaml").n_total
    ]
    if short:
        parts.append("**Cut short**: only these runs were flown: " + ", ".join(short) + ".")
    parts.append(
        commits_text(commits)
        + " "
        + f"Regenerated by `.venv/bin/python bench/sensing.py`: {n} runs on report seeds from 10000, "
        f"{worker_s / 3600:.1f} h of worker time in this call on {args.workers} workers "
        f"({(time.perf_counter() - t0) / 60:.1f} min; runs on disk are not flown again), "
        f"calibration {min(calib):.1f}-{max(calib):.1f} us (~10.6 us when quiet)."
    )
    text = "\n".join(parts)
    print(text)
    if args.no_readme or args.tuning:
        return 0
    return write_readme_block("sensing", text)


if __name__ == "__main__":
    sys.exit(main())
