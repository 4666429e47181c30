"""The true reading of the plant's wrist force/torque sensor: the arm model that carries only the
tool beyond the sensor (:func:`wrist_model`) and the wrench that tool exerts on the wrist over
a step (:func:`wrist_truth`), computed by that arm's RNEA from the plant's truth.

Frames and units as in :mod:`uam_sitl.plant`: NED world, FRD body, quaternions ``[w, x, y, z]``,
rotation matrices row-major 9-tuples, SI units.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from uam_fc.config import LinkParams, VehicleParams
from uam_fc.model.arm import Arm

__all__ = ["wrist_model", "wrist_truth"]


def wrist_model(tvp: VehicleParams, sensors) -> tuple:
    """``(Arm, sensor position in frame 3)`` of the plant's wrist F/T model: the arm of ``tvp``
    with links 1 and 2 massless and link 3 the tool beyond the sensor (``arm.wrist``: its mass
    with ``sensors.force_tool_load``, else massless). Without ``arm.wrist`` the sensor sits at
    the tool point and the tool is massless: there is no tool load to read."""
    arm = tvp.arm
    wrist = arm.wrist
    if wrist is None:
        tool = LinkParams(mass=0.0, com=np.asarray(arm.tool, dtype=float), inertia=np.zeros((3, 3)))
        s = tuple(float(v) for v in arm.tool)
    else:
        m = float(wrist.tool_mass) if sensors.force_tool_load else 0.0
        I = np.asarray(wrist.tool_inertia, dtype=float) if sensors.force_tool_load else np.zeros((3, 3))
        tool = LinkParams(mass=m, com=np.asarray(wrist.tool_com, dtype=float), inertia=I)
        s = tuple(float(v) for v in wrist.sensor_position)
    massless = tuple(dataclasses.replace(lk, mass=0.0, inertia=np.zeros((3, 3))) for lk in arm.links[:2])
    return Arm(dataclasses.replace(arm, links=massless + (tool,))), s


def wrist_truth(arm: Arm, sensor_position_3, force_torque: bool, g: float, x0, x1, R0, R1, wrench, h: float) -> tuple:
    """The true wrist F/T reading over the step from ``x0`` to ``x1`` (19 floats each, their
    R_ned_frd ``R0``, ``R1``) with the environment's ``wrench`` held over it:
    ``(f_frd, tau_frd or None, R_frd_3)``.

    ``f_frd`` (N, FRD) = ``F_env + m_tool (g - a_tool_com)``, the force the tool exerts on
    the wrist; ``tau_frd`` (N m, FRD, about the sensor origin) its moment, with the tool's
    ``I_c omega_dot + omega x I_c omega``; ``R_frd_3`` (row-major 9 floats) the sensor's axes.
    Computed by the RNEA of ``arm``, the plant's arm with links 1 and 2 massless and link 3 the
    tool alone (:func:`wrist_model`): the wrench it exerts on the vehicle is what crosses the wrist.
    The base and joint motion: state at the step's end, rates' finite differences over the
    ``h`` s since the previous wrist sample (``omega_dot``, ``qddot``, ``a``: the reading's
    mean over its sample period, to first order); the environment's wrench is rotated into
    FRD at the step's start (``R0``), as the force-only reading always was.

    ``sensor_position_3``: the sensor origin in frame 3 (:func:`wrist_model`);
    ``force_torque``: the sensor reads a torque too (else ``tau_frd`` is None); ``g`` (m/s^2):
    gravity.
    """
    inv_dt = 1.0 / h
    ax = (x1[3] - x0[3]) * inv_dt
    ay = (x1[4] - x0[4]) * inv_dt
    az = (x1[5] - x0[5]) * inv_dt - g
    Rn = R1
    sf = (
        Rn[0] * ax + Rn[3] * ay + Rn[6] * az,
        Rn[1] * ax + Rn[4] * ay + Rn[7] * az,
        Rn[2] * ax + Rn[5] * ay + Rn[8] * az,
    )
    w = (x1[10], x1[11], x1[12])
    wd = ((x1[10] - x0[10]) * inv_dt, (x1[11] - x0[11]) * inv_dt, (x1[12] - x0[12]) * inv_dt)
    q = (x1[13], x1[14], x1[15])
    qdot = (x1[16], x1[17], x1[18])
    qddot = ((x1[16] - x0[16]) * inv_dt, (x1[17] - x0[17]) * inv_dt, (x1[18] - x0[18]) * inv_dt)
    R = R0
    fx, fy, fz = wrench.force_tip_ned_n
    f_env = (
        R[0] * fx + R[3] * fy + R[6] * fz,
        R[1] * fx + R[4] * fy + R[7] * fz,
        R[2] * fx + R[5] * fy + R[8] * fz,
    )
    tx, ty, tz = wrench.torque_tip_ned_nm
    t_env = (
        R[0] * tx + R[3] * ty + R[6] * tz,
        R[1] * tx + R[4] * ty + R[7] * tz,
        R[2] * tx + R[5] * ty + R[8] * tz,
    )
    r = arm.inverse_dynamics_tuple(q, qdot, qddot, w, wd, sf, f_env, t_env)
    f = (r[3], r[4], r[5])
    Rs, os = arm.frames(q)
    R3 = tuple(Rs[2].reshape(9).tolist())
    if not force_torque:
        return f, None, R3
    sx, sy, sz = sensor_position_3
    o = os[2].tolist()
    # sensor origin (FRD, from the CoM); moment about it = moment about the CoM - r_s x f
    rx = o[0] + R3[0] * sx + R3[1] * sy + R3[2] * sz
    ry = o[1] + R3[3] * sx + R3[4] * sy + R3[5] * sz
    rz = o[2] + R3[6] * sx + R3[7] * sy + R3[8] * sz
    tau = (r[6] - (ry * f[2] - rz * f[1]), r[7] - (rz * f[0] - rx * f[2]), r[8] - (rx * f[1] - ry * f[0]))
    return f, tau, R3
