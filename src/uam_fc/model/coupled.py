"""The vehicle and arm as one floating-base multibody: the plant's truth model.

State ``x`` (19,): ``[p_ned(3), v_ned(3), q_wxyz(4), omega_frd(3), q_arm(3), qd_arm(3)]``,
with ``p_ned``, ``v_ned`` of the vehicle body's CoM (the quadrotor without the arm).

The equations of motion come from the arm's recursive Newton-Euler (Eqs. 3-4) together
with the vehicle's Newton-Euler equations (Eqs. 1-2): the generalized accelerations
``u = [s_frd, omegadot_frd, qdd]`` (``s_frd`` the vehicle CoM's specific force, i.e.
inertial acceleration minus gravity, in FRD) enter the inverse dynamics linearly, so

    ID(x, u) = M(x) u + b(x)

where ``b`` is the full RNEA at ``u = 0`` and the columns of the mass matrix ``M`` are the
acceleration-only RNEA for unit accelerations (evaluated for all nine columns at once).
Nothing here is a second, hand-derived model.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import VehicleParams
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


def _skew(v) -> np.ndarray:
    x, y, z = v
    return np.array(((0.0, -z, y), (z, 0.0, -x), (-y, x, 0.0)))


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
        # Constant pieces of the acceleration-only RNEA, as numpy matrices.
        arm = self.arm
        self._SP = [_skew(P) for P in arm._P]
        self._Sc = [_skew(c) for c in arm._c]
        self._Stool = _skew(arm._tool)
        self._I = [np.asarray(lk.inertia, dtype=float) for lk in params.arm.links]
        self._Rb0 = np.asarray(params.arm.R_frd_0, dtype=float)
        self._Sm = _skew(params.arm.mount_position)
        self._M_vehicle = np.zeros((9, 9))
        self._M_vehicle[0:3, 0:3] = self.mass * np.eye(3)
        self._M_vehicle[3:6, 3:6] = self.J
        self._M_vehicle[6:9, 6:9] = self.armature * np.eye(3)
        # Unit accelerations: columns of the 9x9 identity, split per input.
        eye = np.eye(9)
        self._U_s, self._U_wd, self._U_qdd = eye[0:3], eye[3:6], eye[6:9]

    # ------------------------------------------------------------------------------
    def mass_matrix(self, q_arm) -> np.ndarray:
        """Mass matrix M (9, 9) for ``u = [s_frd, omegadot_frd, qdd]`` at joint angles ``q_arm``.

        Rows: force (FRD) and torque about the vehicle CoM (FRD) the body needs, then joint
        torques. Evaluates the acceleration-only RNEA (no velocity, no gravity) for the nine
        unit accelerations at once.
        """
        arm = self.arm
        q = [float(v) for v in q_arm]
        Rs = [np.array(arm._rot(i, q[i] + arm._offset[i])).reshape(3, 3) for i in range(3)]
        Rb0T = self._Rb0.T
        # Frame 0: angular acceleration and mount-point acceleration for each column (3, 9).
        wd = Rb0T @ self._U_wd
        vd = Rb0T @ (self._U_s - self._Sm @ self._U_wd)
        Fs, Ns = [], []
        for i in range(3):
            RT = Rs[i].T
            vd = RT @ (vd - self._SP[i] @ wd)
            wd = RT @ wd
            wd[2] += self._U_qdd[i]
            Fs.append(arm._m[i] * (vd - self._Sc[i] @ wd))
            Ns.append(self._I[i] @ wd)
        f = np.zeros((3, 9))
        n = np.zeros((3, 9))
        tau = np.empty((3, 9))
        R_next = np.eye(3)
        S_next = self._Stool
        for i in (2, 1, 0):
            g = R_next @ f
            n = Ns[i] + R_next @ n + self._Sc[i] @ Fs[i] + S_next @ g
            f = g + Fs[i]
            tau[i] = n[2]
            R_next = Rs[i]
            S_next = self._SP[i]
        # Wrench the vehicle applies to link 1 -> frame 0 -> FRD about the vehicle CoM.
        g = Rs[0] @ f
        h = Rs[0] @ n + self._SP[0] @ g
        F_frd = self._Rb0 @ g
        T_frd = self._Rb0 @ h + self._Sm @ F_frd
        M = self._M_vehicle.copy()
        M[0:3] += F_frd
        M[3:6] += T_frd
        M[6:9] += tau
        return M

    def bias(self, x, f_tip_frd=None, n_tip_frd=None):
        """Velocity and external-wrench terms: (force, torque, joint torques) at ``u = 0``."""
        omega = x[10:13]
        wrench = self.arm._rnea(x[13:16], x[16:19], (0.0, 0.0, 0.0), omega, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), f_tip_frd, n_tip_frd)
        tau, f_arm, t_arm = wrench
        # Vehicle: m s (s linear in u) ; J omegadot + omega x J omega ; the arm pulls on it
        # with (f_arm, t_arm), which the body's balance must supply: minus that.
        Jw = self.J @ omega
        gyro = np.cross(omega, Jw)
        b = np.empty(9)
        b[0:3] = (-f_arm[0], -f_arm[1], -f_arm[2])
        b[3:6] = gyro - np.array(t_arm)
        b[6:9] = tau
        return b

    def accelerations(self, x, rotor_thrusts, joint_torques, f_tip_ned=None, n_tip_ned=None) -> np.ndarray:
        """Generalized accelerations ``u = [s_frd, omegadot_frd, qdd]`` (9,)."""
        from ..geometry import quat_to_rotmat

        R = quat_to_rotmat(x[6:10])
        f_tip = None if f_tip_ned is None else R.T @ np.asarray(f_tip_ned, dtype=float)
        n_tip = None if n_tip_ned is None else R.T @ np.asarray(n_tip_ned, dtype=float)
        force_frd, torque_frd = self.mixer.wrench(rotor_thrusts)
        rhs = np.empty(9)
        rhs[0:3] = force_frd
        rhs[3:6] = torque_frd
        rhs[6:9] = np.asarray(joint_torques, dtype=float) - self.damping * np.asarray(x[16:19], dtype=float)
        M = self.mass_matrix(x[13:16])
        b = self.bias(x, f_tip, n_tip)
        return np.linalg.solve(M, rhs - b)

    def derivatives(self, x, rotor_thrusts, joint_torques, f_tip_ned=None, n_tip_ned=None) -> np.ndarray:
        """State derivative ``xdot`` (19,) for per-rotor thrusts (N, along -z FRD each),
        joint torques (N m) and a wrench the environment applies at the tool point (NED:
        ``f_tip_ned`` N, ``n_tip_ned`` N m)."""
        from ..geometry import quat_to_rotmat

        x = np.asarray(x, dtype=float)
        u = self.accelerations(x, rotor_thrusts, joint_torques, f_tip_ned, n_tip_ned)
        R = quat_to_rotmat(x[6:10])
        xdot = np.empty(STATE_SIZE)
        xdot[0:3] = x[3:6]
        xdot[3:6] = R @ u[0:3] + self.g_ned
        w, qx, qy, qz = x[6:10]
        ox, oy, oz = x[10:13]
        xdot[6:10] = (
            0.5 * (-qx * ox - qy * oy - qz * oz),
            0.5 * (w * ox + qy * oz - qz * oy),
            0.5 * (w * oy - qx * oz + qz * ox),
            0.5 * (w * oz + qx * oy - qy * ox),
        )
        xdot[10:13] = u[3:6]
        xdot[13:16] = x[16:19]
        xdot[16:19] = u[6:9]
        return xdot

    def rk4_step(self, x, dt: float, rotor_thrusts, joint_torques, f_tip_ned=None, n_tip_ned=None) -> np.ndarray:
        """One classical RK4 step with inputs held over ``dt``; the quaternion is renormalised."""
        x = np.asarray(x, dtype=float)
        args = (rotor_thrusts, joint_torques, f_tip_ned, n_tip_ned)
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
        from ..geometry import quat_to_rotmat

        x = np.asarray(x, dtype=float)
        R = quat_to_rotmat(x[6:10])
        p, v, omega = x[0:3], x[3:6], x[10:13]
        q, qd = x[13:16], x[16:19]
        bodies = [(self.mass, R @ self.J @ R.T, p.copy(), v.copy(), R @ omega)]
        Rs, os = self.arm.frames(q)
        w_rel = np.zeros(3)
        for i in range(3):
            z = [Rs[j][:, 2] for j in range(i + 1)]
            c = os[i] + Rs[i] @ np.asarray(self.params.arm.links[i].com)
            c_dot_rel = sum(np.cross(z[j], c - os[j]) * qd[j] for j in range(i + 1))
            w_rel = w_rel + z[i] * qd[i]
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
        qd = np.asarray(x[16:19], dtype=float)
        E += 0.5 * self.armature * float(qd @ qd)
        return E
