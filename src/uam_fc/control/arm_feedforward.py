"""The RNEA-predicted wrench of the arm on the vehicle (Eqs. 3-4 with the vehicle's motion).

The torque is the whole RNEA torque about the vehicle CoM. The force leaves out the arm's
reaction to the vehicle's own linear acceleration, ``-m_arm s`` (``s`` the specific force):
the position law already carries it through the total mass, at once, while the RNEA could
only give it from the low-passed accelerometer, a lagged and noisy acceleration feedback on
a fifth of the mass. What is left is what the arm does beyond a rigid point mass at the
CoM: its joint motion, the rotation terms of its offset CoM, and the measured tip force.

While pressing, the tip force's yaw moment is left out (the torque KF takes it): the
in-plane force of a tool held by friction swings at the stick-slip of the contact, and fed
forward it drives the yaw loop into saturation with the KF fighting it. Its roll/pitch
moment and its force stay: they carry the contact's weight on the vehicle.

Pure: a function of the arm state, the reference joint acceleration, the vehicle's rate,
attitude and specific force, and the tip force.
"""

from __future__ import annotations

from ..vectors import ZERO3, rotate

__all__ = ["arm_wrench"]


def arm_wrench(
    arm, arm_mass: float, q_arm, qdot_arm, qddot_ref, omega_frd, q_wxyz, specific_force_frd, f_tip_frd, pressing: bool
) -> tuple[list, tuple]:
    """``(tau_ff_frd, f_ff_ned)``: the torque (N m, FRD, about the CoM, a 3-list) and the
    force (N, NED, a 3-tuple) the arm puts on the vehicle beyond a point mass at the CoM.

    ``arm``: the :class:`~uam_fc.model.arm.Arm`; ``f_tip_frd``: the wrist force fed forward
    (None: none); ``pressing``: a contact plane is commanded (the tip force's yaw moment is
    then left out, see the module docstring)."""
    w = arm.inverse_dynamics_tuple(q_arm, qdot_arm, qddot_ref, omega_frd, ZERO3, specific_force_frd, f_tip_frd, None)
    tz = w[8]
    if f_tip_frd is not None and pressing:
        # the wrist force's yaw moment about the CoM, r_x f_y - r_y f_x, is left to the torque KF
        rx, ry, _ = arm.forward_kinematics_tuple(q_arm)
        tz -= rx * f_tip_frd[1] - ry * f_tip_frd[0]
    sf = specific_force_frd
    f_ned = rotate(q_wxyz, w[3] + arm_mass * sf[0], w[4] + arm_mass * sf[1], w[5] + arm_mass * sf[2])
    return [w[6], w[7], tz], f_ned
