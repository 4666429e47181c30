#!/usr/bin/env python3
"""Cost of the plant's per-step extremes (``uam_sitl.extremes``: the force peak, the clearance
of every geom, the non-finite flag, on every 1 kHz step) while flying the shipped missions in
process, beside the plant step without them, in the same run. Target: <= 3 us per physics
step. Prints medians; always exits 0.

Two measures, both on mission 1 and mission 2 (in process, MuJoCo):

* *direct*: the time spent inside ``StepExtremes.observe`` and ``check_finite`` on every
  step of a flight (perf_counter around each call, less the cost of an empty timed call),
  divided by the flight's physics steps;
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

from calibration import calibration_us  # noqa: E402
from uam_sitl import extremes as X  # noqa: E402
from uam_sitl import plant as plant_mod  # noqa: E402
from uam_sitl import runner  # noqa: E402

TARGET_US = 3.0
MISSIONS = ("mission1", "mission2")


def _fly(mission: str, extremes: bool, out: Path) -> tuple[float, int]:
    """Wall time (s) and physics steps of one in-process flight."""
    plant_cls = plant_mod.Plant
    runner.Plant = functools.partial(plant_cls, extremes=extremes)
    try:
        t0 = time.perf_counter()
        res = runner.run_mission(ROOT / "config" / "missions" / f"{mission}.yaml",
                                 runner.RunOptions(out_dir=out, progress=False, write_figures=False, write_log=False))
        wall = time.perf_counter() - t0
    finally:
        runner.Plant = plant_cls
    return wall, int(round(res.metrics["sim_time_s"] / 1e-3))


def _direct(mission: str, out: Path) -> float:
    """Microseconds per physics step inside the extremes' calls over one flight."""
    spent = [0.0, 0]
    obs, fin = X.StepExtremes.observe, X.StepExtremes.check_finite
    clock = time.perf_counter

    def timed(f):
        def g(*a):
            t0 = clock()
            f(*a)
            spent[0] += clock() - t0
            spent[1] += 1
        return g

    def empty(*a):
        return None

    te = timed(empty)
    for _ in range(200000):
        te(None)
    base = spent[0] / spent[1]  # what the timer itself adds to each timed call
    spent[:] = [0.0, 0]
    X.StepExtremes.observe, X.StepExtremes.check_finite = timed(obs), timed(fin)
    try:
        _, steps = _fly(mission, True, out)
    finally:
        X.StepExtremes.observe, X.StepExtremes.check_finite = obs, fin
    return (spent[0] - base * spent[1]) / steps * 1e6


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=3, help="on/off pairs per mission (default 3)")
    args = ap.parse_args()
    print(f"calibration: {calibration_us():.1f} us per 1000 float multiplications")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for mission in MISSIONS:
            direct = statistics.median(_direct(mission, out) for _ in range(2))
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
            print(f"{mission}: extremes inside their calls {direct:5.2f} us/step (target <= {TARGET_US:g}: {verdict}); "
                  f"whole run {statistics.median(base):6.1f} us/step without, +{d:5.2f} us/step with "
                  f"(ratio {statistics.median(ratios):.3f}, {args.pairs} pairs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
