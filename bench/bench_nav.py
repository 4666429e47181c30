"""Cost of the navigation filter per IMU predict and per odometry correction (median, us).

Run: ``PYTHONPATH=src:sitl python bench/bench_nav.py``. Not a test: timings depend on the
machine. Compares the settings the report names: mocap (250 Hz, no delay), vio (30 Hz,
25 ms late), and each with bias estimation / delay compensation switched off.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import time

from uam_fc.control.params import load_controller
from uam_fc.nav import NavFilter


def run(params, odo_hz: float, delay_s: float, seconds: float = 6.0):
    nav = NavFilter(params, 9.81, 0.002)
    t_pred, t_corr = [], []
    clock = time.perf_counter_ns
    n_odo = max(1, round(500 / odo_hz))
    pending = []
    for i in range(int(seconds * 500)):
        t = i * 0.002
        w = [0.1 * math.sin(t), 0.05, -0.02]
        f = [0.1, -0.05, -9.81 + 0.01 * math.cos(t)]
        if i % n_odo == 0:
            pending.append(t)
        t0 = clock()
        nav.predict_floats(t, w, f)
        t1 = clock()
        if nav.initialized:
            t_pred.append(t1 - t0)
        while pending and pending[0] <= t - delay_s + 1e-9:
            tm = pending.pop(0)
            p, v, q = [0.01 * tm, 0.0, -1.0], [0.01, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
            t0 = clock()
            nav.correct_floats(tm, p, v, q, [0.0, 0.0, 0.0], t)
            t_corr.append(clock() - t0)
    return statistics.median(t_pred) / 1e3, statistics.median(t_corr) / 1e3


def main() -> None:
    base = load_controller().nav
    cases = [("mocap 250 Hz, 0 ms", base, 250.0, 0.0)]
    vio = dataclasses.replace(base, odometry_rate=30.0)
    cases.append(("vio 30 Hz, 25 ms", vio, 30.0, 0.025))
    cases.append(("vio, no bias estimation", dataclasses.replace(vio, bias_estimation=False), 30.0, 0.025))
    cases.append(("vio, no delay compensation", dataclasses.replace(vio, delay_compensation=False), 30.0, 0.025))
    cases.append(
        (
            "vio, neither (no delay compensation, no bias estimation)",
            dataclasses.replace(vio, delay_compensation=False, bias_estimation=False),
            30.0,
            0.025,
        )
    )
    for name, p, hz, d in cases:
        pr, co = run(p, hz, d)
        print(f"{name:45s} predict {pr:6.2f} us   correct {co:6.2f} us  (median)")


if __name__ == "__main__":
    main()
