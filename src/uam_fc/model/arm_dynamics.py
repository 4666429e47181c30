"""The arm's dynamics: recursive Newton-Euler with a moving base (the thesis' Eqs. 3-4).

Joint torques and the wrench the arm exerts on the vehicle, for given joint motion, base
motion and wrench at the tool. The per-call form (:meth:`ArmDynamics.inverse_dynamics_tuple`)
runs on Python floats on constants prepared once per link; the coupled model and the
controller's feedforward call it on every evaluation. A mixin of
:class:`uam_fc.model.arm.Arm`: it reads the constants of
:class:`~uam_fc.model.arm_kinematics.ArmKinematics`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["ArmDynamics", "ArmWrench"]


@dataclass(frozen=True, slots=True)
class ArmWrench:
    """Result of :meth:`Arm.inverse_dynamics`.

    ``tau`` (3,) joint torques, N m. ``force_frd`` (3,) N and ``torque_frd`` (3,) N m: the
    wrench the arm exerts on the vehicle, torque about the vehicle CoM, body frame.
    """

    tau: np.ndarray
    force_frd: np.ndarray
    torque_frd: np.ndarray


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


class ArmDynamics:
    """Inverse dynamics of the arm (see the module docstring)."""

    def _init_dynamics(self) -> None:
        """The RNEA's constants, from those of ``ArmKinematics``."""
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
