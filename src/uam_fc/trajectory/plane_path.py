"""The chain of lines and arcs of an ``ee_path`` step, timed: :class:`PlanePath`.

Plane coordinates (u, v) as :class:`uam_fc.mission.Plane` defines them (m). The reference
slows to a stop at every corner and passes tangent junctions at speed; the speed profile of
each stretch between corners is a :class:`~uam_fc.trajectory.profiles.RampProfile`. The
sequencer samples it on every tick of the ``path`` phase.
"""

from __future__ import annotations

import bisect
import math

from ..mission import ArcSegment
from .profiles import RampProfile

CORNER_ANGLE = 1e-3  # rad: junctions turning less than this are passed at speed


class PlanePath:
    """The chain of lines and arcs of an ``ee_path`` placed at ``start_uv`` (plane coordinates,
    m), timed at ``speed`` with ramps of peak acceleration ``accel``.

    ``runs``: groups of consecutive segments joined without a corner (direction change below
    :data:`CORNER_ANGLE`); the reference stops only between runs. ``sample(t)`` returns plane
    coordinates ``(u, v)``, their rates and accelerations (tuples of 2).
    """

    def __init__(self, segments, start_uv, speed: float, accel: float):
        su, sv = float(start_uv[0]), float(start_uv[1])
        self.segments = []  # (kind, data, length)
        for seg in segments:
            if isinstance(seg, ArcSegment):
                c = (seg.center_uv[0] + su, seg.center_uv[1] + sv)
                self.segments.append(("arc", (c, seg.radius, seg.start_angle, seg.angle), seg.length))
            else:
                p0 = (seg.start_uv[0] + su, seg.start_uv[1] + sv)
                p1 = (seg.end_uv[0] + su, seg.end_uv[1] + sv)
                L = seg.length
                self.segments.append(("line", (p0, ((p1[0] - p0[0]) / L, (p1[1] - p0[1]) / L)), L))
        self.start_uv = (su, sv)
        self.length = float(sum(s[2] for s in self.segments))
        runs, current = [], [0]
        for i in range(1, len(self.segments)):
            if _turn_angle(self._tangent(i - 1, end=True), self._tangent(i, end=False)) > CORNER_ANGLE:
                runs.append(current)
                current = []
            current.append(i)
        runs.append(current)
        self.runs = []  # (segment indices, cumulative start lengths, profile)
        self.run_start_s = []
        t = 0.0
        for idx in runs:
            starts, acc = [], 0.0
            for i in idx:
                starts.append(acc)
                acc += self.segments[i][2]
            self.runs.append((idx, starts, RampProfile(acc, speed, accel)))
            self.run_start_s.append(t)
            t += self.runs[-1][2].duration
        self.duration = t

    def _tangent(self, i: int, end: bool) -> tuple[float, float]:
        kind, data, L = self.segments[i]
        if kind == "line":
            return data[1]
        c, r, th0, ang = data
        phi = th0 + ang if end else th0
        sgn = 1.0 if ang > 0.0 else -1.0
        return (-sgn * math.sin(phi), sgn * math.cos(phi))

    def corners(self) -> list[tuple[float, float]]:
        """Plane coordinates of the points where the reference stops (run junctions)."""
        out = []
        for idx, _, _ in self.runs[1:]:
            out.append(self._point(idx[0], 0.0))
        return out

    def _point(self, i: int, s: float) -> tuple[float, float]:
        return self._eval(i, s, 0.0, 0.0)[0]

    def _eval(self, i, s, sd, sdd):
        kind, data, L = self.segments[i]
        if kind == "line":
            (x0, y0), (tx, ty) = data
            return (x0 + tx * s, y0 + ty * s), (tx * sd, ty * sd), (tx * sdd, ty * sdd)
        (cx, cy), r, th0, ang = data
        sgn = 1.0 if ang > 0.0 else -1.0
        phi = th0 + sgn * s / r
        c, sn = math.cos(phi), math.sin(phi)
        tx, ty = -sgn * sn, sgn * c
        k = sd * sd / r
        return (cx + r * c, cy + r * sn), (tx * sd, ty * sd), (tx * sdd - c * k, ty * sdd - sn * k)

    def sample(self, t: float):
        """``((u, v), (du, dv), (ddu, ddv))`` at time ``t`` (s) from the path start."""
        if t <= 0.0:
            j, t_run = 0, 0.0
        else:
            j = max(0, bisect.bisect_right(self.run_start_s, t) - 1)
            t_run = t - self.run_start_s[j]
        idx, starts, prof = self.runs[j]
        s, sd, sdd = prof.sample(t_run)
        k = max(0, bisect.bisect_right(starts, s) - 1)
        return self._eval(idx[k], s - starts[k], sd, sdd)


def _turn_angle(a, b) -> float:
    """Angle (rad, 0..pi) between the 2-D directions ``a`` and ``b``."""
    return abs(math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1]))
