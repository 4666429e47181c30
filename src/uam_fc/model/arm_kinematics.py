"""The arm's geometry and forward kinematics: frames, tool point, Jacobian (Craig's modified DH).

:class:`ArmKinematics` holds the constants of the arm read once from its parameters (the
joints' DH values and limits, the links' mass properties, the tool point, the mount) and
evaluates the kinematic chain on Python floats, with a one-entry memo for the IK's residual
check and the Jacobian at the same joint angles. :class:`uam_fc.model.arm.Arm` adds the
inverse kinematics and the dynamics on top of these constants.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import ArmParams, ConfigError
from ..vectors import floats

__all__ = ["ArmKinematics"]


def _mat9(m) -> tuple:
    """A 3x3 matrix as a row-major 9-tuple of Python floats."""
    return tuple(float(v) for v in np.asarray(m, dtype=float).reshape(9))


class ArmKinematics:
    """Constants and forward kinematics of the arm; all results in FRD relative to the vehicle
    CoM, m."""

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
        # P_i^{i-1}: origin of frame i in frame i-1 (independent of theta_i).
        self._P = tuple((self._a[i], -self._salpha[i] * self._d[i], self._calpha[i] * self._d[i]) for i in range(3))
        self._m = tuple(float(lk.mass) for lk in params.links)
        self._c = tuple(tuple(float(v) for v in lk.com) for lk in params.links)
        self._I = tuple(_mat9(lk.inertia) for lk in params.links)
        self._tool = tuple(float(v) for v in params.tool)
        self._R_b0 = _mat9(params.R_frd_0)
        self._r_m = tuple(float(v) for v in params.mount_position)
        self.R_frd_0 = np.asarray(params.R_frd_0, dtype=float)
        self.mount_position = np.asarray(params.mount_position, dtype=float)
        self._chain_memo: tuple = (None, None)

    def _chain(self, q) -> tuple[list[tuple], list[tuple]]:
        """``R_frd_i`` (row-major 9-tuples) and origins ``o_frd_i`` (3-tuples) of frames 1..3.

        Written out (no helper calls): it runs several times per arm-loop tick. Each step is
        ``o_i = o_{i-1} + R_frd_{i-1} P_i`` and ``R_frd_i = R_frd_{i-1} Rx(alpha_{i-1}) Rz(theta_i)``
        (the full 3x3 product of the two row-major matrices).
        """
        memo = self._chain_memo
        if q is memo[0] and type(q) is tuple:
            return memo[1]  # the same (immutable) joint angles as the last call
        key = q
        q = floats(q)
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
