"""What a failure or a peak depends on, tracked on every physics step between two log rows.

A log row is a sample every 10 ms; the truth lives at the plant's 1 kHz. A force spike that
lasts three steps, or a rotor that brushes a wall for a moment, falls between two rows.
:class:`StepExtremes` watches every step and hands each row the extremes of the steps since
the row before (:meth:`StepExtremes.take`):

* ``force_peak_n`` (N): the largest true normal contact force (the environment's, summed
  over planes, as ``contact_force_n``) and ``force_peak_t`` (s) the start time of its step;
  ``force_sum_n`` (N, a sum over steps) and ``physics_steps``: the interval's mean is
  ``force_sum_n / physics_steps``.
* ``ground_clearance_m`` (m): the smallest distance above the ground of any geom of the
  vehicle and the arm - the four rotor hubs (spheres of :data:`ROTOR_HUB_RADIUS_M`), the
  frame (a box of half sizes :data:`FRAME_HALF_M`), the links (capsules of
  :data:`LINK_RADIUS_M` between the frame origins, link 3 ending at the tool point) - and
  ``ground_clearance_geom`` the geom's index in :data:`GEOMS` (-1: none). Negative: inside.
* ``surface_clearance_m`` (m), ``surface_clearance_geom``: the same against every contact
  plane of the world, for the vehicle (rotors, frame) and links 1 and 2. A patch counts only
  over its extent (plus the geom's radius), as the contact model's; a moving plane at its
  offset of that step. ``inf`` without planes.
* ``forearm_clearance_m`` (m): link 3's elbow end against the contact planes. Link 3 carries
  the tool, which is meant to touch (its contact is the force above); whether the rest of
  the forearm lies on the surface depends on the posture the task asks for, so it is kept
  apart from the vehicle's.
* ``non_finite_step``: a non-finite state or contact force on any step of the interval.

Each step is observed at its start state (the state the environment's wrench is computed
from), so every state of the run is seen once. The clearances are exact whenever they are
below :data:`EXACT_M`; above it a row may carry a lower bound (the vehicle's CoM distance
less the radius of a sphere around the CoM that holds every geom), which keeps the common
case - far from everything - at a few float operations per step.

Pure: no I/O, no clock. The arm's points come from a callable of the engine's (its own
kinematics, which MuJoCo has usually just computed for the contact).
"""

from __future__ import annotations

import math

from .mjcf import FRAME_HALF_M, LINK_RADIUS_M, ROTOR_HUB_RADIUS_M

__all__ = ["StepExtremes", "GEOMS", "EXACT_M", "EXTREME_COLUMNS"]

EXACT_M = 0.05  # m: clearances below this are exact on every step
GEOMS = ("rotor1", "rotor2", "rotor3", "rotor4", "frame", "link1", "link2", "link3", "tool")
_NO_GEOM = -1
_ELBOW = GEOMS.index("link3")  # link 3's elbow end: the forearm, apart from the vehicle
_INF = math.inf
#: How each column combines over several rows (a log joined at a lower rate, a merge that
#: skips rows): the merge keeps the extreme of the rows it folds into one.
EXTREME_COLUMNS = {
    "force_peak_n": "max", "force_peak_t": "argmax:force_peak_n", "force_sum_n": "sum", "physics_steps": "sum",
    "ground_clearance_m": "min", "ground_clearance_geom": "argmin:ground_clearance_m",
    "surface_clearance_m": "min", "surface_clearance_geom": "argmin:surface_clearance_m",
    "forearm_clearance_m": "min",
    "non_finite_step": "any",
}


