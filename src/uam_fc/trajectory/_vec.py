"""3-vector arithmetic of the reference generator on tuples of Python floats.

The phases and the sequencer run on every control tick, where a numpy call on a 3-vector
costs more than the arithmetic written out (the hot-path rule of docs/conventions.md).
"""

from __future__ import annotations

import math

ZERO = (0.0, 0.0, 0.0)


def wrap(angle: float) -> float:
    """``angle`` (rad) wrapped to [-pi, pi]."""
    return math.remainder(angle, 2.0 * math.pi)


def rz(yaw: float, x) -> tuple[float, float, float]:
    """``R_z(yaw) x``: ``x`` turned by ``yaw`` (rad) about the vertical."""
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * x[0] - s * x[1], s * x[0] + c * x[1], float(x[2]))


def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def dist(a, b) -> float:
    """Euclidean distance of two 3-vectors."""
    return math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)
