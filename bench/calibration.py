"""The calibration line the benchmarks print: how fast plain Python runs right now on a
shared machine whose speed moves (about 10.6 us for 1000 float multiplications when the
2-core reference machine is quiet, up to 4x that when it is loaded)."""

from __future__ import annotations

import timeit


def calibration_us() -> float:
    """1000 float multiplications in plain Python, microseconds (the best of 5 x 200)."""
    t = timeit.repeat("x = 1.0\nfor _ in range(1000): x *= 1.0000001", number=200, repeat=5)
    return min(t) / 200 * 1e6
