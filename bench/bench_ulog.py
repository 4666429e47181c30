"""The ULog's cost: mission 1 in process with and without ``flight.ulg``, and its size.

A report, not a test: prints the numbers and exits 0 whatever it measures.

    .venv/bin/python bench/bench_ulog.py [--repeats 3]

(a) Wall time of mission 1 (``run_mission``, no figures, the npz log written in both) with
    and without the ULog, ``--repeats`` runs of each interleaved; the medians, their
    difference and that difference per controller tick (500 Hz) and per message written;
    and the time spent inside the recorder's calls during the runs with it (the cost
    itself, less exposed to a loaded machine than the difference of two walls).
(b) The file: bytes per minute of flight, messages per second.
(c) The recorder alone: :meth:`FlightUlog.record` after each tick of a hovering
    controller (no plant), into an in-memory file, the calls timed: mean per tick.

The machine is shared (2 cores): the calibration line shows how fast Python runs now.
"""

from __future__ import annotations

import argparse
import io
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from uam_fc.config import default_vehicle_path, load_vehicle
from uam_fc.control.params import load_controller
from uam_fc.controller_io import Setpoints
from uam_fc.flight_controller import FlightController
from uam_fc.messages import ImuSample, PositionSetpoint, VehicleState
from uam_fc.ulog import FlightUlog

from calibration import calibration_us

REPO = Path(__file__).resolve().parents[1]
MISSION = REPO / "config" / "missions" / "mission1.yaml"


_SPENT = [0.0]


def _timed(fn):
    def wrapper(*a, **kw):
        c0 = time.perf_counter()
        try:
            return fn(*a, **kw)
        finally:
            _SPENT[0] += time.perf_counter() - c0

    return wrapper


def fly(out: Path, ulog: bool):
    """One run; its wall time, its result and the time spent inside the recorder's calls."""
    from uam_sitl.runner import RunOptions, run_mission

    _SPENT[0] = 0.0
    t0 = time.perf_counter()
    res = run_mission(MISSION, RunOptions(out_dir=out, progress=False, write_figures=False, write_ulog=ulog))
    return time.perf_counter() - t0, res, _SPENT[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    print(f"calibration: 1000 float multiplications take {calibration_us():.1f} us")
    walls = {False: [], True: []}
    inside = []
    FlightUlog.record = _timed(FlightUlog.record)
    FlightUlog.record_truth = _timed(FlightUlog.record_truth)
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            for ulog in (False, True):
                w, res, spent = fly(Path(tmp) / f"{r}-{int(ulog)}", ulog)
                walls[ulog].append(w)
                if ulog:
                    inside.append(spent)
        sim_s = float(res.metrics["sim_time_s"])
        path = Path(tmp) / f"{args.repeats - 1}-1" / "flight.ulg"
        size = path.stat().st_size
        from pyulog import ULog

        u = ULog(str(path))
        n_msgs = sum(len(d.data["timestamp"]) for d in u.data_list)
    off, on = statistics.median(walls[False]), statistics.median(walls[True])
    ticks = sim_s * load_controller(None).rates.inner_hz
    print(f"(a) mission 1, {sim_s:.1f} s simulated, medians of {args.repeats}:")
    print(f"    without ULog {off:.2f} s, with {on:.2f} s: +{on - off:.2f} s ({100 * (on - off) / off:+.1f} %)")
    print(f"    {1e6 * (on - off) / ticks:.1f} us per 500 Hz tick, {1e6 * (on - off) / n_msgs:.2f} us per message")
    rec_s = statistics.median(inside)
    print(
        f"    inside the recorder's calls (record, record_truth): {rec_s:.2f} s, {1e6 * rec_s / ticks:.1f} us per tick"
    )
    runs = "; ".join(
        f"{k}: " + ", ".join(f"{w:.2f}" for w in walls[v]) for k, v in (("without", False), ("with", True))
    )
    print(f"    runs {runs}")
    print(f"(b) flight.ulg {size / 1e6:.2f} MB: {size / 1e6 * 60 / sim_s:.2f} MB per minute of flight, ")
    print(f"    {n_msgs} data messages, {n_msgs / sim_s:.0f} per second")
    # (c) the recorder alone: a hovering controller, each tick's record() timed
    vp, cp = load_vehicle(default_vehicle_path()), load_controller(None)
    fc = FlightController(vp, cp)
    imu = ImuSample(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, -9.81))
    sp = Setpoints(vehicle=PositionSetpoint(np.array((0.0, 0.0, -1.0))))
    rec = FlightUlog(io.BytesIO(), cp, gravity=vp.gravity)
    n, spent = 10_000, 0.0
    for k in range(n):
        t = k * 0.002
        odo = VehicleState(t, (0.0, 0.0, -1.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        out = fc.update(t, sp, odometry=odo if k % 2 == 0 else None, imu=imu)
        c0 = time.perf_counter()
        rec.record(t, fc, out, sp, imu)
        spent += time.perf_counter() - c0
    per = spent / n
    print(f"(c) FlightUlog.record alone: {1e6 * per:.1f} us per 500 Hz tick (mean over {n} ticks)")
    print(f"calibration: 1000 float multiplications take {calibration_us():.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
