"""Floating-point tolerances that say why (issue #11).

A float result is only as exact as the arithmetic that made it: every flop may round by
half an ulp, and numpy's own kernels (SIMD sin/cos/exp, BLAS dot products with or without
FMA, LAPACK's SVD and solves) differ between builds and CPUs by a few ulp more. A check at
a relative 1e-15 on a computed value therefore tests the numpy build, not our code: a fresh
install with a newer numpy failed ``test_thrust_beyond_authority`` by 1.2e-15 relative.

So a check of a computed float states its bound as a count of ulps (units in the last
place, ``EPS`` = 2.2e-16 times the magnitude) of the quantities involved, with the reason
for the count next to it: a handful of flops gets 16-64 ulp, long chains (solves, RNEA,
integrators) say how they got theirs. Exact ``==`` stays only where the value is copied,
clamped to a constant, reset to 0.0 or produced twice by the same arithmetic (determinism
and bit-identity checks).
"""

from __future__ import annotations

import numpy as np

EPS = float(np.finfo(float).eps)  # one ulp of 1.0: 2.220446049250313e-16


def ulps(n: float, scale: float = 1.0) -> float:
    """``n`` units in the last place of a quantity of magnitude ``scale``: ``n * EPS * |scale|``.

    Use as ``atol`` for a result whose operands are of magnitude ``scale`` (a component
    expected to be zero is as accurate as the largest term that cancelled into it), or
    with ``scale=1.0`` as an ``rtol``.
    """
    return float(n) * EPS * abs(float(scale))
