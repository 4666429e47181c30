"""Independent reference models for the tests: Pinocchio and MuJoCo built from the YAML.

These are built from the raw link parameters (DH rows, masses, inertias) with each
library's own kinematics, so they share nothing with ``uam_fc.model`` but the numbers.
"""

from __future__ import annotations

import numpy as np

from uam_fc.config import VehicleParams


def dh_placement(alpha: float, a: float, d: float, theta_offset: float):
    """Fixed part of joint i's transform and the offset: Rx(alpha) Tx(a) Rz(offset) Tz(d)."""
    import pinocchio as pin

    ca, sa = np.cos(alpha), np.sin(alpha)
    Rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    co, so = np.cos(theta_offset), np.sin(theta_offset)
    Rz = np.array([[co, -so, 0], [so, co, 0], [0, 0, 1]])
    R = Rx @ Rz
    p = np.array([a, 0.0, 0.0]) + Rx @ np.array([0.0, 0.0, d])
    # Pinocchio's revolute joint rotates about the child's z after this placement; the
    # Tz(d) commutes with Rz(theta), so the joint origin can sit at the translated point.
    return pin.SE3(R, p)


def pinocchio_model(vp: VehicleParams, floating: bool, vehicle_inertia: bool = False):
    """Pinocchio model of the arm on a free-flyer (or fixed) base at the vehicle CoM.

    With ``vehicle_inertia=False`` the base body carries no inertia, so the base wrench that
    ``rnea`` returns is exactly what the vehicle applies to the arm.
    """
    import pinocchio as pin

    model = pin.Model()
    model.gravity.linear = np.array([0.0, 0.0, vp.gravity])  # world = NED
    parent = 0
    if floating:
        parent = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
        if vehicle_inertia:
            model.appendBodyToJoint(
                parent, pin.Inertia(vp.mass, np.zeros(3), np.asarray(vp.inertia)), pin.SE3.Identity()
            )
    arm = vp.arm
    from uam_fc.geometry import rpy_to_rotmat

    mount = pin.SE3(rpy_to_rotmat(arm.mount_rpy), np.asarray(arm.mount_position, dtype=float))
    placement = mount
    for i, (j, lk) in enumerate(zip(arm.joints, arm.links)):
        jp = placement * dh_placement(j.alpha, j.a, j.d, j.theta_offset)
        jid = model.addJoint(parent, pin.JointModelRZ(), jp, f"joint{i + 1}")
        model.appendBodyToJoint(
            jid, pin.Inertia(lk.mass, np.asarray(lk.com), np.asarray(lk.inertia)), pin.SE3.Identity()
        )
        parent = jid
        placement = pin.SE3.Identity()
    tool = model.addFrame(
        pin.Frame("tool", parent, 0, pin.SE3(np.eye(3), np.asarray(arm.tool, dtype=float)), pin.FrameType.OP_FRAME)
    )
    return model, tool
