"""The vehicle and arm as one floating-base multibody: the plant's truth model.

State ``x`` (19,): ``[p_ned(3), v_ned(3), q_wxyz(4), omega_frd(3), q_arm(3), qdot_arm(3)]``,
with ``p_ned``, ``v_ned`` of the vehicle body's CoM (the quadrotor without the arm).

The equations of motion come from the arm's recursive Newton-Euler (Eqs. 3-4) together
with the vehicle's Newton-Euler equations (Eqs. 1-2): the generalized accelerations
``u = [s_frd, omegadot_frd, qddot]`` (``s_frd`` the vehicle CoM's specific force, i.e.
inertial acceleration minus gravity, in FRD) enter the inverse dynamics linearly, so

    ID(x, u) = M(x) u + b(x)

where ``b`` is the full RNEA at ``u = 0`` (``Arm.inverse_dynamics_tuple`` plus the body's
gyroscopic term) and each column of the mass matrix ``M`` is the RNEA for one unit
acceleration with no velocity and no gravity. Nothing here is a second, hand-derived model;
``tests/test_model_perf_equivalence.py`` checks ``M`` column by column against the full
RNEA, ``ID(x, e_k) - ID(x, 0)``.

The per-call paths work on plain Python floats: on the target machines a numpy call on a
3-vector costs more than the arithmetic it does (docs/conventions.md, the hot-path rule). What makes the mass
matrix cheap, without changing the result beyond round-off:

- the link geometry (rotations, joint origins and axes, CoMs, inertias) is expressed in FRD
  once per call, and every column's RNEA runs in FRD with moments about the vehicle CoM;
- without velocity, a single unit acceleration moves the links from where it enters on as
  one rigid body, so the forward pass is closed-form and the zero inputs drop out (a unit
  ``s_frd`` has no angular terms at all; a joint column starts at its joint);
- ``M`` is symmetric: the joint columns only compute their joint rows on and below the
  diagonal, everything above comes from the base columns.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import VehicleParams
from ..geometry import quat_to_rotmat, rotmat9
from ..vectors import floats
from .arm import Arm
from .mixer import Mixer

__all__ = ["CoupledModel", "STATE_SIZE", "state_slices"]

STATE_SIZE = 19


class state_slices:  # noqa: N801 - a namespace of constants
    """Where each part lives in the 19-value state vector."""

    P_NED = slice(0, 3)
    V_NED = slice(3, 6)
    Q_WXYZ = slice(6, 10)
    OMEGA_FRD = slice(10, 13)
    Q_ARM = slice(13, 16)
    QD_ARM = slice(16, 19)


def _state_floats(x) -> list:
    """The 19-value state as Python floats; a wrong size is a ValueError."""
    xl = floats(x)
    if len(xl) != STATE_SIZE:
        raise ValueError(f"state must have {STATE_SIZE} values, got {len(xl)}")
    return xl


class CoupledModel:
    """Rigid-body dynamics of the quadrotor body plus the 3-DOF arm.

    ``joint_armature`` (kg m^2) and ``joint_damping`` (N m s/rad) default to the servo
    parameters of the vehicle file; pass 0 for the ideal multibody (momentum and energy
    tests). ``gravity`` (m/s^2, magnitude along +z NED) defaults to the vehicle file's.
    """

    def __init__(
        self,
        params: VehicleParams,
        gravity: float | None = None,
        joint_armature: float | None = None,
        joint_damping: float | None = None,
    ):
        self.params = params
        self.arm = Arm(params.arm)
        self.mixer = Mixer(params)
        self.gravity = float(params.gravity if gravity is None else gravity)
        self.g_ned = np.array((0.0, 0.0, self.gravity))
        self.armature = float(params.servos.armature if joint_armature is None else joint_armature)
        self.damping = float(params.servos.damping if joint_damping is None else joint_damping)
        self.mass = float(params.mass)
        self.J = np.asarray(params.inertia, dtype=float)
        self._J = tuple(float(v) for v in self.J.reshape(9))
        # Rotor wrench per unit thrust, one 6-tuple (force FRD, torque FRD) per rotor.
        self._W_rotor = tuple(tuple(float(v) for v in col) for col in self.mixer.W.T)
        # The body's and the servo rotors' own inertia: (index into the row-major M, value).
        M_vehicle = [(10 * k, self.mass) for k in range(3)]
        M_vehicle += [(9 * (3 + a) + 3 + b, self._J[3 * a + b]) for a in range(3) for b in range(3)]
        M_vehicle += [(10 * (6 + k), self.armature) for k in range(3)]
        self._M_vehicle = tuple(M_vehicle)

    # ------------------------------------------------------------------------------
    # Mass matrix: the acceleration-only RNEA for unit accelerations
    # ------------------------------------------------------------------------------
    def _links_frd(self, q) -> tuple[list, list, list]:
        """The links in FRD relative to the vehicle CoM, for joint angles ``q`` (3 floats).

        Three lists, link 1 first: ``(m, p_c(3), z(3), o x z(3))``, ``I_c`` as
        ``(xx, xy, xz, yy, yz, zz)``, and ``o(3)``; with ``p_c`` the CoM, ``o`` the joint's
        origin, ``z`` its axis, ``I_c`` the inertia about the CoM.
        """
        arm = self.arm
        a00, a01, a02, a10, a11, a12, a20, a21, a22 = arm._R_b0
        ox, oy, oz = arm._r_m
        cos, sin = math.cos, math.sin
        geo, inertia, origin = [], [], []
        for consts, qi in zip(arm._link_consts, q):
            ca, sa, off, Px, Py, Pz, m, Cx, Cy, Cz, I0, I1, I2, I3, I4, I5, I6, I7, I8 = consts
            # o_i = o_{i-1} + R_{i-1} P_i;  R_i = R_{i-1} Rx(alpha_{i-1}) Rz(theta_i), row by row.
            ox += a00 * Px + a01 * Py + a02 * Pz
            oy += a10 * Px + a11 * Py + a12 * Pz
            oz += a20 * Px + a21 * Py + a22 * Pz
            th = qi + off
            ct, st = cos(th), sin(th)
            y1 = ca * a01 + sa * a02
            a02 = ca * a02 - sa * a01
            a00, a01 = ct * a00 + st * y1, ct * y1 - st * a00
            y1 = ca * a11 + sa * a12
            a12 = ca * a12 - sa * a11
            a10, a11 = ct * a10 + st * y1, ct * y1 - st * a10
            y1 = ca * a21 + sa * a22
            a22 = ca * a22 - sa * a21
            a20, a21 = ct * a20 + st * y1, ct * y1 - st * a20
            geo.append(
                (
                    m,
                    ox + a00 * Cx + a01 * Cy + a02 * Cz,
                    oy + a10 * Cx + a11 * Cy + a12 * Cz,
                    oz + a20 * Cx + a21 * Cy + a22 * Cz,
                    a02,
                    a12,
                    a22,
                    oy * a22 - oz * a12,
                    oz * a02 - ox * a22,
                    ox * a12 - oy * a02,
                )
            )
            # R I R^T (symmetric: six entries), through B = R I.
            b00 = a00 * I0 + a01 * I3 + a02 * I6
            b01 = a00 * I1 + a01 * I4 + a02 * I7
            b02 = a00 * I2 + a01 * I5 + a02 * I8
            b10 = a10 * I0 + a11 * I3 + a12 * I6
            b11 = a10 * I1 + a11 * I4 + a12 * I7
            b12 = a10 * I2 + a11 * I5 + a12 * I8
            b20 = a20 * I0 + a21 * I3 + a22 * I6
            b21 = a20 * I1 + a21 * I4 + a22 * I7
            b22 = a20 * I2 + a21 * I5 + a22 * I8
            inertia.append(
                (
                    b00 * a00 + b01 * a01 + b02 * a02,
                    b00 * a10 + b01 * a11 + b02 * a12,
                    b00 * a20 + b01 * a21 + b02 * a22,
                    b10 * a10 + b11 * a11 + b12 * a12,
                    b10 * a20 + b11 * a21 + b12 * a22,
                    b20 * a20 + b21 * a21 + b22 * a22,
                )
            )
            origin.append((ox, oy, oz))
        return geo, inertia, origin

    def _mass_flat(self, q) -> list:
        """``M`` (9, 9) as 81 floats, row-major, for joint angles ``q`` (3 floats).

        Each column is the RNEA with no velocity and no gravity for one unit acceleration,
        evaluated in FRD with moments about the vehicle CoM. Without velocity, the forward
        pass of a single unit acceleration moves every link from where it enters on as one
        rigid body, so it reads in closed form: a unit ``s_frd = e_k`` accelerates every point
        by ``e_k`` (no angular terms at all); a unit ``omegadot_frd = e_k`` gives a point
        ``p`` the acceleration ``e_k x p``; a unit ``qddot_j`` gives links j..3 the angular
        acceleration ``z_j`` and a point ``z_j x (p - o_j)``. The backward pass sums, from
        link 3 inward, each link's ``F = m a_c`` and ``N = I_c omegadot`` into the force ``f``
        and the moment ``n`` (about the vehicle CoM) each joint transmits; the joint torque
        is ``z . (n - o x f) = z . n + (o x z) . f``, and ``f``, ``n`` past joint 1 are the
        body's rows.

        ``M = M^T``, so each column only computes what the others do not give: the joint
        columns their joint rows on and below the diagonal and their body rows; the unit
        ``s_frd`` columns their body rows; the unit ``omegadot_frd`` columns their torque rows
        (their force rows are the ``s_frd`` columns' torque rows, their joint rows the joint
        columns' torque rows).
        """
        geo, inertia, origin = self._links_frd(q)
        back = list(zip(geo[::-1], inertia[::-1]))
        # Unit qddot_j, links j..3: T[i][j] = M[6+i][6+j] for i >= j (mirrored above), and
        # body[j] = M[0:6][6+j] (f, n after the last moving link, joint j).
        T = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
        body = []
        for j in range(3):
            _, _, _, _, ex, ey, ez, _, _, _ = geo[j]
            qx, qy, qz = origin[j]
            fx = fy = fz = nx = ny = nz = 0.0
            for i, (g, inertia_i) in zip((2, 1, 0), back[: 3 - j]):
                m, px, py, pz, zx, zy, zz, ux, uy, uz = g
                Ixx, Ixy, Ixz, Iyy, Iyz, Izz = inertia_i
                rx, ry, rz = px - qx, py - qy, pz - qz
                Fx = m * (ey * rz - ez * ry)
                Fy = m * (ez * rx - ex * rz)
                Fz = m * (ex * ry - ey * rx)
                fx += Fx
                fy += Fy
                fz += Fz
                nx += (Ixx * ex + Ixy * ey + Ixz * ez) + (py * Fz - pz * Fy)
                ny += (Ixy * ex + Iyy * ey + Iyz * ez) + (pz * Fx - px * Fz)
                nz += (Ixz * ex + Iyz * ey + Izz * ez) + (px * Fy - py * Fx)
                T[i][j] = T[j][i] = zx * nx + zy * ny + zz * nz + (ux * fx + uy * fy + uz * fz)
            body.append((fx, fy, fz, nx, ny, nz))
        # Unit s_frd = e_k: F_i = m_i e_k, N_i = 0. Dropping the zero components, the
        # backward pass carries f = (sum m) e_k and n = (sum m p_c) x e_k = h x e_k.
        ms = hx = hy = hz = 0.0
        for m, px, py, pz, *_ in geo:
            ms += m
            hx += m * px
            hy += m * py
            hz += m * pz
        # Unit omegadot_frd = e_k: a_c = e_k x p_c, F_i = m_i a_c, N_i = I_i e_k; the
        # moment n about the vehicle CoM is the column's torque rows.
        ang = []
        for ex, ey, ez in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)):
            nx = ny = nz = 0.0
            for (m, px, py, pz, *_), (Ixx, Ixy, Ixz, Iyy, Iyz, Izz) in back:
                Fx = m * (ey * pz - ez * py)
                Fy = m * (ez * px - ex * pz)
                Fz = m * (ex * py - ey * px)
                nx += (Ixx * ex + Ixy * ey + Ixz * ez) + (py * Fz - pz * Fy)
                ny += (Ixy * ex + Iyy * ey + Iyz * ez) + (pz * Fx - px * Fz)
                nz += (Ixz * ex + Iyz * ey + Izz * ez) + (px * Fy - py * Fx)
            ang.append((nx, ny, nz))
        (a00, a10, a20), (_, a11, a21), (_, _, a22) = ang  # a_rc = M[3+r][3+c], r >= c
        b0, b1, b2 = body
        # Rows, with the lower triangle mirrored; then the body's and the servo rotors' own
        # inertia on top.
        flat = [
            ms,
            0.0,
            0.0,
            0.0,
            hz,
            -hy,
            b0[0],
            b1[0],
            b2[0],
            0.0,
            ms,
            0.0,
            -hz,
            0.0,
            hx,
            b0[1],
            b1[1],
            b2[1],
            0.0,
            0.0,
            ms,
            hy,
            -hx,
            0.0,
            b0[2],
            b1[2],
            b2[2],
            0.0,
            -hz,
            hy,
            a00,
            a10,
            a20,
            b0[3],
            b1[3],
            b2[3],
            hz,
            0.0,
            -hx,
            a10,
            a11,
            a21,
            b0[4],
            b1[4],
            b2[4],
            -hy,
            hx,
            0.0,
            a20,
            a21,
            a22,
            b0[5],
            b1[5],
            b2[5],
        ]
        for i in range(3):
            flat += body[i]
            flat += T[i]
        for k, value in self._M_vehicle:
            flat[k] += value
        return flat

    def mass_matrix(self, q_arm) -> np.ndarray:
        """Mass matrix M (9, 9) for ``u = [s_frd, omegadot_frd, qddot]`` at joint angles ``q_arm``.

        Rows: force (FRD) and torque about the vehicle CoM (FRD) the body needs, then joint
        torques. Columns: the acceleration-only RNEA (no velocity, no gravity) for each unit
        acceleration, plus the vehicle body's and the servo rotors' inertia on the diagonal.
        """
        q0, q1, q2 = floats(q_arm)
        return np.array(self._mass_flat((q0, q1, q2))).reshape(9, 9)

    # ------------------------------------------------------------------------------
    def _bias(self, xl, f_tip_frd, torque_tip_frd) -> list:
        """Velocity and external-wrench terms (9 floats) at ``u = 0``; ``xl`` the state as floats."""
        ox, oy, oz = xl[10:13]
        zero = (0.0, 0.0, 0.0)
        r = self.arm.inverse_dynamics_tuple(
            xl[13:16], xl[16:19], zero, (ox, oy, oz), zero, zero, f_tip_frd, torque_tip_frd
        )
        # Vehicle: m s (s linear in u) ; J omegadot + omega x J omega ; the arm pulls on it
        # with (f_arm, t_arm), which the body's balance must supply: minus that.
        J0, J1, J2, J3, J4, J5, J6, J7, J8 = self._J
        h0 = J0 * ox + J1 * oy + J2 * oz
        h1 = J3 * ox + J4 * oy + J5 * oz
        h2 = J6 * ox + J7 * oy + J8 * oz
        return [
            -r[3],
            -r[4],
            -r[5],
            (oy * h2 - oz * h1) - r[6],
            (oz * h0 - ox * h2) - r[7],
            (ox * h1 - oy * h0) - r[8],
            r[0],
            r[1],
            r[2],
        ]

    def bias(self, x, f_tip_frd=None, torque_tip_frd=None) -> np.ndarray:
        """Velocity and external-wrench terms (9,): (force, torque, joint torques) at ``u = 0``."""
        return np.array(self._bias(_state_floats(x), f_tip_frd, torque_tip_frd))

    def _accelerations(self, xl, R, rotor_thrusts, joint_torques, f_tip_ned, torque_tip_ned) -> np.ndarray:
        """``u`` (9,) from the state as floats ``xl`` and ``R = R_ned_frd`` as a 9-tuple."""
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = R
        if f_tip_ned is None:
            f_tip = None
        else:
            a, b, c = floats(f_tip_ned)
            f_tip = (r0 * a + r3 * b + r6 * c, r1 * a + r4 * b + r7 * c, r2 * a + r5 * b + r8 * c)
        if torque_tip_ned is None:
            torque_tip = None
        else:
            a, b, c = floats(torque_tip_ned)
            torque_tip = (r0 * a + r3 * b + r6 * c, r1 * a + r4 * b + r7 * c, r2 * a + r5 * b + r8 * c)
        thr = floats(rotor_thrusts)
        if len(thr) != len(self._W_rotor):
            raise ValueError(f"rotor_thrusts: expected {len(self._W_rotor)} values, got {len(thr)}")
        t0, t1, t2 = floats(joint_torques)
        # Rotor wrench (force FRD, torque about the CoM, FRD): W f.
        w0 = w1 = w2 = w3 = w4 = w5 = 0.0
        for (a0, a1, a2, a3, a4, a5), f in zip(self._W_rotor, thr):
            w0 += a0 * f
            w1 += a1 * f
            w2 += a2 * f
            w3 += a3 * f
            w4 += a4 * f
            w5 += a5 * f
        b0, b1, b2, b3, b4, b5, b6, b7, b8 = self._bias(xl, f_tip, torque_tip)
        d = self.damping
        rhs = (
            w0 - b0,
            w1 - b1,
            w2 - b2,
            w3 - b3,
            w4 - b4,
            w5 - b5,
            t0 - d * xl[16] - b6,
            t1 - d * xl[17] - b7,
            t2 - d * xl[18] - b8,
        )
        M = np.array(self._mass_flat(xl[13:16])).reshape(9, 9)
        return np.linalg.solve(M, np.array(rhs))

    def accelerations(self, x, rotor_thrusts, joint_torques, f_tip_ned=None, torque_tip_ned=None) -> np.ndarray:
        """Generalized accelerations ``u = [s_frd, omegadot_frd, qddot]`` (9,)."""
        xl = _state_floats(x)
        return self._accelerations(xl, rotmat9(*xl[6:10]), rotor_thrusts, joint_torques, f_tip_ned, torque_tip_ned)

    def derivatives(self, x, rotor_thrusts, joint_torques, f_tip_ned=None, torque_tip_ned=None) -> np.ndarray:
        """State derivative ``xdot`` (19,) for per-rotor thrusts (N, along -z FRD each),
        joint torques (N m) and a wrench the environment applies at the tool point (NED:
        ``f_tip_ned`` N, ``torque_tip_ned`` N m)."""
        xl = _state_floats(x)
        R = rotmat9(*xl[6:10])
        u = self._accelerations(xl, R, rotor_thrusts, joint_torques, f_tip_ned, torque_tip_ned).tolist()
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = R
        s0, s1, s2 = u[0], u[1], u[2]
        w, qx, qy, qz = xl[6:10]
        ox, oy, oz = xl[10:13]
        g = self.gravity
        return np.array(
            (
                xl[3],
                xl[4],
                xl[5],
                r0 * s0 + r1 * s1 + r2 * s2,
                r3 * s0 + r4 * s1 + r5 * s2,
                r6 * s0 + r7 * s1 + r8 * s2 + g,
                0.5 * (-qx * ox - qy * oy - qz * oz),
                0.5 * (w * ox + qy * oz - qz * oy),
                0.5 * (w * oy - qx * oz + qz * ox),
                0.5 * (w * oz + qx * oy - qy * ox),
                u[3],
                u[4],
                u[5],
                xl[16],
                xl[17],
                xl[18],
                u[6],
                u[7],
                u[8],
            )
        )

    def rk4_step(self, x, dt: float, rotor_thrusts, joint_torques, f_tip_ned=None, torque_tip_ned=None) -> np.ndarray:
        """One classical RK4 step with inputs held over ``dt``; the quaternion is renormalised."""
        x = np.asarray(x, dtype=float)
        args = (rotor_thrusts, joint_torques, f_tip_ned, torque_tip_ned)
        k1 = self.derivatives(x, *args)
        k2 = self.derivatives(x + 0.5 * dt * k1, *args)
        k3 = self.derivatives(x + 0.5 * dt * k2, *args)
        k4 = self.derivatives(x + dt * k3, *args)
        out = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        qn = out[6:10]
        out[6:10] = qn / math.sqrt(float(qn @ qn))
        return out

    # ------------------------------------------------------------------------------
    # Conserved quantities (for tests and diagnostics)
    # ------------------------------------------------------------------------------
    def _bodies(self, x):
        """Per body (vehicle, links 1..3): mass, inertia in NED, CoM position and velocity
        (NED), angular velocity (NED)."""
        x = np.asarray(x, dtype=float)
        R = quat_to_rotmat(x[6:10])
        p, v, omega = x[0:3], x[3:6], x[10:13]
        q, qdot = x[13:16], x[16:19]
        bodies = [(self.mass, R @ self.J @ R.T, p.copy(), v.copy(), R @ omega)]
        Rs, os = self.arm.frames(q)
        w_rel = np.zeros(3)
        for i in range(3):
            z = [Rs[j][:, 2] for j in range(i + 1)]
            c = os[i] + Rs[i] @ np.asarray(self.params.arm.links[i].com)
            c_dot_rel = sum(np.cross(z[j], c - os[j]) * qdot[j] for j in range(i + 1))
            w_rel = w_rel + z[i] * qdot[i]
            w_frd = omega + w_rel
            v_frd = np.cross(omega, c) + c_dot_rel
            Ib = Rs[i] @ np.asarray(self.params.arm.links[i].inertia) @ Rs[i].T
            bodies.append((self.arm._m[i], R @ Ib @ R.T, p + R @ c, v + R @ v_frd, R @ w_frd))
        return bodies

    def momentum(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Total linear momentum (kg m/s, NED) and angular momentum about the NED origin."""
        L = np.zeros(3)
        H = np.zeros(3)
        for m, I_ned, c, v, w in self._bodies(x):
            L += m * v
            H += I_ned @ w + m * np.cross(c, v)
        # The servo rotors' spin (armature) is not a body here; with armature 0 this is exact.
        return L, H

    def energy(self, x) -> float:
        """Kinetic plus gravitational potential energy (J), NED (height is -z)."""
        E = 0.0
        for m, I_ned, c, v, w in self._bodies(x):
            E += 0.5 * m * float(v @ v) + 0.5 * float(w @ I_ned @ w) - m * self.gravity * float(c[2])
        qdot = np.asarray(x[16:19], dtype=float)
        E += 0.5 * self.armature * float(qdot @ qdot)
        return E