class StepExtremes:
    """Extremes since the last :meth:`take`, fed by :meth:`observe` once per physics step.

    ``vp``: the vehicle the plant flies (rotor hubs); ``world``: its ground and contact planes;
    ``arm_reach_m``: a bound on the distance of the arm's frame origins (``wrist_reach_m``,
    up to link 3's) and of the tool (``arm_reach_m``) from the vehicle CoM; ``arm_points``:
    ``(x, R) -> ((o1, o2, o3, tool) NED positions relative to the CoM)`` at the state ``x``.
    """

    def __init__(self, vp, world, arm_reach_m: float, wrist_reach_m: float, arm_points):
        self._arm_points = arm_points
        self._rotors = tuple(tuple(float(v) for v in r.position_frd) for r in vp.rotors)
        fixed = max(math.sqrt(sum(v * v for v in r)) for r in self._rotors) + ROTOR_HUB_RADIUS_M
        fixed = max(fixed, math.sqrt(sum(h * h for h in FRAME_HALF_M)))
        # radius of a sphere about the CoM holding every geom (ground) / every non-tool geom
        self._bound_all = max(fixed, arm_reach_m + LINK_RADIUS_M) * (1.0 + 1e-9) + 1e-6
        self._bound_wrist = max(fixed, wrist_reach_m + LINK_RADIUS_M) * (1.0 + 1e-9) + 1e-6
        g = world.ground
        self._z0 = None if g is None else float(g.z_ned)
        self._planes = []
        for p in world.contact_planes:
            n = tuple(float(v) for v in p.normal_ned)
            p0 = tuple(float(v) for v in p.point_ned)
            patch = None if p.size is None else (tuple(p.u_ned.tolist()), tuple(p.v_ned.tolist()),
                                                 0.5 * p.size[0], 0.5 * p.size[1])
            sched = p.schedules()[1] if p.changes else ()
            o_max = max([0.0] + [e[2] for e in sched])
            self._planes.append((p0, n, patch, sched, o_max, float(p.thickness)))
        self.reset()

    def reset(self) -> None:
        """A new interval: nothing seen yet."""
        self._f_max, self._f_t, self._f_sum, self._n = 0.0, math.nan, 0.0, 0
        self._g_min, self._g_geom = _INF, _NO_GEOM
        self._s_min, self._s_geom = _INF, _NO_GEOM
        self._e_min = _INF
        self._bad = False

    # -- per step ------------------------------------------------------------------------
    def observe(self, t: float, x: list, R: tuple, fn: float) -> None:
        """One physics step from time ``t`` (s) at state ``x`` (19 floats), ``R`` its
        R_ned_frd (9 floats, row-major), with true normal contact force ``fn`` (N)."""
        self._n += 1
        self._f_sum += fn
        if fn > self._f_max:
            self._f_max, self._f_t = fn, t
        pts = None
        z0 = self._z0
        if z0 is not None:
            lb = z0 - x[2] - self._bound_all
            if lb < self._g_min:
                if lb < EXACT_M:
                    pts = self._points(x, R)
                    c, k = _min_clearance(pts, 0.0, 0.0, -1.0, z0, None, _INF, len(GEOMS))
                    if c < self._g_min:
                        self._g_min, self._g_geom = c, k
                else:
                    self._g_min, self._g_geom = lb, _NO_GEOM
        for p0, n, patch, sched, o_max, thick in self._planes:
            # signed distance of the CoM above the plane (along its normal), at its farthest offset
            d_com = (x[0] - p0[0]) * n[0] + (x[1] - p0[1]) * n[1] + (x[2] - p0[2]) * n[2]
            lb = d_com - o_max - self._bound_wrist
            if lb >= self._s_min and lb >= self._e_min:
                continue
            if patch is not None:
                u, w, hu, hw = patch
                dx, dy, dz = x[0] - p0[0], x[1] - p0[1], x[2] - p0[2]
                reach = self._bound_wrist
                if (abs(dx * u[0] + dy * u[1] + dz * u[2]) > hu + reach
                        or abs(dx * w[0] + dy * w[1] + dz * w[2]) > hw + reach):
                    continue  # no geom can be over the patch
            if lb >= EXACT_M:
                if lb < self._s_min:
                    self._s_min, self._s_geom = lb, _NO_GEOM
                self._e_min = min(self._e_min, lb)
                continue
            if pts is None:
                pts = self._points(x, R)
            o = _offset_at(sched, t) if sched else 0.0
            c0 = -(p0[0] * n[0] + p0[1] * n[1] + p0[2] * n[2]) - o
            c, k = _min_clearance(pts, n[0], n[1], n[2], c0, (p0, patch), thick, _ELBOW)
            if c < self._s_min:
                self._s_min, self._s_geom = c, k
            c = _min_clearance(pts[_ELBOW:_ELBOW + 1], n[0], n[1], n[2], c0, (p0, patch), thick, 1)[0]
            if c < self._e_min:
                self._e_min = c

    def check_finite(self, x: list, fn: float) -> None:
        """Mark the interval if the state ``x`` (the step's end) or ``fn`` is not finite."""
        v = fn + sum(x)
        if v - v != 0.0:  # nan or inf
            self._bad = True

    def _points(self, x: list, R: tuple) -> list:
        """Every geom as ``(NED point, radius)``, plus the frame box, in :data:`GEOMS` order."""
        px, py, pz = x[0], x[1], x[2]
        out = []
        r = ROTOR_HUB_RADIUS_M
        for a, b, c in self._rotors:
            out.append(((px + R[0] * a + R[1] * b + R[2] * c, py + R[3] * a + R[4] * b + R[5] * c,
                         pz + R[6] * a + R[7] * b + R[8] * c), r))
        out.append(((px, py, pz), R))  # the frame: its support is computed from R
        for q in self._arm_points(x, R):
            out.append(((px + q[0], py + q[1], pz + q[2]), LINK_RADIUS_M))
        return out

    # -- per row -------------------------------------------------------------------------
    def take(self) -> dict:
        """The extremes since the last call (module docstring), then a new interval."""
        out = {
            "force_peak_n": self._f_max,
            "force_peak_t": self._f_t,
            "force_sum_n": self._f_sum,
            "physics_steps": self._n,
            "ground_clearance_m": self._g_min,
            "ground_clearance_geom": self._g_geom,
            "surface_clearance_m": self._s_min,
            "surface_clearance_geom": self._s_geom,
            "forearm_clearance_m": self._e_min,
            "non_finite_step": self._bad,
        }
        self.reset()
        return out


