"""Cost of the flight controller's tick in the closed loop, and the in-process missions' speed.

A report, not a test: prints the numbers, the contract's targets beside them with
PASS/MISS, and exits 0 whatever it measures.

    .venv/bin/python bench/bench_fc.py [--sim-time 10] [--runs 3] [--no-missions]

1. ``FlightController.update`` timed call by call (``perf_counter_ns``) while mission 1 flies
   in-process for ``--sim-time`` seconds of simulated time (take-off, then the goto): the
   median, p90, p99 and mean (us) over all ticks, over the inner-only ticks, and over the
   ticks where the outer loop and/or the arm loop also ran. The timer's own cost (an empty
   call through the same wrapper) is measured and subtracted.
2. The end-to-end ``real_time_factor`` (simulated / wall time of the whole lockstep loop:
   plant, controller, sequencer, log) of mission 1 and mission 2 in-process, median of
   ``--runs`` runs (figures off).

The calibration line (1000 float multiplications in plain Python) shows how fast the
machine runs at the moment; on a shared machine compare runs through it.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
import timeit
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

import uam_sitl.runner as runner  # noqa: E402
from uam_fc.flight_controller import FlightController  # noqa: E402

MISSIONS = {
    "mission1": REPO / "config" / "missions" / "mission1.yaml",
    "mission2": REPO / "config" / "missions" / "mission2.yaml",
}

# The targets on the 2-core reference machine.
TICK_P50_TARGET_US = 150.0
RTF_TARGET = 10.0


def calibration() -> float:
    """Median time (us) of 1000 plain-Python float multiplications."""
    ns: dict = {}
    exec("def f(a, b):\n" + "    x = a * b\n" * 1000, ns)  # noqa: S102 - fixed benchmark source
    f = ns["f"]
    times = timeit.repeat(lambda: f(1.1, 2.2), repeat=7, number=2000)
    return statistics.median(t / 2000 * 1e6 for t in times)


class _TimedFlightController(FlightController):
    """FlightController whose ``update`` records its duration and which loops it ran."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.samples: list[tuple[int, bool]] = []  # (ns, outer or arm loop ran)

    def update(self, *args, **kwargs):
        # A loop beyond the inner one runs when it is due and the navigation filter is up
        # (before that, update only outputs the disarmed/initial command).
        slow = self.setpoints_due()
        t0 = time.perf_counter_ns()
        out = super().update(*args, **kwargs)
        dt = time.perf_counter_ns() - t0
        self.samples.append((dt, slow and self.nav.initialized))
        return out


def _timer_overhead_ns() -> float:
    """Median cost of the wrapper's timing around a call that does nothing."""

    class _Base:
        def update(self, *args, **kwargs):
            return None

    class _Timed(_Base):
        def update(self, *args, **kwargs):
            t0 = time.perf_counter_ns()
            out = super().update(*args, **kwargs)
            self.last = time.perf_counter_ns() - t0
            return out

    obj, samples = _Timed(), []
    for _ in range(20000):
        obj.update(0.0, None, odometry=None, imu=None, arm=None)
        samples.append(obj.last)
    return float(np.median(samples))


def _stats(values_us: np.ndarray) -> str:
    if values_us.size == 0:
        return "no samples"
    p50, p90, p99 = np.percentile(values_us, (50, 90, 99))
    return f"median {p50:7.1f}  p90 {p90:7.1f}  p99 {p99:7.1f}  mean {values_us.mean():7.1f}  (n = {values_us.size})"


def tick_cost(sim_time_s: float, out_dir: Path) -> float:
    """Times every FlightController.update while mission 1 flies; returns the overall median."""
    created: list[_TimedFlightController] = []

    def factory(*args, **kwargs):
        fc = _TimedFlightController(*args, **kwargs)
        created.append(fc)
        return fc

    overhead = _timer_overhead_ns()
    original = runner.FlightController
    runner.FlightController = factory
    try:
        runner.run_mission(
            MISSIONS["mission1"],
            runner.RunOptions(out_dir=out_dir, progress=False, write_figures=False, max_time_s=sim_time_s),
        )
    finally:
        runner.FlightController = original
    samples = created[0].samples
    ns = np.array([s[0] for s in samples], dtype=float) - overhead
    slow = np.array([s[1] for s in samples], dtype=bool)
    us = ns / 1000.0
    print(
        f"FlightController.update in the closed loop (mission 1, first {sim_time_s:g} s; "
        f"timer overhead {overhead / 1000.0:.2f} us subtracted), us:"
    )
    print(f"  all ticks              {_stats(us)}")
    print(f"  inner loop only        {_stats(us[~slow])}")
    print(f"  with outer/arm loops   {_stats(us[slow])}")
    p50 = float(np.median(us))
    verdict = "PASS" if p50 <= TICK_P50_TARGET_US else "MISS"
    print(f"  tick p50 {p50:.1f} us  target <= {TICK_P50_TARGET_US:g} us  {verdict}")
    return p50


def mission_rtf(name: str, runs: int, out_dir: Path) -> float:
    rtfs = []
    for _ in range(runs):
        res = runner.run_mission(
            MISSIONS[name], runner.RunOptions(out_dir=out_dir, progress=False, write_figures=False)
        )
        rtfs.append(float(res.metrics["real_time_factor"]))
    rtf = statistics.median(rtfs)
    verdict = "PASS" if rtf >= RTF_TARGET else "MISS"
    runs_text = ", ".join(f"{r:.2f}" for r in rtfs)
    print(f"  {name}: real_time_factor {rtf:6.2f} (median of {runs}: {runs_text})  target >= {RTF_TARGET:g}  {verdict}")
    return rtf


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--sim-time", type=float, default=10.0, help="simulated seconds of mission 1 for the tick timing"
    )
    parser.add_argument("--runs", type=int, default=3, help="runs per mission for the real-time factor")
    parser.add_argument("--no-missions", action="store_true", help="only the tick timing")
    args = parser.parse_args(argv)
    print(f"calibration: 1000 float multiplications take {calibration():.1f} us")
    with tempfile.TemporaryDirectory() as tmp:
        tick_cost(args.sim_time, Path(tmp) / "ticks")
        if not args.no_missions:
            print("In-process missions (plant + controller + sequencer + log, lockstep):")
            for name in MISSIONS:
                mission_rtf(name, max(1, args.runs), Path(tmp) / name)
    return 0


if __name__ == "__main__":
    try:
        main()
    except Exception as exc:  # a report, not a test: say what failed and still exit 0
        print(f"bench_fc: {type(exc).__name__}: {exc}", file=sys.stderr)
    sys.exit(0)
