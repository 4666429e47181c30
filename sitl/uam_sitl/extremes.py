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
below :data:`EXACT_M`; above it a row may carry a lower bound (the last exact value less how
far the geoms can have moved since, see :class:`StepExtremes`), which keeps the common case -
far from everything - at a few float operations per step.

Pure: no I/O, no clock. The arm's points come from a callable of the engine's (its own
kinematics, which MuJoCo has usually just computed for the contact).
"""

from __future__ import annotations

import math

from .mjcf import FRAME_HALF_M, LINK_RADIUS_M, ROTOR_HUB_RADIUS_M
from .world import ramp_schedule

__all__ = ["StepExtremes", "GEOMS", "EXACT_M", "EXTREME_COLUMNS"]

EXACT_M = 0.05  # m: clearances below this are exact on every step
GEOMS = ("rotor1", "rotor2", "rotor3", "rotor4", "frame", "link1", "link2", "link3", "tool")
_NO_GEOM = -1
_INF = math.inf
#: How each column combines over several rows (a log joined at a lower rate, a merge that
#: skips rows): the merge keeps the extreme of the rows it folds into one.
EXTREME_COLUMNS = {
    "force_peak_n": "max",
    "force_peak_t": "argmax:force_peak_n",
    "force_sum_n": "sum",
    "physics_steps": "sum",
    "ground_clearance_m": "min",
    "ground_clearance_geom": "argmin:ground_clearance_m",
    "surface_clearance_m": "min",
    "surface_clearance_geom": "argmin:surface_clearance_m",
    "forearm_clearance_m": "min",
    "non_finite_step": "any",
}


class StepExtremes:
    """Extremes since the last :meth:`take`, fed by :meth:`observe` once per physics step.

    ``vp``: the vehicle the plant flies (rotor hubs); ``world``: its ground and contact planes;
    ``arm_reach_m``: a bound on the distance from the vehicle CoM of the arm's points (frame
    origins and tool); ``arm_points``: ``(x, R) -> (o1, o2, o3, tool)``, NED positions relative
    to the CoM at the state ``x``; ``dt``: the physics step (s).

    The geoms go in groups that move together: the vehicle's (rotor hubs, frame), links 1-2,
    link 3's elbow end, and for the ground the whole arm with the tool. Each group's clearance
    to each surface is computed exactly at a step, then carried forward as a lower bound that
    shrinks by how far the group can have moved since (its points' speed bound, from the
    CoM's velocity, the body rates and the joint rates of each step, times the step, with a
    margin); while that bound stays above :data:`EXACT_M` the group is not recomputed.
    """

    def __init__(self, vp, world, arm_reach_m: float, arm_points, dt: float):
        self._arm_points = arm_points
        self._dt = float(dt)
        self._rotors = tuple(tuple(float(v) for v in r.position_frd) for r in vp.rotors)
        fixed = max(math.sqrt(sum(v * v for v in r)) for r in self._rotors) + ROTOR_HUB_RADIUS_M
        self._bound_fixed = max(fixed, math.sqrt(sum(h * h for h in FRAME_HALF_M)))
        self._bound_arm = arm_reach_m + LINK_RADIUS_M
        # surfaces: (normal, -n . point, patch or None, thickness, offset schedule); the ground first
        surfaces = []
        g = world.ground
        self._has_ground = g is not None
        if g is not None:
            surfaces.append(((0.0, 0.0, -1.0), float(g.z_ned), None, _INF, ()))
        for p in world.contact_planes:
            n = tuple(float(v) for v in p.normal_ned)
            p0 = tuple(float(v) for v in p.point_ned)
            patch = (
                None
                if p.size is None
                else (p0, tuple(p.u_ned.tolist()), tuple(p.v_ned.tolist()), 0.5 * p.size[0], 0.5 * p.size[1])
            )
            sched = p.schedules()[1] if p.changes else ()
            surfaces.append((n, -(p0[0] * n[0] + p0[1] * n[1] + p0[2] * n[2]), patch, float(p.thickness), sched))
        self._surfaces = tuple(surfaces)
        self.reset()

    def reset(self) -> None:
        """A new run: no step seen, every group to be computed afresh."""
        # per surface: [fixed, arm] lower bounds and their drifts (the ground: the whole arm;
        # a plane: links 1-2 and the elbow apart, [fixed, links 1-2, elbow])
        self._lb = [[-_INF] * 3 for _ in self._surfaces]
        self._drift = [[0.0] * 3 for _ in self._surfaces]
        self._offset = [0.0] * len(self._surfaces)
        self._new_interval()

    def _new_interval(self) -> None:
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
        if not self._surfaces:
            return
        # how far a point of each group can move over this step (L1 norms bound the Euclidean)
        v = abs(x[3]) + abs(x[4]) + abs(x[5])
        w = abs(x[10]) + abs(x[11]) + abs(x[12])
        qd = abs(x[16]) + abs(x[17]) + abs(x[18])
        h = 1.5 * self._dt
        move_fixed = (v + w * self._bound_fixed) * h + 1e-7
        move_arm = (v + (w + qd) * self._bound_arm) * h + 1e-7
        fixed = arm = None
        ground = self._has_ground
        for s, (n, c0, patch, thick, sched) in enumerate(self._surfaces):
            lbs, drifts = self._lb[s], self._drift[s]
            move_plane = 0.0
            if sched:
                o = ramp_schedule(0.0, sched, t)[0]
                move_plane, self._offset[s] = abs(o - self._offset[s]), o
                c0 -= o
            is_ground = ground and s == 0
            for g in (0, 1) if is_ground else (0, 1, 2):
                d = drifts[g] + (move_fixed if g == 0 else move_arm) + move_plane
                lb = lbs[g] - d
                if lb >= EXACT_M:
                    drifts[g] = d
                    best, k = lb, _NO_GEOM
                else:
                    if g == 0:
                        if fixed is None:
                            fixed = self._fixed_points(x, R)
                        pts = fixed
                    else:
                        if arm is None:
                            px, py, pz = x[0], x[1], x[2]
                            arm = [((px + a), (py + b), (pz + c)) for a, b, c in self._arm_points(x, R)]
                        pts = arm if is_ground else (arm[0:2] if g == 1 else arm[2:3])
                    free, best, k = _group_clearance(pts, g, R, n, c0, patch, thick)
                    lbs[g], drifts[g] = free, 0.0
                if is_ground:
                    if best < self._g_min:
                        self._g_min, self._g_geom = best, k
                elif g < 2:
                    if best < self._s_min:
                        self._s_min, self._s_geom = best, k
                elif best < self._e_min:
                    self._e_min = best

    def check_finite(self, x: list, fn: float) -> None:
        """Mark the interval if the state ``x`` (the step's end) or ``fn`` is not finite."""
        v = fn + sum(x)
        if v - v != 0.0:  # nan or inf
            self._bad = True

    def _fixed_points(self, x: list, R: tuple) -> list:
        """The rotor hubs (NED) and the frame's centre (the CoM), in :data:`GEOMS` order."""
        px, py, pz = x[0], x[1], x[2]
        return [
            (
                px + R[0] * a + R[1] * b + R[2] * c,
                py + R[3] * a + R[4] * b + R[5] * c,
                pz + R[6] * a + R[7] * b + R[8] * c,
            )
            for a, b, c in self._rotors
        ] + [(px, py, pz)]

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
        self._new_interval()
        return out


# geom index of each group's first point: fixed (rotors, frame), arm (links 1.., tool), elbow
_GROUP_FIRST = (0, GEOMS.index("link1"), GEOMS.index("link3"))
_FRAME = GEOMS.index("frame")


def _group_clearance(pts: list, g: int, R: tuple, n: tuple, c0: float, patch, thick: float) -> tuple:
    """``(free, clearance, geom)`` of a group's points (NED) above the plane ``n . p + c0 = 0``
    (``n`` its unit normal, to the free side): ``free`` ignores the patch and the thickness (a
    lower bound to carry forward), ``clearance`` and ``geom`` (index in :data:`GEOMS`) count a
    point only over the patch (plus its radius) and not deeper than ``thick``."""
    nx, ny, nz = n
    free = best = _INF
    best_k = _NO_GEOM
    k0 = _GROUP_FIRST[g]
    for i, (x, y, z) in enumerate(pts):
        k = k0 + i
        if k == _FRAME:
            hx, hy, hz = FRAME_HALF_M
            rad = (
                hx * abs(R[0] * nx + R[3] * ny + R[6] * nz)
                + hy * abs(R[1] * nx + R[4] * ny + R[7] * nz)
                + hz * abs(R[2] * nx + R[5] * ny + R[8] * nz)
            )  # the box's support along -n
        elif k < _FRAME:
            rad = ROTOR_HUB_RADIUS_M
        else:
            rad = LINK_RADIUS_M
        d = nx * x + ny * y + nz * z + c0 - rad
        if d < free:
            free = d
        if d >= best or d < -thick:
            continue
        if patch is not None:
            p0, u, w, hu, hw = patch
            dx, dy, dz = x - p0[0], y - p0[1], z - p0[2]
            r = rad if k != _FRAME else FRAME_HALF_M[0] + FRAME_HALF_M[1]
            if abs(dx * u[0] + dy * u[1] + dz * u[2]) > hu + r or abs(dx * w[0] + dy * w[1] + dz * w[2]) > hw + r:
                continue
        best, best_k = d, k
    return free, best, best_k
