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

The model is assembled from three parts of one job each: the constants and forward
kinematics (:mod:`~uam_fc.model.arm_kinematics`), the analytic inverse kinematics
(:mod:`~uam_fc.model.arm_ik`) and the recursive Newton-Euler dynamics
(:mod:`~uam_fc.model.arm_dynamics`). Each method keeps its own body; the parts only share the
constants set at construction.
"""

from __future__ import annotations

from ..config import ArmParams
from .arm_dynamics import ArmDynamics, ArmWrench
from .arm_ik import ArmInverseKinematics, Unreachable
from .arm_kinematics import ArmKinematics

__all__ = ["Arm", "ArmWrench", "Unreachable"]


class Arm(ArmKinematics, ArmInverseKinematics, ArmDynamics):
    """Kinematic and dynamic model of the arm (built once, then reused; no state but a
    one-entry memo of the kinematic chain, invisible in the results)."""

    def __init__(self, params: ArmParams):
        ArmKinematics.__init__(self, params)
        self._init_dynamics()
        self._init_ik()