def _offset_at(sched: tuple, t: float) -> float:
    from .world import ramp_schedule

    return ramp_schedule(0.0, sched, t)[0]


def _min_clearance(pts: list, nx: float, ny: float, nz: float, c0: float, patch, thick: float, count: int) -> tuple:
    """``(clearance m, geom index)`` of the first ``count`` geoms of ``pts`` above the plane
    ``n . p + c0 = 0`` (``n`` its unit normal, pointing to the free side). ``patch``: None or
    ``(point, (u, v, half_u, half_v))``: a geom counts only where it is over the patch; a geom
    deeper than ``thick`` (m) is beyond the surface's far side, as for the contact model."""
    best, best_k = _INF, _NO_GEOM
    for k in range(count):
        (x, y, z), r = pts[k]
        if patch is not None and patch[1] is not None:
            p0, (u, w, hu, hw) = patch
            dx, dy, dz = x - p0[0], y - p0[1], z - p0[2]
            rad = r if type(r) is float else FRAME_HALF_M[0] + FRAME_HALF_M[1]
            if abs(dx * u[0] + dy * u[1] + dz * u[2]) > hu + rad or abs(dx * w[0] + dy * w[1] + dz * w[2]) > hw + rad:
                continue
        d = nx * x + ny * y + nz * z + c0
        if type(r) is float:
            d -= r
        else:  # the frame box: its support along -n, with n in FRD = R^T n
            R = r
            hx, hy, hz = FRAME_HALF_M
            d -= (hx * abs(R[0] * nx + R[3] * ny + R[6] * nz) + hy * abs(R[1] * nx + R[4] * ny + R[7] * nz)
                  + hz * abs(R[2] * nx + R[5] * ny + R[8] * nz))
        if d < best and d >= -thick:
            best, best_k = d, k
    return best, best_k
