"""The plane an ``ee_path`` step presses on, and the lines and arcs it traces there.

A plane has a unit normal out of the surface and deterministic in-plane axes
(:func:`plane_axes`), so that a path given in plane coordinates means the same thing on every
load. Segments are in plane coordinates relative to the path's start point, m. World NED,
read-only numpy arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Plane", "LineSegment", "ArcSegment", "Segment", "plane_axes", "read_only", "MIN_NORM"]

MIN_NORM = 1e-6  # normals / axes shorter than this are rejected (zero normal)


def read_only(a) -> np.ndarray:
    """``a`` as a read-only float array."""
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _cross(a, b) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def plane_axes(normal, u_hint=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit normal and deterministic in-plane axes ``(n, u, v)`` of a plane.

    ``normal`` (3,) any non-zero length (normalized here). ``u`` is ``u_hint`` (default NED
    north; NED east when ``|n_north| > 0.995``) projected onto the plane and normalized;
    ``v = u x n``, so ``(u, v, -n)`` is right-handed: for ``n = [0, 0, -1]`` (facing up)
    ``u`` = north, ``v`` = east. Raises ``ValueError`` on a zero normal or a hint parallel to it.
    """
    n = np.asarray(normal, dtype=float)
    norm = float(np.linalg.norm(n))
    if not norm >= MIN_NORM:
        raise ValueError(f"normal must be non-zero, got {n.tolist()}")
    n = n / norm
    if u_hint is None:
        u_hint = (1.0, 0.0, 0.0) if abs(n[0]) <= 0.995 else (0.0, 1.0, 0.0)
    h = np.asarray(u_hint, dtype=float)
    hn = float(np.linalg.norm(h))
    if not hn >= MIN_NORM:
        raise ValueError(f"u_axis must be non-zero, got {h.tolist()}")
    h = h / hn
    u = h - float(h @ n) * n
    un = float(np.linalg.norm(u))
    if un < 1e-3:
        raise ValueError(f"u_axis {h.tolist()} is (nearly) parallel to the normal {n.tolist()}")
    u = u / un + 0.0  # + 0.0 turns -0.0 into 0.0 (cosmetic, for printing)
    v = np.array(_cross(u, n)) + 0.0
    return read_only(n + 0.0), read_only(u), read_only(v)


@dataclass(frozen=True, slots=True)
class Plane:
    """A plane: ``point_ned`` (m) on it, unit ``normal_ned`` out of the surface towards the
    tool, in-plane unit axes ``u_ned``, ``v_ned`` (see :func:`plane_axes`).

    Plane coordinates ``(u, v, w)``: ``p_ned = point + u*u_ned + v*v_ned + w*normal_ned``;
    ``w > 0`` is above the surface (tool side).
    """

    point_ned: np.ndarray
    normal_ned: np.ndarray
    u_ned: np.ndarray
    v_ned: np.ndarray

    def to_ned(self, u: float, v: float, w: float = 0.0) -> np.ndarray:
        """NED point (3,) of plane coordinates ``(u, v, w)``, m."""
        return self.point_ned + u * self.u_ned + v * self.v_ned + w * self.normal_ned

    def coords(self, p_ned) -> np.ndarray:
        """Plane coordinates ``(u, v, w)`` (3,) of a NED point, m."""
        d = np.asarray(p_ned, dtype=float) - self.point_ned
        return np.array((d @ self.u_ned, d @ self.v_ned, d @ self.normal_ned))


@dataclass(frozen=True, slots=True)
class LineSegment:
    """Straight line in plane coordinates, relative to the path's start point (m)."""

    start_uv: np.ndarray  # (2,)
    end_uv: np.ndarray  # (2,)

    @property
    def length(self) -> float:
        return math.hypot(self.end_uv[0] - self.start_uv[0], self.end_uv[1] - self.start_uv[1])


@dataclass(frozen=True, slots=True)
class ArcSegment:
    """Circular arc in plane coordinates relative to the path's start point (m).

    Starts at ``start_uv``, turns about ``center_uv`` by ``angle`` (rad, non-zero; positive
    from ``u`` towards ``v``; |angle| may exceed 2 pi).
    """

    start_uv: np.ndarray  # (2,)
    center_uv: np.ndarray  # (2,)
    angle: float

    @property
    def radius(self) -> float:
        return math.hypot(self.start_uv[0] - self.center_uv[0], self.start_uv[1] - self.center_uv[1])

    @property
    def start_angle(self) -> float:
        """Polar angle of the start point about the centre, rad (from ``u`` towards ``v``)."""
        return math.atan2(self.start_uv[1] - self.center_uv[1], self.start_uv[0] - self.center_uv[0])

    @property
    def length(self) -> float:
        return self.radius * abs(self.angle)

    @property
    def end_uv(self) -> np.ndarray:
        phi = self.start_angle + self.angle
        r = self.radius
        return read_only((self.center_uv[0] + r * math.cos(phi), self.center_uv[1] + r * math.sin(phi)))


Segment = LineSegment | ArcSegment
