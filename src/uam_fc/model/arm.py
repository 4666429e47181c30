"""The 3-DOF serial arm under the vehicle: kinematics, inverse kinematics, Eqs. 3-4.

Frames follow Craig's modified DH convention (the thesis' Eqs. 3-4): frame i relative to
frame i-1 is ``Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)`` with
``theta_i = q_i + theta_offset_i``. Frame 0 is fixed to the vehicle body at the mount
(``mount_position`` in FRD relative to the vehicle CoM, orientation ``mount_rpy``).
The tool point is ``tool`` in frame 3.

All public results are in the body frame FRD, relative to the vehicle CoM, SI units.

The hot paths (``inverse_dynamics``, ``forward_kinematics``) are written with plain
Python floats: on this project's target machines a numpy call on a 3-vector costs more
than the arithmetic it does (see STYLE.md, point 14).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import ArmParams, ConfigError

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


def _floats(x) -> list:
    """A short vector as a list of Python floats (cheap element access in the hot paths)."""
    return x.tolist() if isinstance(x, np.ndarray) else [float(v) for v in x]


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
    """Kinematic and dynamic model of the arm (built once, then reused; no state)."""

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
        self._check_ik_structure()

    # ------------------------------------------------------------------------------
    # Kinematics
    # ------------------------------------------------------------------------------
    def _rot(self, i: int, theta: float) -> tuple:
        """R_{i}^{i-1} = Rx(alpha_{i-1}) Rz(theta_i) as a row-major 9-tuple (joint index i = 0..2)."""
        ca, sa = self._calpha[i], self._salpha[i]
        ct, st = math.cos(theta), math.sin(theta)
        return (ct, -st, 0.0, ca * st, ca * ct, -sa, sa * st, sa * ct, ca)

    def _chain(self, q) -> tuple[list[tuple], list[tuple]]:
        """``R_frd_i`` (row-major 9-tuples) and origins ``o_frd_i`` (3-tuples) of frames 1..3."""
        q = _floats(q)
        M = self._R_b0
        ox, oy, oz = self._r_m
        Ms, os = [], []
        for i in range(3):
            Px, Py, Pz = self._P[i]
            ox += M[0] * Px + M[1] * Py + M[2] * Pz
            oy += M[3] * Px + M[4] * Py + M[5] * Pz
            oz += M[6] * Px + M[7] * Py + M[8] * Pz
            M = _matmul9(M, self._rot(i, q[i] + self._offset[i]))
            Ms.append(M)
            os.append((ox, oy, oz))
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

    def forward_kinematics(self, q) -> np.ndarray:
        """Tool point (3,) in FRD relative to the vehicle CoM, m, for joint angles ``q`` (rad)."""
        Ms, os = self._chain(q)
        return np.array(self._tool_point(Ms[2], os[2]))

    def jacobian(self, q) -> np.ndarray:
        """Jacobian (3, 3) of the tool point in FRD with respect to ``q``: ``d p_frd / d q``."""
        Ms, os = self._chain(q)
        p = self._tool_point(Ms[2], os[2])
        J = np.empty((3, 3))
        for i in range(3):
            M, o = Ms[i], os[i]
            z0, z1, z2 = M[2], M[5], M[8]
            r0, r1, r2 = p[0] - o[0], p[1] - o[1], p[2] - o[2]
            J[:, i] = (z1 * r2 - z2 * r1, z2 * r0 - z0 * r2, z0 * r1 - z1 * r0)
        return J

    def link_com_frd(self, q) -> list[np.ndarray]:
        """CoM of each link (FRD, relative to the vehicle CoM), m."""
        Rs, os = self.frames(q)
        return [os[i] + Rs[i] @ np.array(self._c[i]) for i in range(3)]

    # ------------------------------------------------------------------------------
    # Inverse kinematics (analytic)
    # ------------------------------------------------------------------------------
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

    def _wrap_into_limits(self, i: int, q: float, q_seed: float) -> float | None:
        """The representative of ``q`` (mod 2 pi) within joint i's limits nearest ``q_seed``."""
        lo, hi = self.q_min[i], self.q_max[i]
        tol = 1e-9
        k_lo = math.ceil((lo - tol - q) / _TWO_PI)
        k_hi = math.floor((hi + tol - q) / _TWO_PI)
        if k_lo > k_hi:
            return None
        best = None
        for k in range(k_lo, k_hi + 1):
            cand = min(max(q + k * _TWO_PI, lo), hi)
            if best is None or abs(cand - q_seed) < abs(best - q_seed):
                best = cand
        return best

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
        seed = np.zeros(3) if q_seed is None else np.asarray(q_seed, dtype=float)
        # Into frame 0, then undo the fixed part of joint 1's transform: Rx(alpha0) Tx(a0).
        p0 = self.R_frd_0.T @ (p - self.mount_position)
        ca0, sa0 = self._calpha[0], self._salpha[0]
        x, y, z = p0[0] - self._a[0], p0[1], p0[2]
        y, z = ca0 * y + sa0 * z, -sa0 * y + ca0 * z
        z -= self._d[0]
        # Lateral offset of the planar (joints 2-3) chain along z2 = z3, seen in frame 1.
        ca1, sa1 = self._calpha[1], self._salpha[1]
        tx, ty, tz = self._tool
        lateral = self._d[1] + self._d[2] + tz
        # In frame 1, z2 = (0, -sa1, ca1) = (0, -sa1, 0): p1 . z2 = lateral -> p1_y = -lateral * sa1.
        c_lat = -lateral * sa1
        r = math.hypot(x, y)
        scale = max(1e-3, abs(self._a[2]) + math.hypot(tx, ty))
        theta1_candidates: list[float]
        if r < 1e-9 * scale and abs(c_lat) < 1e-9 * scale:
            theta1_candidates = [float(seed[0]) + self._offset[0]]
        else:
            if r < abs(c_lat) * (1.0 - 1e-12):
                raise Unreachable(f"target {p.tolist()} is closer to joint 1's axis than the arm's lateral offset")
            phi = math.atan2(y, x)
            s = max(-1.0, min(1.0, c_lat / r)) if r > 0.0 else 0.0
            base = math.asin(s)
            # -sin(t) x + cos(t) y = r sin(phi - t) = c_lat
            theta1_candidates = [phi - base, phi - (math.pi - base)]
        a2 = self._a[2]
        l3 = math.hypot(tx, ty)
        delta = math.atan2(ty, tx)
        solutions = []
        for t1 in theta1_candidates:
            c1, s1 = math.cos(t1), math.sin(t1)
            # Point in frame 1 (joint-1 rotation undone).
            x1, y1, z1 = c1 * x + s1 * y, -s1 * x + c1 * y, z
            # Into the frame after Rx(alpha1) Tx(a1): the plane of joints 2 and 3.
            xb = x1 - self._a[1]
            X = xb
            Y = ca1 * y1 + sa1 * z1
            D = X * X + Y * Y
            c3 = (D - a2 * a2 - l3 * l3) / (2.0 * a2 * l3)
            if c3 > 1.0 + 1e-9 or c3 < -1.0 - 1e-9:
                continue
            c3 = max(-1.0, min(1.0, c3))
            for sign in (1.0, -1.0):
                t3p = sign * math.acos(c3)
                t2 = math.atan2(Y, X) - math.atan2(l3 * math.sin(t3p), a2 + l3 * math.cos(t3p))
                t3 = t3p - delta
                raw = (t1 - self._offset[0], t2 - self._offset[1], t3 - self._offset[2])
                q = []
                for i in range(3):
                    qi = self._wrap_into_limits(i, raw[i], float(seed[i]))
                    if qi is None:
                        break
                    q.append(qi)
                else:
                    solutions.append(np.array(q))
                if c3 in (1.0, -1.0):
                    break  # both elbow signs coincide
        if not solutions:
            raise Unreachable(f"target {p.tolist()} (FRD) is outside the workspace or the joint limits")
        # Residual check: the wrap may clamp a value marginally; drop any that misses the target.
        good = [s for s in solutions if np.linalg.norm(self.forward_kinematics(s) - p) <= 1e-6 * scale + 1e-9]
        if not good:
            raise Unreachable(f"target {p.tolist()} (FRD) is outside the joint limits")
        return min(good, key=lambda s: float(np.sum((s - seed) ** 2)))

    # ------------------------------------------------------------------------------
    # Dynamics: recursive Newton-Euler with a moving base (Eqs. 3-4)
    # ------------------------------------------------------------------------------
    def inverse_dynamics(
        self,
        q,
        qd,
        qdd,
        omega_frd,
        omegadot_frd,
        specific_force_frd,
        f_tip_frd=None,
        n_tip_frd=None,
    ) -> ArmWrench:
        """Joint torques and the wrench on the vehicle for a given arm and base motion.

        Eqs. 3-4 of the thesis (Craig's RNEA), with frame 0 carrying the vehicle's motion:
        ``omega_frd``, ``omegadot_frd`` (rad/s, rad/s^2) are the vehicle's body rates and
        their derivative; ``specific_force_frd`` (m/s^2) is the vehicle CoM's inertial
        acceleration minus gravity, in FRD (``(0, 0, -9.81)`` hovering level).
        ``f_tip_frd`` (N) and ``n_tip_frd`` (N m) are the wrench the environment applies to
        the arm at the tool point, in FRD.

        Deviation from the printed Eq. 3: the origin acceleration is rotated as a whole,
        ``V_dot_{i+1} = R (omega_dot_i x P + omega_i x (omega_i x P) + V_dot_i)`` (Craig 6.47).
        """
        tau, f_b, n_b = self._rnea(
            q, qd, qdd, omega_frd, omegadot_frd, specific_force_frd, f_tip_frd, n_tip_frd
        )
        return ArmWrench(np.array(tau), np.array(f_b), np.array(n_b))

    def _rnea(self, q, qd, qdd, omega_frd, omegadot_frd, specific_force_frd, f_tip_frd, n_tip_frd):
        """RNEA on plain floats; returns ``(tau, force_frd, torque_frd)`` as tuples."""
        Rb = self._R_b0
        rmx, rmy, rmz = self._r_m
        q, qd, qdd = _floats(q), _floats(qd), _floats(qdd)
        wx, wy, wz = _floats(omega_frd)
        ax_, ay_, az_ = _floats(omegadot_frd)
        sf0, sf1, sf2 = _floats(specific_force_frd)
        # Acceleration (minus gravity) of the mount point, FRD.
        cx = wy * rmz - wz * rmy
        cy = wz * rmx - wx * rmz
        cz = wx * rmy - wy * rmx
        sx = sf0 + (ay_ * rmz - az_ * rmy) + (wy * cz - wz * cy)
        sy = sf1 + (az_ * rmx - ax_ * rmz) + (wz * cx - wx * cz)
        sz = sf2 + (ax_ * rmy - ay_ * rmx) + (wx * cy - wy * cx)
        # Into frame 0: v0 = R_b0^T v_frd.
        w = (
            Rb[0] * wx + Rb[3] * wy + Rb[6] * wz,
            Rb[1] * wx + Rb[4] * wy + Rb[7] * wz,
            Rb[2] * wx + Rb[5] * wy + Rb[8] * wz,
        )
        wd = (
            Rb[0] * ax_ + Rb[3] * ay_ + Rb[6] * az_,
            Rb[1] * ax_ + Rb[4] * ay_ + Rb[7] * az_,
            Rb[2] * ax_ + Rb[5] * ay_ + Rb[8] * az_,
        )
        vd = (
            Rb[0] * sx + Rb[3] * sy + Rb[6] * sz,
            Rb[1] * sx + Rb[4] * sy + Rb[7] * sz,
            Rb[2] * sx + Rb[5] * sy + Rb[8] * sz,
        )
        offs, Ps, ms, cs, Is = self._offset, self._P, self._m, self._c, self._I
        cal, sal = self._calpha, self._salpha
        cos, sin = math.cos, math.sin
        Rs = []
        Fs = []
        Ns = []
        for i in range(3):
            th = q[i] + offs[i]
            ct, st = cos(th), sin(th)
            ca, sa = cal[i], sal[i]
            R = (ct, -st, 0.0, ca * st, ca * ct, -sa, sa * st, sa * ct, ca)
            Px, Py, Pz = Ps[i]
            w0, w1, w2 = w
            e0, e1, e2 = wd
            # Origin acceleration in frame i-1: wd x P + w x (w x P) + vd
            c0 = w1 * Pz - w2 * Py
            c1 = w2 * Px - w0 * Pz
            c2 = w0 * Py - w1 * Px
            u0 = e1 * Pz - e2 * Py + (w1 * c2 - w2 * c1) + vd[0]
            u1 = e2 * Px - e0 * Pz + (w2 * c0 - w0 * c2) + vd[1]
            u2 = e0 * Py - e1 * Px + (w0 * c1 - w1 * c0) + vd[2]
            # Rotate into frame i: R^T (.)
            vd = (
                R[0] * u0 + R[3] * u1 + R[6] * u2,
                R[1] * u0 + R[4] * u1 + R[7] * u2,
                R[2] * u0 + R[5] * u1 + R[8] * u2,
            )
            rw0 = R[0] * w0 + R[3] * w1 + R[6] * w2
            rw1 = R[1] * w0 + R[4] * w1 + R[7] * w2
            rw2 = R[2] * w0 + R[5] * w1 + R[8] * w2
            re0 = R[0] * e0 + R[3] * e1 + R[6] * e2
            re1 = R[1] * e0 + R[4] * e1 + R[7] * e2
            re2 = R[2] * e0 + R[5] * e1 + R[8] * e2
            td = qd[i]
            tdd = qdd[i]
            # w_i = R^T w_{i-1} + qd z;  wd_i = R^T wd_{i-1} + (R^T w_{i-1}) x qd z + qdd z
            w = (rw0, rw1, rw2 + td)
            wd = (re0 + rw1 * td, re1 - rw0 * td, re2 + tdd)
            w0, w1, w2 = w
            e0, e1, e2 = wd
            Cx, Cy, Cz = cs[i]
            k0 = w1 * Cz - w2 * Cy
            k1 = w2 * Cx - w0 * Cz
            k2 = w0 * Cy - w1 * Cx
            m = ms[i]
            F = (
                m * (e1 * Cz - e2 * Cy + (w1 * k2 - w2 * k1) + vd[0]),
                m * (e2 * Cx - e0 * Cz + (w2 * k0 - w0 * k2) + vd[1]),
                m * (e0 * Cy - e1 * Cx + (w0 * k1 - w1 * k0) + vd[2]),
            )
            I = Is[i]
            h0 = I[0] * w0 + I[1] * w1 + I[2] * w2
            h1 = I[3] * w0 + I[4] * w1 + I[5] * w2
            h2 = I[6] * w0 + I[7] * w1 + I[8] * w2
            N = (
                I[0] * e0 + I[1] * e1 + I[2] * e2 + (w1 * h2 - w2 * h1),
                I[3] * e0 + I[4] * e1 + I[5] * e2 + (w2 * h0 - w0 * h2),
                I[6] * e0 + I[7] * e1 + I[8] * e2 + (w0 * h1 - w1 * h0),
            )
            Rs.append(R)
            Fs.append(F)
            Ns.append(N)

        # Backward pass. The tool "frame 4" is frame 3 shifted to the tool point; it exerts
        # on the environment minus the environment's wrench on the arm.
        Rb3 = self._R_b3_from(Rs) if (f_tip_frd is not None or n_tip_frd is not None) else None
        if f_tip_frd is None:
            f0 = f1 = f2 = 0.0
        else:
            gx, gy, gz = _floats(f_tip_frd)
            f0 = -(Rb3[0] * gx + Rb3[3] * gy + Rb3[6] * gz)
            f1 = -(Rb3[1] * gx + Rb3[4] * gy + Rb3[7] * gz)
            f2 = -(Rb3[2] * gx + Rb3[5] * gy + Rb3[8] * gz)
        if n_tip_frd is None:
            n0 = n1 = n2 = 0.0
        else:
            gx, gy, gz = _floats(n_tip_frd)
            n0 = -(Rb3[0] * gx + Rb3[3] * gy + Rb3[6] * gz)
            n1 = -(Rb3[1] * gx + Rb3[4] * gy + Rb3[7] * gz)
            n2 = -(Rb3[2] * gx + Rb3[5] * gy + Rb3[8] * gz)
        # n_4 contributes through P_tool x f_4 in link 3's balance.
        Px, Py, Pz = self._tool
        tau = [0.0, 0.0, 0.0]
        Rnext = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
        for i in (2, 1, 0):
            R = Rnext
            # g = R_{i+1}^i f_{i+1},  h = R_{i+1}^i n_{i+1}
            g0 = R[0] * f0 + R[1] * f1 + R[2] * f2
            g1 = R[3] * f0 + R[4] * f1 + R[5] * f2
            g2 = R[6] * f0 + R[7] * f1 + R[8] * f2
            h0 = R[0] * n0 + R[1] * n1 + R[2] * n2
            h1 = R[3] * n0 + R[4] * n1 + R[5] * n2
            h2 = R[6] * n0 + R[7] * n1 + R[8] * n2
            F = Fs[i]
            N = Ns[i]
            Cx, Cy, Cz = cs[i]
            n0 = N[0] + h0 + (Cy * F[2] - Cz * F[1]) + (Py * g2 - Pz * g1)
            n1 = N[1] + h1 + (Cz * F[0] - Cx * F[2]) + (Pz * g0 - Px * g2)
            n2 = N[2] + h2 + (Cx * F[1] - Cy * F[0]) + (Px * g1 - Py * g0)
            f0 = g0 + F[0]
            f1 = g1 + F[1]
            f2 = g2 + F[2]
            tau[i] = n2
            Rnext = Rs[i]
            Px, Py, Pz = Ps[i]
        # f, n now: wrench of the base on link 1 in frame 1, moment about frame 1's origin.
        R = Rs[0]
        # into frame 0
        g0 = R[0] * f0 + R[1] * f1 + R[2] * f2
        g1 = R[3] * f0 + R[4] * f1 + R[5] * f2
        g2 = R[6] * f0 + R[7] * f1 + R[8] * f2
        h0 = R[0] * n0 + R[1] * n1 + R[2] * n2
        h1 = R[3] * n0 + R[4] * n1 + R[5] * n2
        h2 = R[6] * n0 + R[7] * n1 + R[8] * n2
        # moment about frame 0's origin: + P_1^0 x f
        Px, Py, Pz = Ps[0]
        h0 += Py * g2 - Pz * g1
        h1 += Pz * g0 - Px * g2
        h2 += Px * g1 - Py * g0
        # into FRD, negate (reaction on the vehicle), shift to the vehicle CoM: + r_m x F
        Fx = -(Rb[0] * g0 + Rb[1] * g1 + Rb[2] * g2)
        Fy = -(Rb[3] * g0 + Rb[4] * g1 + Rb[5] * g2)
        Fz = -(Rb[6] * g0 + Rb[7] * g1 + Rb[8] * g2)
        Tx = -(Rb[0] * h0 + Rb[1] * h1 + Rb[2] * h2) + (rmy * Fz - rmz * Fy)
        Ty = -(Rb[3] * h0 + Rb[4] * h1 + Rb[5] * h2) + (rmz * Fx - rmx * Fz)
        Tz = -(Rb[6] * h0 + Rb[7] * h1 + Rb[8] * h2) + (rmx * Fy - rmy * Fx)
        return tuple(tau), (Fx, Fy, Fz), (Tx, Ty, Tz)

    def _R_b3_from(self, Rs) -> tuple:
        """R_frd_3 = R_b0 R_01 R_12 R_23 as a 9-tuple."""
        M = self._R_b0
        for R in Rs:
            M = _matmul9(M, R)
        return M
