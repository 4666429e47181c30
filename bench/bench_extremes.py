#!/usr/bin/env python3
"""Cost of the plant's per-step extremes (``uam_sitl.extremes``: the force peak, the clearance
of every geom, the non-finite flag, on every 1 kHz step) while flying the shipped missions in
process, beside the plant step without them, in the same run. Target: <= 3 us per physics
step. Prints medians; always exits 0.

Two measures, both on mission 1 and mission 2 (in process, MuJoCo):

* *direct*: ``StepExtremes.observe`` and ``check_finite`` replayed on the inputs of every
  step of a flight (recorded while flying), best of 5, per step;
* *whole run*: the wall time per physics step of the flight with the extremes and without
  (``Plant(extremes=False)``), runs alternated in pairs; the median of the pairs'
  differences, and their ratio.

    .venv/bin/python bench/bench_extremes.py --pairs 3
"""

from __future__ import annotations

import argparse
import functools
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "sitl"))

from uam_sitl import extremes as X  # noqa: E402
from uam_sitl import plant as plant_mod  # noqa: E402
from uam_sitl import runner  # noqa: E402

from calibration import calibration_us  # noqa: E402

TARGET_US = 3.0
MISSIONS = ("mission1", "mission2")


def _fly(mission: str, extremes: bool, out: Path) -> tuple[float, int]:
    """Wall time (s) and physics steps of one in-process flight."""
    plant_cls = plant_mod.Plant
    runner.Plant = functools.partial(plant_cls, extremes=extremes)
    try:
        t0 = time.perf_counter()
        res = runner.run_mission(
            ROOT / "config" / "missions" / f"{mission}.yaml",
            runner.RunOptions(out_dir=out, progress=False, write_figures=False, write_log=False),
        )
        wall = time.perf_counter() - t0
    finally:
        runner.Plant = plant_cls
    return wall, int(round(res.metrics["sim_time_s"] / 1e-3))


def _direct(mission: str, out: Path, repeats: int = 5) -> tuple[float, float]:
    """``(us per step inside the extremes' calls, us per plant step)`` of one flight: every
    step's inputs are recorded, then replayed through a fresh ``StepExtremes`` (best of
    ``repeats``); the plant step's cost is the flight's wall time per step without extremes."""
    calls = []
    obs, _fin, init = X.StepExtremes.observe, X.StepExtremes.check_finite, X.StepExtremes.__init__
    made = []

    def record_init(self, *a, **k):
        init(self, *a, **k)
        made.append((a, k))

    def record(self, t, x, R, fn):
        calls.append((t, list(x), tuple(R), fn))
        obs(self, t, x, R, fn)

    X.StepExtremes.__init__, X.StepExtremes.observe = record_init, record
    try:
        _fly(mission, True, out)
    finally:
        X.StepExtremes.__init__, X.StepExtremes.observe = init, obs
    args, kw = made[-1]
    best = float("inf")
    for _ in range(repeats):
        ext = X.StepExtremes(*args, **kw)
        t0 = time.perf_counter()
        for k, (t, x, R, fn) in enumerate(calls):
            ext.observe(t, x, R, fn)
            ext.check_finite(x, fn)
            if k % 10 == 0:
                ext.take()
        best = min(best, time.perf_counter() - t0)
    wall, steps = _fly(mission, False, out)
    return best / len(calls) * 1e6, wall / steps * 1e6


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=3, help="on/off pairs per mission (default 3)")
    args = ap.parse_args()
    print(f"calibration: {calibration_us():.1f} us per 1000 float multiplications")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for mission in MISSIONS:
            direct, step_us = _direct(mission, out)
            diffs, ratios, base = [], [], []
            for k in range(args.pairs):
                order = (True, False) if k % 2 == 0 else (False, True)
                per = {}
                for on in order:
                    wall, steps = _fly(mission, on, out)
                    per[on] = wall / steps * 1e6
                diffs.append(per[True] - per[False])
                ratios.append(per[True] / per[False])
                base.append(per[False])
            d = statistics.median(diffs)
            verdict = "PASS" if direct <= TARGET_US else "MISS"
            print(
                f"{mission}: extremes {direct:5.2f} us/step (target <= {TARGET_US:g}: {verdict}; "
                f"{100 * direct / step_us:.1f} % of the {step_us:.1f} us a step costs in that flight); whole run "
                f"{statistics.median(base):6.1f} us/step without, {d:+5.2f} us/step with "
                f"(ratio {statistics.median(ratios):.3f}, {args.pairs} pairs)"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
