"""Joint setpoints for a tool target: IK with graceful workspace edges, rate and acceleration
limits, and the joint trim.

Per arm tick, for a tool target ``x`` (FRD, from the vehicle CoM) moving at ``x_dot``:

1. ``q_goal = IK(x, seed)`` with the seed the last setpoint (the measured joints at first).
   A target out of reach is pulled towards the shoulder (the joint-2 axis point) until the
   IK solves, to ``(1 - workspace_margin)`` of the reach, then 0.9 and 0.75 of that; if none
   solves the arm holds (``ik_limited``). The IK is a pure function of (target, seed): a
   repeat of the last inputs (a held target with the setpoint settled, most arm ticks of a
   hover) reuses its result.
2. ``q_dot_ff = J(q_goal)^-1 x_dot``, dropped if any joint would exceed ``max_joint_speed``.
3. The setpoint steps towards ``q_goal`` by at most ``max_joint_speed dt`` per joint; once it
   is within one step it follows ``q_dot_ff``. ``qddot_ref`` is the step's acceleration,
   clamped to ``max_joint_accel`` (the arm feedforward's joint acceleration).
4. :class:`~uam_fc.control.joint_trim.JointTrim` integrates what the servos miss of the last
   setpoint (once per new arm sample; while pressing, only the in-plane part: the force
   loop owns the normal) and adds it to the command.

Pure: the state is the last setpoint, its rate and acceleration, the IK memo and the trim.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.arm import Unreachable
from ..vectors import floats, mtv, mv, norm3, same_floats, solve3
from .joint_trim import JointTrim

__all__ = ["ArmSetpoint"]

_ZERO3 = (0.0, 0.0, 0.0)


class ArmSetpoint:
    """See the module docstring. ``arm``: the :class:`~uam_fc.model.arm.Arm` model; ``params``:
    the controller's ``arm`` section (:class:`ArmControlParams`).

    Read-only state: ``q_sp``, ``qdot_sp`` (the last setpoint, floats; ``q_sp`` None before
    the first), ``qddot_ref``, ``ik_limited``.
    """

    def __init__(self, arm, params) -> None:
        self.arm = arm
        self.params = params
        _, origins = arm.frames(np.zeros(3))
        self.shoulder_frd = tuple(origins[1].tolist())
        joints, tool = arm.params.joints, arm.params.tool
        self.reach = float(joints[2].a + math.hypot(tool[0], tool[1]))
        self.trim = JointTrim(params.joint_trim_rate, params.joint_trim_max)
        self.reset()

    def set_params(self, params) -> None:
        self.params = params
        self.trim.set_params(params.joint_trim_rate, params.joint_trim_max)
        self._ik_memo = None  # its result depends on workspace_margin

    def reset(self) -> None:
        self.trim.reset()
        self.q_sp: list | None = None
        self.qdot_sp = [0.0, 0.0, 0.0]
        self.qddot_ref = [0.0, 0.0, 0.0]
        self.ik_limited = False
        self._ik_memo = None  # (target, seed, result) of the last IK
        self._trim_t_s = None  # time of the arm sample the trim last integrated

    def update(self, target_frd, v_target_frd, q_meas, t_meas_s: float, R, normal_ned, dt: float) -> tuple:
        """One arm tick: ``(q_cmd, qdot_sp)``, two lists of floats.

        ``target_frd``/``v_target_frd``: the tool target and its velocity (FRD; target None:
        hold the last setpoint). ``q_meas``/``t_meas_s``: the newest arm sample and its time.
        ``R``: the vehicle's rotation (row-major 9-tuple), ``normal_ned``: the pressed plane's
        normal (None: not pressing) - both only for the trim's in-plane miss.
        """
        p = self.params
        seed = self.q_sp if self.q_sp is not None else floats(q_meas)
        vmax = p.max_joint_speed
        if target_frd is None:
            q_goal = seed
            qdot_ff = _ZERO3
        else:
            q_goal, self.ik_limited = self.solve_ik(target_frd, seed)
            qdot_ff = solve3(self.arm.jacobian_tuple(q_goal), v_target_frd)
            if qdot_ff is None or not (abs(qdot_ff[0]) <= vmax and abs(qdot_ff[1]) <= vmax and abs(qdot_ff[2]) <= vmax):
                qdot_ff = _ZERO3
        # Rate limit towards the goal.
        lim = vmax * dt
        d0, d1, d2 = q_goal[0] - seed[0], q_goal[1] - seed[1], q_goal[2] - seed[2]
        st0, st1, st2 = min(max(d0, -lim), lim), min(max(d1, -lim), lim), min(max(d2, -lim), lim)
        q_new = [seed[0] + st0, seed[1] + st1, seed[2] + st2]
        qdot_new = [st0 / dt, st1 / dt, st2 / dt] if dt > 0 else [0.0, 0.0, 0.0]
        if target_frd is not None and abs(d0) <= lim and abs(d1) <= lim and abs(d2) <= lim:
            qdot_new = list(qdot_ff)
        if dt > 0:
            amax = p.max_joint_accel
            qs = self.qdot_sp
            self.qddot_ref = [min(max((qdot_new[i] - qs[i]) / dt, -amax), amax) for i in range(3)]
        else:
            self.qddot_ref = [0.0, 0.0, 0.0]
        trim = self.trim
        if trim.rate > 0.0 and self.q_sp is not None and t_meas_s != self._trim_t_s:
            # once per new arm sample: a stale one (the arm link lost) says nothing new
            trim.update(self.servo_miss(q_meas, R, normal_ned), dt)
            self._trim_t_s = t_meas_s
        self.q_sp = q_new
        self.qdot_sp = qdot_new
        q_cmd = trim.apply(q_new) if trim.rate > 0.0 else q_new
        return q_cmd, qdot_new

    def servo_miss(self, q_meas, R, normal_ned) -> list:
        """What the servos missed of the last setpoint, ``q_sp - q_meas`` (rad); while pressing,
        without its part along the plane normal, which the force loop owns."""
        qm = floats(q_meas)
        qs = self.q_sp
        miss = [qs[0] - qm[0], qs[1] - qm[1], qs[2] - qm[2]]
        if normal_ned is None:
            return miss
        J = self.arm.jacobian_tuple(qm)
        dx, dy, dz = mv(J, *miss)  # the tool's miss, FRD
        nx, ny, nz = mtv(R, *floats(normal_ned))
        k = dx * nx + dy * ny + dz * nz
        inplane = solve3(J, (dx - k * nx, dy - k * ny, dz - k * nz))
        return [0.0, 0.0, 0.0] if inplane is None else list(inplane)

    def solve_ik(self, target_frd, seed) -> tuple[tuple, bool]:
        """IK with graceful workspace edges (see the module docstring), memoized."""
        target, seed = tuple(target_frd), tuple(seed)
        memo = self._ik_memo
        if memo is not None and same_floats(target, memo[0]) and same_floats(seed, memo[1]):
            return memo[2]
        result = self._solve_ik_uncached(target, seed)
        self._ik_memo = (target, seed, result)
        return result

    def _solve_ik_uncached(self, target_frd: tuple, seed: tuple) -> tuple[tuple, bool]:
        arm = self.arm
        try:
            return arm.inverse_kinematics_tuple(target_frd, seed), False
        except Unreachable:
            pass
        sx, sy, sz = self.shoulder_frd
        dx, dy, dz = target_frd[0] - sx, target_frd[1] - sy, target_frd[2] - sz
        r = norm3((dx, dy, dz))
        reach = self.reach * (1.0 - self.params.workspace_margin)
        if r > 1e-9:
            for scale in (reach / r, 0.9 * reach / r, 0.75 * reach / r):
                k = min(1.0, scale)
                try:
                    return arm.inverse_kinematics_tuple((sx + dx * k, sy + dy * k, sz + dz * k), seed), True
                except Unreachable:
                    continue
        return seed, True
