"""Geometry of the generators: yaw rotations, directions, rotations between normals, and the
contact patches the approach legs must not touch.

Pure functions of their arguments (and of the ``rng`` passed in); NED world, FRD body,
angles in rad unless a name ends ``_deg``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uam_fc.vectors import rz, wrap_angle

#: m: a tool point closer than this to a surface's slab (in front, behind, beside the patch)
#: counts as touching it on an approach or departure leg.
TOUCH_MARGIN_M = 0.02
_TOL = 1e-9  # equality of points and unit normals read from the same YAML numbers


def _rz(yaw: float, x) -> np.ndarray:
    """:func:`uam_fc.vectors.rz` as an array (the generators' vectors are numpy)."""
    return np.array(rz(yaw, x))


_wrap = wrap_angle


def _unit_sphere(rng: np.random.Generator) -> np.ndarray:
    """A direction uniform on the unit sphere (normalised Gaussian; redrawn if degenerate)."""
    while True:
        v = rng.standard_normal(3)
        n = float(np.linalg.norm(v))
        if n > 1e-9:
            return v / n


def _rotation_between(a: np.ndarray, b: np.ndarray, fallback_axis: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit ``a`` to unit ``b`` (Rodrigues); for opposite
    vectors a half turn about ``fallback_axis`` (a unit vector perpendicular to ``a``)."""
    v = np.cross(a, b)
    c = float(a @ b)
    if c < -1.0 + 1e-12:
        k = fallback_axis
        return 2.0 * np.outer(k, k) - np.eye(3)
    vx = np.array(((0.0, -v[2], v[1]), (v[2], 0.0, -v[0]), (-v[1], v[0], 0.0)))
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


def _normal_of(tilt_deg: float, azimuth_deg: float) -> np.ndarray:
    """Unit normal (NED) of a surface tilted ``tilt_deg`` from facing up, facing the
    horizontal direction ``azimuth_deg`` (from north towards east)."""
    t, a = math.radians(tilt_deg), math.radians(azimuth_deg)
    return np.array((math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), -math.cos(t)))


@dataclass
class _Patch:
    """A contact plane as the approach checks see it (after the move)."""

    point: np.ndarray
    n: np.ndarray
    u: np.ndarray
    v: np.ndarray
    size: tuple | None
    thickness: float

    def touches(self, tool: np.ndarray) -> bool:
        """The tool point (NED) is within :data:`TOUCH_MARGIN_M` of the surface's slab."""
        d = tool - self.point
        w = float(d @ self.n)
        if self.size is None:
            return w < TOUCH_MARGIN_M  # an infinite plane: the tool must stay in front of it
        if abs(float(d @ self.u)) > 0.5 * self.size[0] + TOUCH_MARGIN_M:
            return False
        if abs(float(d @ self.v)) > 0.5 * self.size[1] + TOUCH_MARGIN_M:
            return False
        return -self.thickness - TOUCH_MARGIN_M < w < TOUCH_MARGIN_M

    def top_z(self) -> float:
        """NED z of the patch's highest point (-inf for an infinite tilted plane)."""
        if self.size is None:
            return -math.inf if abs(float(self.n[2])) < 1.0 - 1e-12 else float(self.point[2])
        hu, hv = 0.5 * self.size[0], 0.5 * self.size[1]
        return min(float((self.point + su * hu * self.u + sv * hv * self.v)[2]) for su in (-1, 1) for sv in (-1, 1))

    def bottom_z(self) -> float:
        if self.size is None:
            return math.inf if abs(float(self.n[2])) < 1.0 - 1e-12 else float(self.point[2])
        hu, hv = 0.5 * self.size[0], 0.5 * self.size[1]
        return max(float((self.point + su * hu * self.u + sv * hv * self.v)[2]) for su in (-1, 1) for sv in (-1, 1))


def _leg_touches(p0, yaw0, p1, yaw1, tool_frd, patches) -> bool:
    """Does the tool touch a patch on a goto leg from ``(p0, yaw0)`` to ``(p1, yaw1)``?
    Position and yaw follow the same min-jerk fraction (the sequencer's goto), so the leg is
    sampled in that fraction, every 5 mm of vehicle travel and 0.02 rad of yaw at least."""
    p0, p1 = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
    dyaw = _wrap(yaw1 - yaw0)
    n = max(20, int(math.ceil(float(np.linalg.norm(p1 - p0)) / 0.005)), int(math.ceil(abs(dyaw) / 0.02)))
    for s in np.linspace(0.0, 1.0, n + 1):
        tool = p0 + s * (p1 - p0) + _rz(yaw0 + s * dyaw, tool_frd)
        if any(pt.touches(tool) for pt in patches):
            return True
    return False
