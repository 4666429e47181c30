"""Campaign executors: throughput, executor overhead, linearity and single-run speed.

A report, not a test: prints the numbers beside the targets with PASS/MISS and exits 0
whatever it measures.

    .venv/bin/python bench/bench_campaign.py [--quick] [--repeats 3]

(a) Throughput on the local pool: one campaign of ``--runs`` (16) runs of a mid-length
    mission (short_hold with its last hold stretched to 6.5 s: 8 s simulated) with 1 and
    with 2 workers, ``--repeats`` times each, interleaved; median runs/s and their ratio
    (target >= 1.8x on 2 cores).
(b) Executor overhead per run: (campaign wall x workers - sum of the runs' in-worker
    ``wall_time_s``) / runs, as a % of the mean in-worker run wall; the campaign wall is
    the executor's (``summary.json`` ``campaign.wall_time_s``: pool or cluster start-up,
    the runs, the rows stored; not task building or the summary). Local pool (target
    <= 3 %) and Dask ``LocalCluster`` (``--dask local``, target <= 10 %) on (a)'s
    campaign. Also given without the start-up (the time to the first row on disk minus
    that run's own wall time): what remains is the cost per run of a long campaign.
(c) Linearity: per-run wall (campaign wall / runs) of the 3 s short_hold mission at
    100 and at 400 runs on 2 workers (``--quick``: 20 and 80), target within 5 %; the
    fixed cost and the marginal per-run wall fitted through both.
(d) Single-run speed: the real-time factor (``metrics.json``: simulated time over the
    simulation loop's wall time) of mission 1 flown by ``run_mission`` in this process
    and by the campaign worker in a pool of one, interleaved; the campaign must not slow
    the run (their ratio ~1, and the flight metrics equal).
(e) Runs per hour per core: (a)'s mission on 1 worker, and mission 2 (two runs through
    the campaign worker, one worker); the projected cost of 1,000 runs of
    ``campaigns/contact_any_surface.yaml`` (mission 2 length; while that file is not in
    the repository, from mission 2 itself).

The machine is shared (2 cores): the calibration line, read at the start and the end,
shows how fast Python runs now.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
for _p in (REPO / "src", REPO / "sitl"):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

from uam_sitl.campaign.driver import CampaignOptions, run_campaign  # noqa: E402
from uam_sitl.campaign.spec import load_campaign  # noqa: E402
from uam_sitl.campaign.store import ResultStore  # noqa: E402

from calibration import calibration_us  # noqa: E402  bench/calibration.py (the script folder is on sys.path)

SHORT = REPO / "tests" / "data" / "campaign" / "short_hold.yaml"
MISSION1 = REPO / "config" / "missions" / "mission1.yaml"
MISSION2 = REPO / "config" / "missions" / "mission2.yaml"
CONTACT_ANY = REPO / "campaigns" / "contact_any_surface.yaml"

RATIO_TARGET = 1.8
POOL_OVERHEAD_TARGET_PCT = 3.0
DASK_OVERHEAD_TARGET_PCT = 10.0
LINEARITY_TARGET_PCT = 5.0


def _mark(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def write_campaign(
    folder: Path, name: str, base: Path, runs: int, *, hold_s: float | None = None, seed: int = 10000
) -> Path:
    """A campaign of ``runs`` draws of ``base`` (seeds only; with ``hold_s`` the short
    mission's last hold stretched), the full controller."""
    vary = {"mission.steps[2].duration": hold_s} if hold_s is not None else {}
    body = {"name": name, "base": str(base), "runs": runs, "seed": seed, "ablation": "full", "keep": "none"}
    if vary:
        body["vary"] = vary
    path = folder / f"{name}.yaml"
    path.write_text(json.dumps(body, indent=1) + "\n")  # JSON is YAML
    return path


class Flown:
    """One campaign flown: executor wall, the rows, and the arrival time of each row."""

    def __init__(self, campaign: Path, out: Path, workers: int, dask: str | None = None):
        spec = load_campaign(campaign)
        opts = CampaignOptions(out_dir=out, workers=workers, dask=dask, progress=False, figures=False, keep=("none", 0))
        t0 = time.time()
        summary = run_campaign(spec, opts)
        self.wall_s = float(summary["campaign"]["wall_time_s"])
        self.workers = workers
        self.rows = list(ResultStore(out).load().values())
        assert len(self.rows) == spec.n_total, (len(self.rows), spec.n_total)
        bad = [r for r in self.rows if r["status"] != "ok"]
        if bad:
            raise RuntimeError(f"{campaign}: {len(bad)} runs failed: {bad[0]['error'][-500:]}")
        arrival = {p: p.stat().st_mtime - t0 for p in (out / "results").glob("*.json")}
        first = min(arrival, key=arrival.get)
        first_row = json.loads(first.read_text())
        # start-up: what the first row waited for beyond its own run (pool/cluster start,
        # interpreters importing, task building in the driver)
        self.startup_s = max(0.0, arrival[first] - first_row["wall_time_s"])

    @property
    def n(self) -> int:
        return len(self.rows)

    @property
    def run_walls(self) -> list[float]:
        return [r["wall_time_s"] for r in self.rows]

    @property
    def runs_per_s(self) -> float:
        return self.n / self.wall_s

    def overhead_pct(self, without_startup: bool = False) -> float:
        total = sum(self.run_walls)
        wall = self.wall_s - (self.startup_s if without_startup else 0.0)
        return 100.0 * (wall * self.workers - total) / total


def _fresh(tmp: Path, tag: str) -> Path:
    return Path(tempfile.mkdtemp(prefix=f"{tag}-", dir=tmp))


def throughput_and_overhead(tmp: Path, runs: int, repeats: int) -> dict:
    camp = write_campaign(tmp, "mid", SHORT, runs, hold_s=6.5)
    flown: dict[str, list[Flown]] = {"pool1": [], "pool2": [], "dask2": []}
    for rep in range(repeats):
        for key, workers, dask in (("pool1", 1, None), ("pool2", 2, None), ("dask2", 2, "local")):
            f = Flown(camp, _fresh(tmp, key), workers, dask)
            flown[key].append(f)
            print(
                f"  [{key} #{rep + 1}] wall {f.wall_s:.1f} s, {f.runs_per_s:.3f} runs/s, "
                f"start-up {f.startup_s:.1f} s, run wall median {statistics.median(f.run_walls):.2f} s",
                flush=True,
            )
    med = {k: statistics.median(f.runs_per_s for f in v) for k, v in flown.items()}
    sim_s = flown["pool1"][0].rows[0]["sim_time_s"]
    run_wall = statistics.median(w for f in flown["pool1"] for w in f.run_walls)
    ratio = med["pool2"] / med["pool1"]
    print(
        f"(a) throughput, local pool, {runs} runs of an {sim_s:.0f} s mission "
        f"(in-worker run wall median {run_wall:.2f} s), median of {repeats}:"
    )
    print(f"    1 worker  {med['pool1']:.3f} runs/s")
    print(
        f"    2 workers {med['pool2']:.3f} runs/s   ratio {ratio:.2f}x   target >= {RATIO_TARGET}x  "
        f"{_mark(ratio >= RATIO_TARGET)}"
    )
    print("(b) executor overhead per run, % of the run's wall (median of repeats):")
    for key, label, target in (
        ("pool1", "local pool, 1 worker ", POOL_OVERHEAD_TARGET_PCT),
        ("pool2", "local pool, 2 workers", POOL_OVERHEAD_TARGET_PCT),
        ("dask2", "Dask LocalCluster, 2 ", DASK_OVERHEAD_TARGET_PCT),
    ):
        ov = statistics.median(f.overhead_pct() for f in flown[key])
        ov_steady = statistics.median(f.overhead_pct(without_startup=True) for f in flown[key])
        start = statistics.median(f.startup_s for f in flown[key])
        print(
            f"    {label}: {ov:5.1f} %  target <= {target:.0f} %  {_mark(ov <= target)}   "
            f"start-up {start:.1f} s; without it {ov_steady:5.1f} %"
        )
    return {
        "runs_per_s_1": med["pool1"],
        "runs_per_s_2": med["pool2"],
        "ratio": ratio,
        "sim_s": sim_s,
        "run_wall_s": run_wall,
    }


def linearity(tmp: Path, n_small: int, n_large: int) -> dict:
    walls = {}
    for n in (n_small, n_large):
        camp = write_campaign(tmp, f"lin{n}", SHORT, n, seed=20000)
        f = Flown(camp, _fresh(tmp, f"lin{n}"), 2)
        walls[n] = f
        print(
            f"  [{n} runs] wall {f.wall_s:.1f} s, per run {f.wall_s / n * 1000:.0f} ms, "
            f"run wall median {statistics.median(f.run_walls) * 1000:.0f} ms",
            flush=True,
        )
    a, b = walls[n_small], walls[n_large]
    per_a, per_b = a.wall_s / n_small, b.wall_s / n_large
    dev = 100.0 * (per_b - per_a) / per_a
    marginal = (b.wall_s - a.wall_s) / (n_large - n_small)
    fixed = a.wall_s - n_small * marginal
    mean_run = statistics.fmean(a.run_walls + b.run_walls)
    steady = 100.0 * (marginal * 2 - mean_run) / mean_run
    print(f"(c) linearity, local pool x 2, the {a.rows[0]['sim_time_s']:.0f} s short_hold mission:")
    print(
        f"    per-run wall {per_a * 1000:.0f} ms at {n_small} runs, {per_b * 1000:.0f} ms at {n_large}: "
        f"{dev:+.1f} %  target within {LINEARITY_TARGET_PCT:.0f} %  {_mark(abs(dev) <= LINEARITY_TARGET_PCT)}"
    )
    print(
        f"    fitted: fixed {fixed:.1f} s + {marginal * 1000:.0f} ms per run; in-worker run wall mean "
        f"{mean_run * 1000:.0f} ms, so the steady-state pool overhead is {steady:+.1f} % of a run"
    )
    return {"fixed_s": fixed, "marginal_s": marginal}


def single_run(tmp: Path, repeats: int) -> None:
    from uam_sitl.runner import RunOptions, run_mission

    seed = 10000
    camp = write_campaign(tmp, "m1", MISSION1, 2, seed=seed)  # seeds 10000 (as the direct run) and 10001
    direct, first, second, same = [], [], [], []
    for rep in range(repeats):
        m = run_mission(
            MISSION1,
            RunOptions(seed=seed, ablation="full", out_dir=_fresh(tmp, "direct"), progress=False, write_figures=False),
        ).metrics
        direct.append(m["real_time_factor"])
        rows = sorted(Flown(camp, _fresh(tmp, "m1"), 1).rows, key=lambda r: r["run"])
        first.append(rows[0]["real_time_factor"])
        second.append(rows[1]["real_time_factor"])
        same.append(
            all(
                m.get(k) == rows[0].get(k)
                for k in ("hold_max_deviation_m", "disturbance_max_deviation_m", "torque_estimate_rmse_nm", "completed")
            )
        )
        print(
            f"  [#{rep + 1}] real-time factor direct {direct[-1]:.1f}; in the campaign worker "
            f"{first[-1]:.1f} (its first run), {second[-1]:.1f} (its second)",
            flush=True,
        )
    d, w1, w2 = statistics.median(direct), statistics.median(first), statistics.median(second)
    w = statistics.median(first + second)
    print(f"(d) single run, mission 1 ({m['sim_time_s']:.0f} s), real-time factor, median of {repeats}:")
    print(
        f"    run_mission in-process {d:.1f}; inside the campaign worker {w:.1f} (first run of a fresh "
        f"worker {w1:.1f}, second {w2:.1f}): ratio {w / d:.2f}  target ~1.00 (12-15 at a quiet "
        f"calibration)  {_mark(w / d >= 0.95)}; same metrics as the direct run: {all(same)}"
    )


def cost(tmp: Path, thr: dict) -> None:
    camp = write_campaign(tmp, "m2", MISSION2, 2, seed=10000)
    f = Flown(camp, _fresh(tmp, "m2"), 1)  # one worker: a core's rate, not two workers' contention
    m2_wall = statistics.median(f.run_walls)
    m2_sim = f.rows[0]["sim_time_s"]
    eff = thr["ratio"] / 2.0  # how much of 2 cores 2 workers used in (a)
    per_core_mid = thr["runs_per_s_1"] * 3600
    per_core_m2 = 3600 / m2_wall
    print("(e) runs per hour per core (one worker per core):")
    print(f"    the {thr['sim_s']:.0f} s mission of (a): {per_core_mid:.0f} runs/h/core (measured, 1 worker)")
    print(
        f"    mission 2 ({m2_sim:.0f} s simulated, in-worker run wall {m2_wall:.1f} s): {per_core_m2:.0f} runs/h/core"
    )
    where = (
        f"{CONTACT_ANY.relative_to(REPO)}"
        if CONTACT_ANY.exists()
        else f"{CONTACT_ANY.relative_to(REPO)} (not in the repository yet: mission 2's length)"
    )
    cpu_h = 1000 * m2_wall / 3600
    wall_h = cpu_h / (2 * eff)
    print(
        f"    1,000 runs of {where}: {cpu_h:.2f} core-hours, {wall_h:.2f} h wall on this machine's 2 cores "
        f"(at (a)'s 2-worker efficiency {100 * eff:.0f} %)"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer runs and repeats (about a third of the time)")
    ap.add_argument("--repeats", type=int, default=None, help="repeats of (a), (b) and (d) (default 3; --quick 1)")
    ap.add_argument("--runs", type=int, default=None, help="runs of (a)'s campaign (default 16; --quick 8)")
    args = ap.parse_args(argv)
    repeats = args.repeats or (1 if args.quick else 3)
    runs = args.runs or (8 if args.quick else 16)
    n_small, n_large = (20, 80) if args.quick else (100, 400)
    cal0 = calibration_us()
    print(
        f"calibration: 1000 float multiplications {cal0:.1f} us; {os.cpu_count()} cores; "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as d:
        tmp = Path(d)
        thr = throughput_and_overhead(tmp, runs, repeats)
        linearity(tmp, n_small, n_large)
        single_run(tmp, repeats)
        cost(tmp, thr)
    print(
        f"calibration at the end: {calibration_us():.1f} us; load average {os.getloadavg()[0]:.2f}; "
        f"bench took {time.perf_counter() - t0:.0f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
