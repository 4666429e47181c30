"""Quadrotor rigid body, Eqs. 1-2 of the thesis, with the arm's wrench as an input.

State ``x`` (13,): ``[p_ned(3), v_ned(3), q_wxyz(4), omega_frd(3)]`` of the vehicle CoM.

    p_dot = v                                                      (Eq. 1)
    v_dot = g_ned + R_ned_frd (F_thrust_frd + F_arm_frd) / m        (Eq. 1; thesis: C^T = R)
    q_dot = q * (0, omega) / 2
    J omega_dot = -omega x J omega + T + T_arm                      (Eq. 2)

The thesis writes the thrust as ``F = (0, 0, F_T)`` with ``-C^T F``: in FRD the rotors push
along -z, so ``F_thrust_frd = (0, 0, -F_T)``. Its ``F_arm`` is an acceleration; here the arm
wrench is a force (N) and torque (N m, about the CoM), both FRD, as
:meth:`uam_fc.model.arm.Arm.inverse_dynamics` returns them.

This is the controller's nominal model; the plant uses :mod:`uam_fc.model.coupled`.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import VehicleParams
from ..geometry import quat_to_rotmat

__all__ = ["QuadrotorModel"]


class QuadrotorModel:
    """Eqs. 1-2 for a body of mass ``params.mass`` and inertia ``params.inertia``."""

    def __init__(self, params: VehicleParams, mass: float | None = None):
        self.mass = float(params.mass if mass is None else mass)
        self.J = np.asarray(params.inertia, dtype=float)
        self.J_inv = np.linalg.inv(self.J)
        self.g_ned = np.array((0.0, 0.0, params.gravity))

    def derivatives(self, x, thrust: float, torque_frd, f_arm_frd=None, tau_arm_frd=None) -> np.ndarray:
        """``xdot`` (13,) for collective thrust ``thrust`` (N, >= 0 pushes along -z FRD),
        rotor torque ``torque_frd`` (N m) and the arm's wrench on the body (FRD)."""
        x = np.asarray(x, dtype=float)
        q = x[6:10]
        w = x[10:13]
        R = quat_to_rotmat(q)
        force = np.array((0.0, 0.0, -float(thrust)))
        torque = np.asarray(torque_frd, dtype=float).copy()
        if f_arm_frd is not None:
            force = force + np.asarray(f_arm_frd, dtype=float)
        if tau_arm_frd is not None:
            torque = torque + np.asarray(tau_arm_frd, dtype=float)
        xdot = np.empty(13)
        xdot[0:3] = x[3:6]
        xdot[3:6] = self.g_ned + (R @ force) / self.mass
        qw, qx, qy, qz = q
        ox, oy, oz = w
        xdot[6:10] = (
            0.5 * (-qx * ox - qy * oy - qz * oz),
            0.5 * (qw * ox + qy * oz - qz * oy),
            0.5 * (qw * oy - qx * oz + qz * ox),
            0.5 * (qw * oz + qx * oy - qy * ox),
        )
        xdot[10:13] = self.J_inv @ (torque - np.cross(w, self.J @ w))
        return xdot

    def rk4_step(self, x, dt: float, *inputs) -> np.ndarray:
        """One RK4 step with inputs held; the quaternion is renormalised."""
        x = np.asarray(x, dtype=float)
        k1 = self.derivatives(x, *inputs)
        k2 = self.derivatives(x + 0.5 * dt * k1, *inputs)
        k3 = self.derivatives(x + 0.5 * dt * k2, *inputs)
        k4 = self.derivatives(x + dt * k3, *inputs)
        out = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        out[6:10] /= math.sqrt(float(out[6:10] @ out[6:10]))
        return out
