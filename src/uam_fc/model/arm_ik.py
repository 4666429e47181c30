"""Analytic inverse kinematics of the arm: joint angles that put the tool at a point.

Two shoulder (joint 1) branches times two elbow branches, each wrapped into the joint limits;
the solution nearest the seed in joint space wins, after a residual check through the
forward kinematics. Needs joint 2 perpendicular to joint 1 and joint 3 parallel to joint 2,
checked once at construction. A mixin of :class:`uam_fc.model.arm.Arm`: it reads the
constants of :class:`~uam_fc.model.arm_kinematics.ArmKinematics`.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import ConfigError
from ..vectors import floats

__all__ = ["ArmInverseKinematics", "Unreachable"]

_TWO_PI = 2.0 * math.pi


class Unreachable(ValueError):
    """The requested tool position is outside the workspace or the joint limits."""


def _first(item):
    """Sort key of the IK candidates: their squared distance to the seed."""
    return item[0]


def _wrap(q: float, q_seed: float, lo_tol: float, hi_tol: float, lo: float, hi: float) -> float | None:
    """The representative of ``q`` (mod 2 pi) within ``[lo, hi]`` (accepting ``tol`` outside:
    ``lo_tol = lo - tol``, ``hi_tol = hi + tol``) nearest ``q_seed``, clamped into the
    limits; ``None`` if there is none."""
    k_lo = math.ceil((lo_tol - q) / _TWO_PI)
    k_hi = math.floor((hi_tol - q) / _TWO_PI)
    if k_lo == k_hi:  # the usual case: a joint range narrower than a turn
        v = q + k_lo * _TWO_PI
        v = lo if lo > v else v
        return hi if hi < v else v
    if k_lo > k_hi:
        return None
    best = None
    for k in range(k_lo, k_hi + 1):
        cand = min(max(q + k * _TWO_PI, lo), hi)
        if best is None or abs(cand - q_seed) < abs(best - q_seed):
            best = cand
    return best


class ArmInverseKinematics:
    """The analytic IK (see the module docstring), on the constants of ``ArmKinematics``."""

    def _init_ik(self) -> None:
        """The IK's constants; ``ConfigError`` if the arm's structure does not allow it."""
        # (lo - tol, hi + tol, lo, hi) per joint for _wrap (tol = 1e-9 rad)
        self._wrap_consts = tuple((lo - 1e-9, hi + 1e-9, lo, hi) for lo, hi in zip(self._q_lo, self._q_hi))
        self._check_ik_structure()
        self._ik_consts = self._ik_constants()

    def _ik_constants(self) -> tuple:
        """Constants of :meth:`_ik` that depend only on the arm, computed once at construction."""
        ca1, sa1 = self._calpha[1], self._salpha[1]
        tx, ty, tz = self._tool
        lateral = self._d[1] + self._d[2] + tz
        # In frame 1, z2 = (0, -sa1, ca1) = (0, -sa1, 0): p1 . z2 = lateral -> p1_y = -lateral * sa1.
        c_lat = -lateral * sa1
        scale = max(1e-3, abs(self._a[2]) + math.hypot(tx, ty))
        a2 = self._a[2]
        l3 = math.hypot(tx, ty)
        return (
            ca1,
            sa1,
            c_lat,
            scale,
            a2,
            l3,
            a2 * a2,
            l3 * l3,
            2.0 * a2 * l3,
            math.atan2(ty, tx),
            1e-6 * scale + 1e-9,
        )

    def _check_ik_structure(self) -> None:
        """The analytic IK needs joint 2 perpendicular to joint 1 and joint 3 parallel to joint 2."""
        j = self.params.joints
        if abs(abs(self._salpha[1]) - 1.0) > 1e-9:
            raise ConfigError(f"arm.joints[1].alpha: analytic IK needs +-pi/2, got {j[1].alpha}")
        if abs(self._salpha[2]) > 1e-9 or self._calpha[2] < 0.0:
            raise ConfigError(f"arm.joints[2].alpha: analytic IK needs 0 (joints 2, 3 parallel), got {j[2].alpha}")
        a2 = self._a[2]
        l3 = math.hypot(self._tool[0], self._tool[1])
        if a2 <= 0.0 or l3 <= 0.0:
            raise ConfigError(
                "arm: analytic IK needs a non-zero link 2 (joints[2].a) and tool offset in x-y of frame 3"
            )

    def inverse_kinematics(self, p_frd, q_seed=None) -> np.ndarray:
        """Joint angles (3,) that put the tool at ``p_frd`` (FRD, relative to the vehicle CoM).

        Analytic: two shoulder (joint 1) branches times two elbow branches. Returns the
        solution within the joint limits nearest ``q_seed`` (default: zeros) in joint space.
        On the joint-1 axis joint 1 is free and keeps its seed value.
        Raises :class:`Unreachable` outside the workspace or the joint limits.
        """
        p = np.asarray(p_frd, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise Unreachable(f"tool target must be 3 finite numbers, got {p_frd!r}")
        seed = (0.0, 0.0, 0.0) if q_seed is None else floats(np.asarray(q_seed, dtype=float))
        return np.array(self._ik(p.tolist(), seed))

    def inverse_kinematics_tuple(self, p_frd, q_seed=None) -> tuple:
        """:meth:`inverse_kinematics` on (and returning) three Python floats: the hot-path
        form, same solution and the same :class:`Unreachable` cases."""
        try:
            p = floats(p_frd)
            ok = len(p) == 3 and math.isfinite(p[0]) and math.isfinite(p[1]) and math.isfinite(p[2])
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise Unreachable(f"tool target must be 3 finite numbers, got {p_frd!r}")
        seed = (0.0, 0.0, 0.0) if q_seed is None else floats(q_seed)
        return self._ik(p, seed)

    def _ik(self, p: list, seed) -> tuple:
        """The analytic IK on floats: ``p`` 3 finite floats (FRD), ``seed`` 3 floats."""
        # Into frame 0, then undo the fixed part of joint 1's transform: Rx(alpha0) Tx(a0).
        R, m = self._R_b0, self._r_m
        ux, uy, uz = p[0] - m[0], p[1] - m[1], p[2] - m[2]
        ca0, sa0 = self._calpha[0], self._salpha[0]
        x = (R[0] * ux + R[3] * uy + R[6] * uz) - self._a[0]
        y = R[1] * ux + R[4] * uy + R[7] * uz
        z = R[2] * ux + R[5] * uy + R[8] * uz
        y, z = ca0 * y + sa0 * z, -sa0 * y + ca0 * z
        z -= self._d[0]
        # Lateral offset c_lat of the planar (joints 2-3) chain and the other constants: _ik_consts.
        ca1, sa1, c_lat, scale, a2, l3, a2_sq, l3_sq, two_a2_l3, delta, tol = self._ik_consts
        r = math.hypot(x, y)
        if r < 1e-9 * scale and abs(c_lat) < 1e-9 * scale:
            theta1_candidates = (seed[0] + self._offset[0],)
        else:
            if r < abs(c_lat) * (1.0 - 1e-12):
                raise Unreachable(f"target {list(p)} is closer to joint 1's axis than the arm's lateral offset")
            phi = math.atan2(y, x)
            s = max(-1.0, min(1.0, c_lat / r)) if r > 0.0 else 0.0
            base = math.asin(s)
            # -sin(t) x + cos(t) y = r sin(phi - t) = c_lat
            theta1_candidates = (phi - base, phi - (math.pi - base))
        a1 = self._a[1]
        off0, off1, off2 = self._offset
        s0, s1, s2 = seed
        w0, w1, w2 = self._wrap_consts
        solutions = []
        for t1 in theta1_candidates:
            q1 = _wrap(t1 - off0, s0, *w0)
            c1, s1_ = math.cos(t1), math.sin(t1)
            # Point in frame 1 (joint-1 rotation undone), then into the frame after
            # Rx(alpha1) Tx(a1): the plane of joints 2 and 3.
            X = (c1 * x + s1_ * y) - a1
            Y = ca1 * (-s1_ * x + c1 * y) + sa1 * z
            D = X * X + Y * Y
            c3 = (D - a2_sq - l3_sq) / two_a2_l3
            if c3 > 1.0 + 1e-9 or c3 < -1.0 - 1e-9:
                continue
            c3 = max(-1.0, min(1.0, c3))
            if q1 is None:
                continue
            phi2 = math.atan2(Y, X)
            for sign in (1.0, -1.0):
                t3p = sign * math.acos(c3)
                t2 = phi2 - math.atan2(l3 * math.sin(t3p), a2 + l3 * math.cos(t3p))
                q2 = _wrap(t2 - off1, s1, *w1)
                if q2 is not None:
                    q3 = _wrap((t3p - delta) - off2, s2, *w2)
                    if q3 is not None:
                        d0, d1, d2 = q1 - s0, q2 - s1, q3 - s2
                        solutions.append((d0 * d0 + d1 * d1 + d2 * d2, (q1, q2, q3)))
                if c3 in (1.0, -1.0):
                    break  # both elbow signs coincide
        if not solutions:
            raise Unreachable(f"target {list(p)} (FRD) is outside the workspace or the joint limits")
        # Nearest the seed first; the residual check (the wrap may clamp a value marginally)
        # runs on candidates in that order, so usually only once.
        if len(solutions) > 1:
            solutions.sort(key=_first)
        for _, sol in solutions:
            Ms, os = self._chain(sol)
            px, py, pz = self._tool_point(Ms[2], os[2])
            if math.sqrt((px - p[0]) ** 2 + (py - p[1]) ** 2 + (pz - p[2]) ** 2) <= tol:
                return sol
        raise Unreachable(f"target {list(p)} (FRD) is outside the joint limits")
