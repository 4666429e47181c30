"""The 3-DOF serial arm under the vehicle: kinematics, inverse kinematics, Eqs. 3-4.

Frames follow Craig's modified DH convention (the thesis' Eqs. 3-4): frame i relative to
frame i-1 is ``Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)`` with
``theta_i = q_i + theta_offset_i``. Frame 0 is fixed to the vehicle body at the mount
(``mount_position`` in FRD relative to the vehicle CoM, orientation ``mount_rpy``).
The tool point is ``tool`` in frame 3.

All public results are in the body frame FRD, relative to the vehicle CoM, SI units.

The hot paths (``inverse_dynamics``, ``forward_kinematics``) are written with plain
Python floats: on this project's target machines a numpy call on a 3-vector costs more
than the arithmetic it does (docs/conventions.md, the hot-path rule).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import ArmParams, ConfigError
from ..vectors import floats as _floats

__all__ = ["Arm", "ArmWrench", "Unreachable"]

_TWO_PI = 2.0 * math.pi


class Unreachable(ValueError):
    """The requested tool position is outside the workspace or the joint limits."""


@dataclass(frozen=True, slots=True)
class ArmWrench:
    """Result of :meth:`Arm.inverse_dynamics`.

    ``tau`` (3,) joint torques, N m. ``force_frd`` (3,) N and ``torque_frd`` (3,) N m: the
    wrench the arm exerts on the vehicle, torque about the vehicle CoM, body frame.
    """

    tau: np.ndarray
    force_frd: np.ndarray
    torque_frd: np.ndarray


def _mat9(m) -> tuple:
    return tuple(float(v) for v in np.asarray(m, dtype=float).reshape(9))


def _first(item):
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


def _vec3(x) -> tuple:
    """Three Python floats from a (3,) array or a 3-sequence (the dynamics' inputs)."""
    if isinstance(x, np.ndarray):
        a, b, c = x.tolist()
        return a, b, c
    a, b, c = x
    return float(a), float(b), float(c)


def _matmul9(M, R) -> tuple:
    """Product of two row-major 3x3 matrices given as 9-tuples."""
    return (
        M[0] * R[0] + M[1] * R[3] + M[2] * R[6],
        M[0] * R[1] + M[1] * R[4] + M[2] * R[7],
        M[0] * R[2] + M[1] * R[5] + M[2] * R[8],
        M[3] * R[0] + M[4] * R[3] + M[5] * R[6],
        M[3] * R[1] + M[4] * R[4] + M[5] * R[7],
        M[3] * R[2] + M[4] * R[5] + M[5] * R[8],
        M[6] * R[0] + M[7] * R[3] + M[8] * R[6],
        M[6] * R[1] + M[7] * R[4] + M[8] * R[7],
        M[6] * R[2] + M[7] * R[5] + M[8] * R[8],
    )


class Arm:
    """Kinematic and dynamic model of the arm (built once, then reused; no state but a
    one-entry memo of the kinematic chain, invisible in the results)."""

    def __init__(self, params: ArmParams):
        self.params = params
        if len(params.joints) != 3 or len(params.links) != 3:
            raise ConfigError("arm: the model handles exactly 3 joints and 3 links")
        self._calpha = tuple(math.cos(j.alpha) for j in params.joints)
        self._salpha = tuple(math.sin(j.alpha) for j in params.joints)
        self._a = tuple(float(j.a) for j in params.joints)
        self._d = tuple(float(j.d) for j in params.joints)
        self._offset = tuple(float(j.theta_offset) for j in params.joints)
        self.q_min = np.array([j.limits[0] for j in params.joints])
        self.q_max = np.array([j.limits[1] for j in params.joints])
        self._q_lo = tuple(float(j.limits[0]) for j in params.joints)
        self._q_hi = tuple(float(j.limits[1]) for j in params.joints)
        # (lo - tol, hi + tol, lo, hi) per joint for _wrap (tol = 1e-9 rad)
        self._wrap_consts = tuple((lo - 1e-9, hi + 1e-9, lo, hi) for lo, hi in zip(self._q_lo, self._q_hi))
        # P_i^{i-1}: origin of frame i in frame i-1 (independent of theta_i).
        self._P = tuple(
            (self._a[i], -self._salpha[i] * self._d[i], self._calpha[i] * self._d[i]) for i in range(3)
        )
        self._m = tuple(float(lk.mass) for lk in params.links)
        self._c = tuple(tuple(float(v) for v in lk.com) for lk in params.links)
        self._I = tuple(_mat9(lk.inertia) for lk in params.links)
        self._tool = tuple(float(v) for v in params.tool)
        self._R_b0 = _mat9(params.R_frd_0)
        self._r_m = tuple(float(v) for v in params.mount_position)
        self.R_frd_0 = np.asarray(params.R_frd_0, dtype=float)
        self.mount_position = np.asarray(params.mount_position, dtype=float)
        # Constants of the dynamics per link (joint index i = 0..2), unpacked once per link
        # in the RNEA loops. The flags let the loops skip exact zeros (P_i = 0, CoM at the
        # frame origin, diagonal inertia): the result is the same, bit for bit.
        link_consts, dyn, dyn_back = [], [], []
        for i in range(3):
            ca, sa, off, m = self._calpha[i], self._salpha[i], self._offset[i], self._m[i]
            P, C, I = self._P[i], self._c[i], self._I[i]
            has_P, has_C = any(P), any(C)
            diagonal = not any(I[k] for k in (1, 2, 3, 5, 6, 7))
            link_consts.append((ca, sa, off, *P, m, *C, *I))
            dyn.append((i, ca, sa, off, has_P, *P, m, has_C, *C, diagonal, *I))
            dyn_back.append((i, ca, sa, has_P, *P, has_C, *C))
        self._link_consts = tuple(link_consts)  # (ca, sa, offset, P, m, C, I): the coupled model's
        self._dyn = tuple(dyn)
        self._dyn_back = tuple(reversed(dyn_back))
        # Joint 1's fixed placement seen from the vehicle CoM: A_1 = R_frd_0 Rx(alpha_0)
        # and frame 1's origin o_1 = r_m + R_frd_0 P_1 (FRD).
        ca0, sa0 = self._calpha[0], self._salpha[0]
        self._A1 = _matmul9(self._R_b0, (1.0, 0.0, 0.0, 0.0, ca0, -sa0, 0.0, sa0, ca0))
        Rb, P1 = self._R_b0, self._P[0]
        self._o1 = tuple(
            self._r_m[k] + Rb[3 * k] * P1[0] + Rb[3 * k + 1] * P1[1] + Rb[3 * k + 2] * P1[2] for k in range(3)
        )
        # Frame 0 aligned with FRD and alpha_0 = 0 (the usual mount): A_1 is skipped.
        self._A1_is_identity = self._A1 == (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
        self._chain_memo: tuple = (None, None)
        self._check_ik_structure()
        self._ik_consts = self._ik_constants()

    # ------------------------------------------------------------------------------
    # Kinematics
    # ------------------------------------------------------------------------------
    def _chain(self, q) -> tuple[list[tuple], list[tuple]]:
        """``R_frd_i`` (row-major 9-tuples) and origins ``o_frd_i`` (3-tuples) of frames 1..3.

        Written out (no helper calls): it runs several times per arm-loop tick. Each step is
        ``o_i = o_{i-1} + R_frd_{i-1} P_i`` and ``R_frd_i = R_frd_{i-1} Rx(alpha_{i-1}) Rz(theta_i)``
        (the full 3x3 product, the same arithmetic as :func:`_matmul9`).
        """
        memo = self._chain_memo
        if q is memo[0] and type(q) is tuple:
            return memo[1]  # the same (immutable) joint angles as the last call
        key = q
        q = _floats(q)
        m0, m1, m2, m3, m4, m5, m6, m7, m8 = self._R_b0
        ox, oy, oz = self._r_m
        Ms, os = [], []
        cos, sin = math.cos, math.sin
        for i in range(3):
            Px, Py, Pz = self._P[i]
            ox += m0 * Px + m1 * Py + m2 * Pz
            oy += m3 * Px + m4 * Py + m5 * Pz
            oz += m6 * Px + m7 * Py + m8 * Pz
            ca, sa = self._calpha[i], self._salpha[i]
            th = q[i] + self._offset[i]
            ct, st = cos(th), sin(th)
            # R_{i}^{i-1} = (ct, -st, 0, ca st, ca ct, -sa, sa st, sa ct, ca), row-major
            r0, r1, r2, r3, r4, r5, r6, r7, r8 = ct, -st, 0.0, ca * st, ca * ct, -sa, sa * st, sa * ct, ca
            m0, m1, m2, m3, m4, m5, m6, m7, m8 = (
                m0 * r0 + m1 * r3 + m2 * r6,
                m0 * r1 + m1 * r4 + m2 * r7,
                m0 * r2 + m1 * r5 + m2 * r8,
                m3 * r0 + m4 * r3 + m5 * r6,
                m3 * r1 + m4 * r4 + m5 * r7,
                m3 * r2 + m4 * r5 + m5 * r8,
                m6 * r0 + m7 * r3 + m8 * r6,
                m6 * r1 + m7 * r4 + m8 * r7,
                m6 * r2 + m7 * r5 + m8 * r8,
            )
            Ms.append((m0, m1, m2, m3, m4, m5, m6, m7, m8))
            os.append((ox, oy, oz))
        if type(key) is tuple:
            # Memo of one entry: the IK's residual check and the Jacobian at its solution
            # evaluate the chain at the same tuple. Callers only read the result.
            self._chain_memo = (key, (Ms, os))
        return Ms, os

    def frames(self, q) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Rotations ``R_frd_i`` (3x3) and origins ``o_frd_i`` (relative to the vehicle CoM) of frames 1..3."""
        Ms, os = self._chain(q)
        return [np.array(M).reshape(3, 3) for M in Ms], [np.array(o) for o in os]

    def _tool_point(self, M, o) -> tuple:
        tx, ty, tz = self._tool
        return (
            o[0] + M[0] * tx + M[1] * ty + M[2] * tz,
            o[1] + M[3] * tx + M[4] * ty + M[5] * tz,
            o[2] + M[6] * tx + M[7] * ty + M[8] * tz,
        )

    @property
    def reach_bound(self) -> float:
        """An upper bound (m) on the tool point's distance from the vehicle CoM over all joint
        angles: the lengths of the mount offset, the link offsets P_i and the tool offset
        (the rotations between them keep lengths)."""
        offsets = (self._r_m, *self._P, self._tool)
        return sum(math.sqrt(sum(v * v for v in o)) for o in offsets)

    def forward_kinematics(self, q) -> np.ndarray:
        """Tool point (3,) in FRD relative to the vehicle CoM, m, for joint angles ``q`` (rad)."""
        return np.array(self.forward_kinematics_tuple(q))

    def skeleton_tuple(self, q) -> tuple:
        """Origins of frames 1..3 and the tool point (four 3-tuples, FRD from the vehicle CoM, m)."""
        Ms, os = self._chain(q)
        return (*os, self._tool_point(Ms[2], os[2]))

    def forward_kinematics_tuple(self, q) -> tuple:
        """:meth:`forward_kinematics` as three Python floats (the hot-path form)."""
        Ms, os = self._chain(q)
        return self._tool_point(Ms[2], os[2])

    def jacobian(self, q) -> np.ndarray:
        """Jacobian (3, 3) of the tool point in FRD with respect to ``q``: ``d p_frd / d q``."""
        return np.array(self.jacobian_tuple(q)).reshape(3, 3)

    def jacobian_tuple(self, q) -> tuple:
        """:meth:`jacobian` as a row-major 9-tuple of Python floats (the hot-path form)."""
        Ms, os = self._chain(q)
        px, py, pz = self._tool_point(Ms[2], os[2])
        cols = []
        for M, o in zip(Ms, os):
            z0, z1, z2 = M[2], M[5], M[8]
            r0, r1, r2 = px - o[0], py - o[1], pz - o[2]
            cols.append((z1 * r2 - z2 * r1, z2 * r0 - z0 * r2, z0 * r1 - z1 * r0))
        (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = cols
        return (a0, b0, c0, a1, b1, c1, a2, b2, c2)

    def link_com_frd(self, q) -> list[np.ndarray]:
        """CoM of each link (FRD, relative to the vehicle CoM), m."""
        Rs, os = self.frames(q)
        return [os[i] + Rs[i] @ np.array(self._c[i]) for i in range(3)]

    # ------------------------------------------------------------------------------
    # Inverse kinematics (analytic)
    # ------------------------------------------------------------------------------
    def _ik_constants(self) -> tuple:
        """Constants of :meth:`_ik`, computed once (with the arithmetic the IK itself uses)."""
        ca1, sa1 = self._calpha[1], self._salpha[1]
        tx, ty, tz = self._tool
        lateral = self._d[1] + self._d[2] + tz
        # In frame 1, z2 = (0, -sa1, ca1) = (0, -sa1, 0): p1 . z2 = lateral -> p1_y = -lateral * sa1.
        c_lat = -lateral * sa1
        scale = max(1e-3, abs(self._a[2]) + math.hypot(tx, ty))
        a2 = self._a[2]
        l3 = math.hypot(tx, ty)
        return (ca1, sa1, c_lat, scale, a2, l3, a2 * a2, l3 * l3, 2.0 * a2 * l3, math.atan2(ty, tx), 1e-6 * scale + 1e-9)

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
            raise ConfigError("arm: analytic IK needs a non-zero link 2 (joints[2].a) and tool offset in x-y of frame 3")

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
        seed = (0.0, 0.0, 0.0) if q_seed is None else _floats(np.asarray(q_seed, dtype=float))
        return np.array(self._ik(p.tolist(), seed))

    def inverse_kinematics_tuple(self, p_frd, q_seed=None) -> tuple:
        """:meth:`inverse_kinematics` on (and returning) three Python floats: the hot-path
        form, same solution and the same :class:`Unreachable` cases."""
        try:
            p = _floats(p_frd)
            ok = len(p) == 3 and math.isfinite(p[0]) and math.isfinite(p[1]) and math.isfinite(p[2])
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise Unreachable(f"tool target must be 3 finite numbers, got {p_frd!r}")
        seed = (0.0, 0.0, 0.0) if q_seed is None else _floats(q_seed)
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

    # ------------------------------------------------------------------------------
    # Dynamics: recursive Newton-Euler with a moving base (Eqs. 3-4)
    # ------------------------------------------------------------------------------
    def inverse_dynamics(
        self,
        q,
        qdot,
        qddot,
        omega_frd,
        omegadot_frd,
        specific_force_frd,
        f_tip_frd=None,
        torque_tip_frd=None,
    ) -> ArmWrench:
        """Joint torques and the wrench on the vehicle for a given arm and base motion.

        Eqs. 3-4 of the thesis (Craig's RNEA), with frame 0 carrying the vehicle's motion:
        ``omega_frd``, ``omegadot_frd`` (rad/s, rad/s^2) are the vehicle's body rates and
        their derivative; ``specific_force_frd`` (m/s^2) is the vehicle CoM's inertial
        acceleration minus gravity, in FRD (``(0, 0, -9.81)`` hovering level).
        ``f_tip_frd`` (N) and ``torque_tip_frd`` (N m) are the wrench the environment applies to
        the arm at the tool point, in FRD.

        Deviation from the printed Eq. 3: the origin acceleration is rotated as a whole,
        ``V_dot_{i+1} = R (omega_dot_i x P + omega_i x (omega_i x P) + V_dot_i)`` (Craig 6.47).

        The three result arrays are views of one (9,) array (one allocation per call).
        """
        out = np.array(
            self.inverse_dynamics_tuple(
                q, qdot, qddot, omega_frd, omegadot_frd, specific_force_frd, f_tip_frd, torque_tip_frd
            )
        )
        return ArmWrench(out[0:3], out[3:6], out[6:9])

    def _rnea(self, q, qdot, qddot, omega_frd, omegadot_frd, specific_force_frd, f_tip_frd, torque_tip_frd):
        """RNEA on plain floats; returns ``(tau, force_frd, torque_frd)`` as 3-tuples."""
        r = self.inverse_dynamics_tuple(
            q, qdot, qddot, omega_frd, omegadot_frd, specific_force_frd, f_tip_frd, torque_tip_frd
        )
        return r[0:3], r[3:6], r[6:9]

    def inverse_dynamics_tuple(
        self,
        q,
        qdot,
        qddot,
        omega_frd,
        omegadot_frd,
        specific_force_frd,
        f_tip_frd=None,
        torque_tip_frd=None,
    ) -> tuple:
        """:meth:`inverse_dynamics` as 9 Python floats ``(tau(3), force_frd(3), torque_frd(3))``.

        The allocation-free fast path (the coupled model calls it every derivative). Same
        recursion as Eqs. 3-4, arranged for fewer operations: joint i's rotation
        ``R_i^{i-1} = Rx(alpha_{i-1}) Rz(theta_i)`` is applied as its two factors, and the
        fixed transform from the vehicle CoM to joint 1 (mount, ``Rx(alpha_0)``, ``P_1``) is
        applied once, as ``A_1 = R_frd_0 Rx(alpha_0)`` at ``o_1`` (frame 1's origin, FRD).
        Terms that are exactly zero for the configured arm (``A_1 = I``, ``P_i = 0``, a CoM at
        the frame origin, off-diagonal inertia) are skipped, which leaves the result unchanged.
        """
        wx, wy, wz = _vec3(omega_frd)
        ex, ey, ez = _vec3(omegadot_frd)
        sx, sy, sz = _vec3(specific_force_frd)
        A0, A1, A2, A3, A4, A5, A6, A7, A8 = self._A1
        ox, oy, oz = self._o1
        # Acceleration (minus gravity) of frame 1's origin, FRD:
        # s + omegadot x o_1 + omega x (omega x o_1).
        cx = wy * oz - wz * oy
        cy = wz * ox - wx * oz
        cz = wx * oy - wy * ox
        ux = sx + (ey * oz - ez * oy) + (wy * cz - wz * cy)
        uy = sy + (ez * ox - ex * oz) + (wz * cx - wx * cz)
        uz = sz + (ex * oy - ey * ox) + (wx * cy - wy * cx)
        # Through A_1^T: joint 1's frame before its rotation Rz(theta_1).
        if self._A1_is_identity:
            v0, v1, v2, w0, w1, w2, e0, e1, e2 = ux, uy, uz, wx, wy, wz, ex, ey, ez
        else:
            v0 = A0 * ux + A3 * uy + A6 * uz
            v1 = A1 * ux + A4 * uy + A7 * uz
            v2 = A2 * ux + A5 * uy + A8 * uz
            w0 = A0 * wx + A3 * wy + A6 * wz
            w1 = A1 * wx + A4 * wy + A7 * wz
            w2 = A2 * wx + A5 * wy + A8 * wz
            e0 = A0 * ex + A3 * ey + A6 * ez
            e1 = A1 * ex + A4 * ey + A7 * ez
            e2 = A2 * ex + A5 * ey + A8 * ez
        cos, sin = math.cos, math.sin
        q1, q2, q3 = _vec3(q)
        qdot1, qdot2, qdot3 = _vec3(qdot)
        qddot1, qddot2, qddot3 = _vec3(qddot)
        links = []  # per link: cos, sin of theta_i, force and moment of Newton-Euler, frame i
        for (
            (i, ca, sa, off, has_P, Px, Py, Pz, m, has_C, Cx, Cy, Cz, diagonal, I0, I1, I2, I3, I4, I5, I6, I7, I8),
            qi,
            qdot_i,
            qddot_i,
        ) in zip(self._dyn, (q1, q2, q3), (qdot1, qdot2, qdot3), (qddot1, qddot2, qddot3)):
            if i:
                if has_P:
                    # Origin acceleration in frame i-1: wd x P + w x (w x P) + vd.
                    c0 = w1 * Pz - w2 * Py
                    c1 = w2 * Px - w0 * Pz
                    c2 = w0 * Py - w1 * Px
                    v0 += e1 * Pz - e2 * Py + (w1 * c2 - w2 * c1)
                    v1 += e2 * Px - e0 * Pz + (w2 * c0 - w0 * c2)
                    v2 += e0 * Py - e1 * Px + (w0 * c1 - w1 * c0)
                # Through Rx(alpha_{i-1})^T.
                v1, v2 = ca * v1 + sa * v2, ca * v2 - sa * v1
                w1, w2 = ca * w1 + sa * w2, ca * w2 - sa * w1
                e1, e2 = ca * e1 + sa * e2, ca * e2 - sa * e1
            # Through Rz(theta_i)^T into frame i.
            th = qi + off
            ct, st = cos(th), sin(th)
            v0, v1 = ct * v0 + st * v1, ct * v1 - st * v0
            rw0, rw1 = ct * w0 + st * w1, ct * w1 - st * w0
            re0, re1 = ct * e0 + st * e1, ct * e1 - st * e0
            # w_i = R^T w_{i-1} + qdot z;  wd_i = R^T wd_{i-1} + (R^T w_{i-1}) x qdot z + qddot z
            w0, w1, w2 = rw0, rw1, w2 + qdot_i
            e0, e1, e2 = re0 + rw1 * qdot_i, re1 - rw0 * qdot_i, e2 + qddot_i
            # Newton (at the CoM) and Euler (about the CoM) for link i.
            if has_C:
                k0 = w1 * Cz - w2 * Cy
                k1 = w2 * Cx - w0 * Cz
                k2 = w0 * Cy - w1 * Cx
                F0 = m * (e1 * Cz - e2 * Cy + (w1 * k2 - w2 * k1) + v0)
                F1 = m * (e2 * Cx - e0 * Cz + (w2 * k0 - w0 * k2) + v1)
                F2 = m * (e0 * Cy - e1 * Cx + (w0 * k1 - w1 * k0) + v2)
            else:
                F0, F1, F2 = m * v0, m * v1, m * v2
            if diagonal:
                h0, h1, h2 = I0 * w0, I4 * w1, I8 * w2
                N0 = I0 * e0 + (w1 * h2 - w2 * h1)
                N1 = I4 * e1 + (w2 * h0 - w0 * h2)
                N2 = I8 * e2 + (w0 * h1 - w1 * h0)
            else:
                h0 = I0 * w0 + I1 * w1 + I2 * w2
                h1 = I3 * w0 + I4 * w1 + I5 * w2
                h2 = I6 * w0 + I7 * w1 + I8 * w2
                N0 = I0 * e0 + I1 * e1 + I2 * e2 + (w1 * h2 - w2 * h1)
                N1 = I3 * e0 + I4 * e1 + I5 * e2 + (w2 * h0 - w0 * h2)
                N2 = I6 * e0 + I7 * e1 + I8 * e2 + (w0 * h1 - w1 * h0)
            links.append((ct, st, F0, F1, F2, N0, N1, N2))

        # Backward pass. The tool "frame 4" is frame 3 shifted to the tool point; it exerts
        # on the environment minus the environment's wrench on the arm.
        if f_tip_frd is None and torque_tip_frd is None:
            f0 = f1 = f2 = n0 = n1 = n2 = 0.0
        else:
            gx, gy, gz = (0.0, 0.0, 0.0) if f_tip_frd is None else _vec3(f_tip_frd)
            hx, hy, hz = (0.0, 0.0, 0.0) if torque_tip_frd is None else _vec3(torque_tip_frd)
            # FRD -> frame 3: A_1^T, then Rz^T (joint 1), then Rx^T Rz^T (joints 2, 3).
            if self._A1_is_identity:
                f0, f1, f2, n0, n1, n2 = gx, gy, gz, hx, hy, hz
            else:
                f0, f1, f2 = A0 * gx + A3 * gy + A6 * gz, A1 * gx + A4 * gy + A7 * gz, A2 * gx + A5 * gy + A8 * gz
                n0, n1, n2 = A0 * hx + A3 * hy + A6 * hz, A1 * hx + A4 * hy + A7 * hz, A2 * hx + A5 * hy + A8 * hz
            for consts, link in zip(self._dyn, links):
                if consts[0]:
                    ca, sa = consts[1], consts[2]
                    f1, f2 = ca * f1 + sa * f2, ca * f2 - sa * f1
                    n1, n2 = ca * n1 + sa * n2, ca * n2 - sa * n1
                ct, st = link[0], link[1]
                f0, f1 = ct * f0 + st * f1, ct * f1 - st * f0
                n0, n1 = ct * n0 + st * n1, ct * n1 - st * n0
            f0, f1, f2, n0, n1, n2 = -f0, -f1, -f2, -n0, -n1, -n2
            # Moment about frame 3's origin: + P_tool x f_4.
            Px, Py, Pz = self._tool
            n0 += Py * f2 - Pz * f1
            n1 += Pz * f0 - Px * f2
            n2 += Px * f1 - Py * f0
        tau = [0.0, 0.0, 0.0]
        for (i, ca, sa, has_P, Px, Py, Pz, has_C, Cx, Cy, Cz), (ct, st, F0, F1, F2, N0, N1, N2) in zip(
            self._dyn_back, reversed(links)
        ):
            # Link i's balance in frame i, moments about its origin.
            n0 += N0
            n1 += N1
            n2 += N2
            if has_C:
                n0 += Cy * F2 - Cz * F1
                n1 += Cz * F0 - Cx * F2
                n2 += Cx * F1 - Cy * F0
            f0 += F0
            f1 += F1
            f2 += F2
            tau[i] = n2
            # Through Rz(theta_i), then (joints 2, 3) Rx(alpha_{i-1}) into frame i-1 with
            # the moment about its origin: + P_i x f.
            f0, f1 = ct * f0 - st * f1, st * f0 + ct * f1
            n0, n1 = ct * n0 - st * n1, st * n0 + ct * n1
            if i:
                f1, f2 = ca * f1 - sa * f2, sa * f1 + ca * f2
                n1, n2 = ca * n1 - sa * n2, sa * n1 + ca * n2
                if has_P:
                    n0 += Py * f2 - Pz * f1
                    n1 += Pz * f0 - Px * f2
                    n2 += Px * f1 - Py * f0
        # f, n: wrench of the vehicle on link 1, moment about o_1, in joint 1's frame before
        # Rz(theta_1). Through A_1 into FRD, negated (the reaction on the vehicle), moment
        # about the vehicle CoM: + o_1 x F.
        if not self._A1_is_identity:
            f0, f1, f2 = A0 * f0 + A1 * f1 + A2 * f2, A3 * f0 + A4 * f1 + A5 * f2, A6 * f0 + A7 * f1 + A8 * f2
            n0, n1, n2 = A0 * n0 + A1 * n1 + A2 * n2, A3 * n0 + A4 * n1 + A5 * n2, A6 * n0 + A7 * n1 + A8 * n2
        return (
            tau[0],
            tau[1],
            tau[2],
            -f0,
            -f1,
            -f2,
            (oz * f1 - oy * f2) - n0,
            (ox * f2 - oz * f0) - n1,
            (oy * f0 - ox * f1) - n2,
        )
