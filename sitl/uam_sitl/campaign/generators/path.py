"""``path``: a random chain of lines and arcs replacing every ``ee_path`` step's path
(:class:`PathGen`; its rules in its docstring and in ``docs/campaign-generators.md``)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from uam_fc.config import ConfigError
from uam_fc.mission import plane_axes

from .base import Generator, _vec
from .geometry import _TOL
from .params import _Infeasible, _is_num, _Spec

__all__ = ["PathGen", "MIN_SEGMENT_M"]

#: m: the shortest path segment the path generator draws.
MIN_SEGMENT_M = 0.02


def _arc_points(center, r, phi0, angle, n=None):
    if n is None:
        n = max(64, int(math.ceil(abs(angle) * r / 0.001)))
    phi = phi0 + np.linspace(0.0, angle, n + 1)
    return np.column_stack((center[0] + r * np.cos(phi), center[1] + r * np.sin(phi)))


class PathGen(Generator):
    """``path``: a random chain of lines and arcs replacing every ``ee_path`` step's path.

    Parameters (each a value or a distribution; segment parameters are drawn per segment):

    * ``segments`` (integer >= 1, default ``{integers: [2, 4]}``): number of segments.
    * ``arc_fraction`` (0-1, default 0.5): probability that a segment is an arc.
    * ``length`` (m, >= 0.02, default ``{uniform: [0.05, 0.2]}``): a line's length.
    * ``turn_deg`` (-180..180, default ``{uniform: [-150, 150]}``): a line's direction
      relative to the end tangent of the segment before it (a corner; 0 goes straight on).
      The first segment's direction is uniform in 0-360 deg.
    * ``radius`` (m, > 0, default ``{uniform: [0.03, 0.12]}``), ``arc_angle_deg`` (> 0,
      default ``{uniform: [45, 270]}``): an arc's radius and turn; it turns left or right
      (towards +v or -v from its start tangent) with equal probability, and starts tangent to
      the segment before it (no corner).
    * ``margin`` (m, >= 0, default 0.03): the path stays inside the contact plane's ``size``
      minus this on every side: ``|u| <= size_u / 2 - margin``, ``|v| <= size_v / 2 - margin``
      (plane coordinates centred on the plane's point; arcs checked every 1 mm).
    * ``size`` ([lu, lv] m): the region instead of the contact plane's (needed for an infinite
      plane).
    * ``max_length`` (m, > 0, optional): redraw chains longer than this in total.
    * ``speed`` (m/s, > 0), ``force`` (N, >= 0): optional, written to the step.

    Rules: the path's start is uniform in the region; each segment is drawn until it fits
    (30 tries, then the whole draw is made again; :data:`MAX_ATTEMPTS` draws, then
    :class:`ScenarioError`). Every segment is at least :data:`MIN_SEGMENT_M` long (an arc:
    ``radius * angle``). Written as ``start: [u, v]`` and absolute ``line: {to: [u, v]}`` /
    ``arc: {center: [u, v], angle: rad}``. The region is that of the contact plane that
    coincides with the step's plane (same point, normal and u axis; run after ``surface``,
    this is the moved one). The approach gotos are not moved: the step's transfer brings the
    tool from above the old start to above the new one.

    Returns ``n_segments``, ``n_arcs``, ``length_m`` (the whole path), ``start_u``,
    ``start_v`` and ``speed``/``force`` when given; with several ``ee_path`` steps each name
    gets ``[k]`` (k-th ``ee_path`` step).
    """

    name = "path"
    EXTRA = ("size",)
    SPECS = {
        "segments": _Spec("int", default={"integers": [2, 4]}, lo=1),
        "arc_fraction": _Spec(default=0.5, lo=0.0, hi=1.0),
        "length": _Spec(default={"uniform": [0.05, 0.2]}, lo=MIN_SEGMENT_M),
        "turn_deg": _Spec(default={"uniform": [-150.0, 150.0]}, lo=-180.0, hi=180.0),
        "radius": _Spec(default={"uniform": [0.03, 0.12]}, lo=0.0, lo_open=True),
        "arc_angle_deg": _Spec(default={"uniform": [45.0, 270.0]}, lo=0.0, lo_open=True),
        "margin": _Spec(default=0.03, lo=0.0),
        "max_length": _Spec(default=None, lo=0.0, lo_open=True),
        "speed": _Spec(default=None, lo=0.0, lo_open=True),
        "force": _Spec(default=None, lo=0.0),
    }

    def __init__(self, params: Any, source: str, key: str):
        # size is two lengths, not a value or distribution: read here, the rest by _Params
        params = dict(params or {}) if isinstance(params, dict) or params is None else params
        self._size = None
        if isinstance(params, dict) and "size" in params:  # not in SPECS: two lengths, no distribution
            size = params.pop("size")
            if not (
                isinstance(size, list)
                and len(size) == 2
                and all(_is_num(x) and math.isfinite(x) and x > 0 for x in size)
            ):
                raise ConfigError(f"{source}: {key}.size: must be two positive lengths [lu, lv] (m), got {size!r}")
            self._size = (float(size[0]), float(size[1]))
        super().__init__(params, source, key)

    def _draw(self, rng, doc, ctx):
        p = self.p
        steps = self._steps(doc)
        world = self._world(doc)
        ee = [i for i, s in enumerate(steps) if isinstance(s, dict) and s.get("type") == "ee_path"]
        if not ee:
            self.fail("the base mission has no ee_path step")
        out = {}
        for k, i in enumerate(ee):
            step = steps[i]
            half = self._region(step, world, i)
            margin = p.draw("margin", rng)
            hu, hv = half[0] - margin, half[1] - margin
            if not (hu > 0.0 and hv > 0.0):
                self.fail(
                    f"the margin {margin} m leaves no room on the surface of mission.steps[{i}] "
                    f"(half sizes {list(half)} m)",
                    "margin",
                )
            start, segs, n_arcs, total = self._chain(rng, hu, hv)
            step["start"] = [float(start[0]), float(start[1])]
            step["segments"] = segs
            vals = {
                "n_segments": len(segs),
                "n_arcs": n_arcs,
                "length_m": total,
                "start_u": float(start[0]),
                "start_v": float(start[1]),
            }
            for name in ("speed", "force"):
                if p.has(name):
                    step[name] = vals[name] = p.draw(name, rng)
            suffix = "" if len(ee) == 1 else f"[{k}]"
            out.update({f"{n}{suffix}": v for n, v in vals.items()})
        return out

    def _region(self, step, world, i) -> tuple:
        """Half sizes (m) of the region the step's path must stay in."""
        if self._size is not None:
            return 0.5 * self._size[0], 0.5 * self._size[1]
        pl = step.get("plane") or {}
        n, u, _ = plane_axes(pl["normal"], pl.get("u_axis"))
        pt = _vec(pl["point"])
        for cp in world.get("contact_planes") or []:
            if not isinstance(cp, dict) or "point" not in cp or "normal" not in cp:
                continue
            cn, cu, _ = plane_axes(cp["normal"], cp.get("u_axis"))
            if (
                np.allclose(_vec(cp["point"]), pt, rtol=0.0, atol=_TOL)
                and np.allclose(cn, n, rtol=0.0, atol=_TOL)
                and np.allclose(cu, u, rtol=0.0, atol=_TOL)
            ):
                size = cp.get("size")
                if size is None:
                    self.fail(
                        f"the contact plane of mission.steps[{i}] (ee_path) is infinite (no size): give "
                        "size: [lu, lv] for the path's region",
                        "size",
                    )
                return 0.5 * float(size[0]), 0.5 * float(size[1])
        self.fail(
            f"no world.contact_planes entry coincides with the plane of mission.steps[{i}] (ee_path) "
            "(same point, normal and u axis): give size: [lu, lv] for the path's region",
            "size",
        )

    def _chain(self, rng, hu, hv):
        p = self.p

        def inside(pts) -> bool:
            pts = np.atleast_2d(pts)
            return bool(np.all(np.abs(pts[:, 0]) <= hu + 1e-12) and np.all(np.abs(pts[:, 1]) <= hv + 1e-12))

        n_seg = p.draw("segments", rng)
        start = np.array((hu * (2.0 * rng.random() - 1.0), hv * (2.0 * rng.random() - 1.0)))
        pos, heading = start.copy(), 2.0 * math.pi * rng.random()
        segs, n_arcs, total = [], 0, 0.0
        for j in range(n_seg):
            placed = False
            for _ in range(30):
                is_arc = bool(rng.random() < p.draw("arc_fraction", rng))
                if is_arc:
                    r = p.draw("radius", rng)
                    ang = math.radians(p.draw("arc_angle_deg", rng)) * (1.0 if rng.random() < 0.5 else -1.0)
                    if r * abs(ang) < MIN_SEGMENT_M:
                        continue
                    sgn = 1.0 if ang > 0.0 else -1.0
                    # centre to the left (+v side, angle > 0) or right of the start tangent
                    center = pos + r * np.array((-sgn * math.sin(heading), sgn * math.cos(heading)))
                    phi0 = math.atan2(pos[1] - center[1], pos[0] - center[0])
                    pts = _arc_points(center, r, phi0, ang)
                    if not inside(pts):
                        continue
                    end = pts[-1]
                    segs.append({"arc": {"center": [float(center[0]), float(center[1])], "angle": float(ang)}})
                    pos, heading, total, n_arcs = end.copy(), heading + ang, total + r * abs(ang), n_arcs + 1
                else:
                    L = p.draw("length", rng)
                    h = heading + (math.radians(p.draw("turn_deg", rng)) if j > 0 else 0.0)
                    end = pos + L * np.array((math.cos(h), math.sin(h)))
                    if not inside(end):  # the region is convex: the end points decide
                        continue
                    segs.append({"line": {"to": [float(end[0]), float(end[1])]}})
                    pos, heading, total = end, h, total + L
                placed = True
                break
            if not placed:
                raise _Infeasible(
                    f"no path fits the region |u| <= {hu:.3f}, |v| <= {hv:.3f} m: segment {j} did not fit in 30 tries"
                )
        if p.has("max_length") and total > p.draw("max_length", rng):
            raise _Infeasible(f"the path is {total:.3f} m long, over max_length")
        return start, segs, n_arcs, total
