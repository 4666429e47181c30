"""Plain-float vector helpers of the control tick, and the input checks in front of it.

Inside a tick 3-vectors are 3 Python floats (tuples or lists), quaternions 4, and rotation
matrices row-major 9-tuples (:func:`uam_fc.geometry.rotmat9`): at this size the interpreter
beats numpy's per-call overhead by an order of magnitude (docs/conventions.md, the hot-path
rule). numpy arrays are built where values leave the controller.

Every helper here does the arithmetic of its numpy counterpart in ``uam_fc.geometry`` in a
fixed order, so results do not depend on which one a caller uses beyond the last bit.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "TWO_PI",
    "wrap_angle",
    "floats",
    "as_floats",
    "finite_floats",
    "all_finite",
    "same_floats",
    "rotate",
    "mv",
    "mtv",
    "dot3",
    "norm3",
    "solve3",
    "rz",
    "yaw_of",
    "ZERO3",
    "add3",
    "sub3",
    "dist3",
]

TWO_PI = 2.0 * math.pi
ZERO3 = (0.0, 0.0, 0.0)


def wrap_angle(angle: float) -> float:
    """``angle`` (rad) wrapped into ``[-pi, pi]`` (IEEE remainder: exact, no drift)."""
    return math.remainder(angle, TWO_PI)


# -- conversions and input checks ----------------------------------------------------
def floats(x) -> list:
    """A short vector as a list of Python floats (numpy's ``tolist`` is the cheap path)."""
    return x.tolist() if type(x) is np.ndarray else [float(v) for v in x]


def as_floats(v, n: int, name: str) -> list[float]:
    """Python floats of a length-``n`` vector (numpy ``tolist`` is the cheap path).

    Raises ``ValueError`` naming ``name`` for a wrong length or non-numbers; finiteness is
    the caller's business.
    """
    t = type(v)
    if t is list or t is tuple:
        # the control tick's usual input (lists/tuples of floats): map(float) is the cheapest copy
        if len(v) == n:
            try:
                return [*map(float, v)]
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be {n} numbers, got {v!r}") from None
    elif t is np.ndarray:
        if v.shape != (n,):
            raise ValueError(f"{name} must have shape ({n},), got {v.shape}")
        return v.tolist()
    try:
        out = [float(x) for x in v]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {n} numbers, got {v!r}") from None
    if len(out) != n:
        raise ValueError(f"{name} must be {n} numbers, got {v!r}")
    return out


def finite_floats(x, n: int) -> list | None:
    """``x`` as a list of ``n`` Python floats if it is ``n`` finite numbers, else None.

    The one check of a sample's vectors at the controller's door: a float numpy vector (what
    the links deliver) takes the cheap path; anything else is read entry by entry, and a
    wrong length, a non-number or a NaN/inf gives None.
    """
    if type(x) is np.ndarray and x.shape == (n,) and x.dtype.kind == "f":
        v = x.tolist()
        return v if all_finite(v) else None
    try:
        if len(x) != n:
            return None
        v = []
        for e in x:
            if not math.isfinite(e):
                return None
            v.append(float(e))
    except TypeError:
        return None
    return v


def all_finite(values: list) -> bool:
    """All the floats are finite (one sum catches any inf/NaN; an overflowing sum of finite
    values falls back to a per-entry check)."""
    if math.isfinite(sum(values)):
        return True
    return all(math.isfinite(x) for x in values)


def same_floats(a, b) -> bool:
    """The same floats, bit for bit as far as the arithmetic can tell (a zero's sign too)."""
    for x, y in zip(a, b):
        if x != y or (x == 0.0 and math.copysign(1.0, x) != math.copysign(1.0, y)):
            return False
    return True


# -- rotations and products ----------------------------------------------------------
def rotate(q, vx: float, vy: float, vz: float) -> tuple:
    """``v`` rotated by the unit quaternion ``q`` (the arithmetic of ``quat_rotate``)."""
    w, x, y, z = q
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz), vz + w * tz + (x * ty - y * tx))


def mv(R, x: float, y: float, z: float) -> tuple:
    """``R @ v`` for a row-major 9-tuple ``R``."""
    return (R[0] * x + R[1] * y + R[2] * z, R[3] * x + R[4] * y + R[5] * z, R[6] * x + R[7] * y + R[8] * z)


def mtv(R, x: float, y: float, z: float) -> tuple:
    """``R.T @ v`` for a row-major 9-tuple ``R``."""
    return (R[0] * x + R[3] * y + R[6] * z, R[1] * x + R[4] * y + R[7] * z, R[2] * x + R[5] * y + R[8] * z)


def add3(a, b) -> tuple:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub3(a, b) -> tuple:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def dist3(a, b) -> float:
    """Euclidean distance of two 3-vectors."""
    return math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)


def dot3(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def norm3(a) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def solve3(A, b):
    """``x`` with ``A x = b`` for a 3x3 ``A`` (row-major 9-tuple): Gaussian elimination with
    partial pivoting, as LAPACK's ``gesv``. ``None`` if ``A`` is exactly singular."""
    r0 = [A[0], A[1], A[2], b[0]]
    r1 = [A[3], A[4], A[5], b[1]]
    r2 = [A[6], A[7], A[8], b[2]]
    # pivot for column 0
    a0, a1, a2 = abs(r0[0]), abs(r1[0]), abs(r2[0])
    if a1 > a0 and a1 >= a2:
        r0, r1 = r1, r0
    elif a2 > a0 and a2 > a1:
        r0, r2 = r2, r0
    p = r0[0]
    if p == 0.0:
        return None
    m1, m2 = r1[0] / p, r2[0] / p
    r1 = [0.0, r1[1] - m1 * r0[1], r1[2] - m1 * r0[2], r1[3] - m1 * r0[3]]
    r2 = [0.0, r2[1] - m2 * r0[1], r2[2] - m2 * r0[2], r2[3] - m2 * r0[3]]
    if abs(r2[1]) > abs(r1[1]):
        r1, r2 = r2, r1
    p1 = r1[1]
    if p1 == 0.0:
        return None
    m = r2[1] / p1
    p2 = r2[2] - m * r1[2]
    if p2 == 0.0:
        return None
    x2 = (r2[3] - m * r1[3]) / p2
    x1 = (r1[3] - r1[2] * x2) / p1
    x0 = (r0[3] - r0[1] * x1 - r0[2] * x2) / p
    return (x0, x1, x2)


# -- yaw ------------------------------------------------------------------------------
def rz(yaw: float, x) -> tuple[float, float, float]:
    """``x`` (a 3-vector) rotated by ``yaw`` (rad) about the down axis."""
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * x[0] - s * x[1], s * x[0] + c * x[1], float(x[2]))


def yaw_of(q) -> float:
    """Yaw (rad) of the quaternion ``q`` (``[w, x, y, z]``)."""
    w, x, y, z = (float(v) for v in q)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
