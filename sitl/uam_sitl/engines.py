"""The plant's integrators: MuJoCo and classical RK4, behind one :class:`Engine` interface.

An engine owns the multibody state and advances it one step ``dt`` with every input held
over the step: rotor thrusts (N), joint torques (N m) and the environment's
:class:`~uam_sitl.environment.EnvironmentWrench`. It also gives the tool kinematics the
contact model needs, from its own model, so contact and integration see the same arm.

- :class:`MujocoEngine` steps the MJCF model of :func:`uam_sitl.mjcf.build_mjcf` with
  MuJoCo's integrator (RK4 by default): servo torques and rotor thrusts as actuator
  controls, the body wrench as ``xfrc_applied``, the tip wrench through ``mj_applyFT``.
- :class:`Rk4Engine` integrates :class:`uam_fc.model.coupled.CoupledModel`'s equations
  with classical RK4 (same inputs, plus the body wrench), renormalising the quaternion.

Payloads (:class:`~uam_sitl.world.Payload`, given at construction) are attached to link 3
only while the plant says they are held (:meth:`Engine.set_payloads`): MuJoCo sets the
mass and inertia of the payload bodies of the MJCF (zero when not held) and recomputes its
model constants; RK4 switches to a :class:`~uam_fc.model.coupled.CoupledModel` whose link 3
is combined with the held payloads (:func:`uam_sitl.vehicle_truth.with_payloads`).

State: the 19 values ``[p_ned, v_ned, q_wxyz, omega_frd, q_arm, qdot_arm]`` (SI, NED world,
FRD body at the vehicle CoM). Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from uam_fc.config import VehicleParams
from uam_fc.geometry import rotmat9
from uam_fc.model.coupled import STATE_SIZE, CoupledModel

from .environment import EnvironmentWrench
from .vehicle_truth import with_payloads

__all__ = ["Engine", "MujocoEngine", "Rk4Engine", "ENGINES", "make_engine"]


class Engine(Protocol):
    """What the plant asks of an integrator."""

    def reset(self, x0: np.ndarray) -> None:
        """Set the state to ``x0`` (19,), at rest inputs, time 0."""

    def state_list(self) -> list:
        """The state as 19 Python floats."""

    def tool_kinematics(self, x: list, R: tuple) -> tuple[tuple, tuple]:
        """Tool point relative to the vehicle CoM (NED, m) and tool velocity (NED, m/s) at
        the current state ``x`` (its :meth:`state_list`), ``R`` its ``R_ned_frd`` (9 floats)."""

    def arm_points(self, x: list, R: tuple) -> tuple:
        """The arm's frame origins 1..3 and the tool point at state ``x`` (``R`` its R_ned_frd),
        each NED relative to the vehicle CoM (m): the ends of the link capsules."""

    def step(self, x: list, thrust_n: list, tau_nm: list, wrench: EnvironmentWrench) -> None:
        """Advance one step from the current state ``x`` with rotor thrusts (4, N), joint
        torques (3, N m) and the environment's wrench held over it."""

    def set_payloads(self, held: tuple) -> None:
        """Attach exactly the payloads with the indices ``held`` (into the engine's payloads,
        ascending) to link 3, from the next step on; the state is kept."""

    @property
    def model_data(self):
        """``(MjModel, MjData)`` for MuJoCo (read-only use, e.g. a viewer), else ``None``."""


class MujocoEngine:
    """MuJoCo on the MJCF of ``vp`` at step ``dt`` (s) with ``integrator`` (``"RK4"``, or
    ``"implicitfast"`` / ``"Euler"`` for speed at some accuracy cost); ``payloads``: bodies
    fixed to link 3, none held until :meth:`set_payloads`."""

    def __init__(self, vp: VehicleParams, dt: float, integrator: str = "RK4", payloads=()):
        import mujoco

        from .mjcf import ACTUATOR_THRUST0, build_mjcf

        self._mj = mujoco
        xml = build_mjcf(vp, timestep=dt, integrator=integrator, joint_limits=False, payloads=payloads)
        self._mjm = m = mujoco.MjModel.from_xml_string(xml)
        self._mjd = d = mujoco.MjData(m)
        # (body id, mass, diagonal inertia) per payload; a scratch MjData for mj_setConst,
        # which overwrites the state of the data it is given.
        self._payloads = tuple(
            (m.body(f"payload{k + 1}").id, float(p.mass), np.asarray(p.inertia, dtype=float).copy())
            for k, p in enumerate(payloads)
        )
        self._const_data = mujoco.MjData(m) if self._payloads else None
        self._held: tuple | None = None
        if self._payloads:
            self.set_payloads(())
        self._vehicle = m.body("vehicle").id
        self._link3 = m.body("link3").id
        self._tool = m.site("tool").id
        self._thrust0 = ACTUATOR_THRUST0
        # The plant clips the servo torque itself; the joint-limit spring adds on top of it,
        # so MuJoCo must not clip the control again (the rk4 engine does not either).
        m.actuator_ctrllimited[:] = 0
        # The plant computes every contact itself (contact planes, ground) and the model has no
        # joint limits, equality constraints or sensors: MuJoCo's collision detection and
        # constraint stage find nothing, four times per RK4 step (~10 % of mj_step). Switched
        # off, the step does the same arithmetic on the same state.
        if m.neq == 0 and m.nsensor == 0 and not m.jnt_limited.any():
            D = mujoco.mjtDisableBit
            m.opt.disableflags |= D.mjDSBL_CONTACT | D.mjDSBL_CONSTRAINT | D.mjDSBL_LIMIT | D.mjDSBL_EQUALITY
        self._jacp = np.zeros((3, m.nv))
        self._f = np.zeros(3)
        self._n = np.zeros(3)
        self._p = np.zeros(3)
        # Servo torques then rotor thrusts fill data.ctrl exactly: one assignment per step.
        self._ctrl_packed = ACTUATOR_THRUST0 == 3 and m.nu == 7
        # MjData's arrays are fixed buffers; each attribute access builds a new numpy view,
        # so the step keeps one view of each.
        self._qpos, self._qvel, self._ctrl = d.qpos, d.qvel, d.ctrl
        self._xfrc, self._qfrc = d.xfrc_applied, d.qfrc_applied
        self._tool_xpos = d.site_xpos[self._tool]  # the tool site's row (a view, like the above)
        links = [m.body(f"link{i + 1}").id for i in range(3)]
        assert links == list(range(links[0], links[0] + 3)), "link bodies are consecutive in the MJCF"
        self._link_xpos = d.xpos[links[0] : links[0] + 3]  # frames 1..3 (a view)
        self._kin_x = None  # the state MuJoCo's kinematics were last computed at, until the next step
        self._qfrc_dirty = False

    @property
    def model_data(self):
        return (self._mjm, self._mjd)

    def reset(self, x0: np.ndarray) -> None:
        d = self._mjd
        d.qpos[0:3] = x0[0:3]
        d.qpos[3:7] = x0[6:10]
        d.qpos[7:10] = x0[13:16]
        d.qvel[0:3] = x0[3:6]
        d.qvel[3:6] = x0[10:13]
        d.qvel[6:9] = x0[16:19]
        d.ctrl[:] = 0.0
        d.xfrc_applied[:] = 0.0
        d.qfrc_applied[:] = 0.0
        d.time = 0.0
        self._mj.mj_forward(self._mjm, d)
        self._xfrc_body = (0.0,) * 6  # what xfrc_applied holds for the vehicle body
        self._qfrc_dirty = False

    def state_list(self) -> list:
        px, py, pz, qw, qx, qy, qz, a1, a2, a3 = self._qpos.tolist()
        vx, vy, vz, wx, wy, wz, r1, r2, r3 = self._qvel.tolist()
        return [px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, a1, a2, a3, r1, r2, r3]

    def tool_kinematics(self, x: list, R: tuple) -> tuple[tuple, tuple]:
        mj, m, d = self._mj, self._mjm, self._mjd
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)
        self._kin_x = x
        p = self._tool_xpos.tolist()
        mj.mj_jacSite(m, d, self._jacp, None, self._tool)
        # ndarray.dot: the same BLAS product as ``@`` without the matmul ufunc's overhead
        v = self._jacp.dot(self._qvel).tolist()
        return (p[0] - x[0], p[1] - x[1], p[2] - x[2]), (v[0], v[1], v[2])

    def arm_points(self, x: list, R: tuple) -> tuple:
        """From MuJoCo's own kinematics of the state (computed here unless the contact's tool
        kinematics just did, at the same state)."""
        if self._kin_x is not x:
            self._mj.mj_kinematics(self._mjm, self._mjd)
            self._kin_x = x
        a = self._link_xpos.ravel().tolist()
        p = self._tool_xpos.tolist()
        px, py, pz = x[0], x[1], x[2]
        return (
            (a[0] - px, a[1] - py, a[2] - pz),
            (a[3] - px, a[4] - py, a[5] - pz),
            (a[6] - px, a[7] - py, a[8] - pz),
            (p[0] - px, p[1] - py, p[2] - pz),
        )

    def set_payloads(self, held: tuple) -> None:
        held = tuple(held)
        if held == self._held:
            return
        m = self._mjm
        for k, (body, mass, inertia) in enumerate(self._payloads):
            on = k in held
            m.body_mass[body] = mass if on else 0.0
            m.body_inertia[body] = inertia if on else 0.0
        # mj_step recomputes the composite inertias from body_mass / body_inertia at every
        # call (mj_comPos, mj_crb); the subtree masses and the other constants derived from
        # them at compile time are refreshed here, so the model is as if compiled with them.
        self._mj.mj_setConst(m, self._const_data)
        self._held = held

    def step(self, x: list, thrust_n: list, tau_nm: list, wrench: EnvironmentWrench) -> None:
        mj, m, d = self._mj, self._mjm, self._mjd
        if self._ctrl_packed:
            self._ctrl[:] = tau_nm + thrust_n
        else:
            d.ctrl[0:3] = tau_nm
            d.ctrl[self._thrust0 : self._thrust0 + 4] = thrust_n
        body = wrench.force_body_ned_n + wrench.torque_body_ned_nm
        if body != self._xfrc_body:  # MuJoCo only reads it; most steps in the air it stays zero
            self._xfrc[self._vehicle] = body
            self._xfrc_body = body
        qfrc = self._qfrc
        f_tip, torque_tip = wrench.force_tip_ned_n, wrench.torque_tip_ned_nm
        if f_tip[0] or f_tip[1] or f_tip[2] or torque_tip[0] or torque_tip[1] or torque_tip[2]:
            if not (f_tip[0] or f_tip[1] or f_tip[2]):
                # Torque only: the tool kinematics (and MuJoCo's with it) may not have run.
                mj.mj_kinematics(m, d)
                mj.mj_comPos(m, d)
            r_tool = wrench.r_tool_ned_m
            p = self._p
            p[0], p[1], p[2] = x[0] + r_tool[0], x[1] + r_tool[1], x[2] + r_tool[2]
            fv, nv = self._f, self._n
            fv[0], fv[1], fv[2] = f_tip
            nv[0], nv[1], nv[2] = torque_tip
            qfrc.fill(0.0)
            mj.mj_applyFT(m, d, fv, nv, p, self._link3, qfrc)
            self._qfrc_dirty = True
        elif self._qfrc_dirty:
            qfrc[:] = 0.0
            self._qfrc_dirty = False
        mj.mj_step(m, d)
        self._kin_x = None


class Rk4Engine:
    """Classical RK4 on :class:`~uam_fc.model.coupled.CoupledModel` ``model`` at step ``dt`` (s);
    ``payloads``: combined with link 3 while held (:meth:`set_payloads`)."""

    model_data = None

    def __init__(self, model: CoupledModel, dt: float, payloads=()):
        self.model = model
        self.dt = dt
        self._x = np.zeros(STATE_SIZE)
        self._payloads = tuple(payloads)
        # One model per set of held payloads, built the first time it is needed.
        self._models = {(): model}

    def set_payloads(self, held: tuple) -> None:
        held = tuple(held)
        model = self._models.get(held)
        if model is None:
            base = self._models[()]
            vp = with_payloads(base.params, [self._payloads[k] for k in held])
            model = CoupledModel(vp, gravity=base.gravity, joint_armature=base.armature, joint_damping=base.damping)
            self._models[held] = model
        self.model = model

    def reset(self, x0: np.ndarray) -> None:
        self._x = x0.copy()

    def state_list(self) -> list:
        return self._x.tolist()

    def tool_kinematics(self, x: list, R: tuple) -> tuple[tuple, tuple]:
        arm = self.model.arm
        qa = x[13:16]
        p = arm.forward_kinematics(qa).tolist()
        J = arm.jacobian(qa)
        jq = (J @ np.array(x[16:19])).tolist()
        wx, wy, wz = x[10], x[11], x[12]
        # body-frame velocity of the tool relative to the CoM: omega x p + J qdot
        ux = wy * p[2] - wz * p[1] + jq[0]
        uy = wz * p[0] - wx * p[2] + jq[1]
        uz = wx * p[1] - wy * p[0] + jq[2]
        r = (
            R[0] * p[0] + R[1] * p[1] + R[2] * p[2],
            R[3] * p[0] + R[4] * p[1] + R[5] * p[2],
            R[6] * p[0] + R[7] * p[1] + R[8] * p[2],
        )
        v = (
            x[3] + R[0] * ux + R[1] * uy + R[2] * uz,
            x[4] + R[3] * ux + R[4] * uy + R[5] * uz,
            x[5] + R[6] * ux + R[7] * uy + R[8] * uz,
        )
        return r, v

    def arm_points(self, x: list, R: tuple) -> tuple:
        """From the coupled model's own arm (its kinematic chain)."""
        pts = self.model.arm.skeleton_tuple(x[13:16])
        return tuple(
            (R[0] * a + R[1] * b + R[2] * c, R[3] * a + R[4] * b + R[5] * c, R[6] * a + R[7] * b + R[8] * c)
            for a, b, c in pts
        )

    def step(self, x: list, thrust_n: list, tau_nm: list, wrench: EnvironmentWrench) -> None:
        x = self._x
        dt = self.dt
        f_tip, torque_tip = wrench.force_tip_ned_n, wrench.torque_tip_ned_nm
        has_tip = bool(f_tip[0] or f_tip[1] or f_tip[2] or torque_tip[0] or torque_tip[1] or torque_tip[2])
        ft = np.array(f_tip) if has_tip else None
        nt = np.array(torque_tip) if has_tip else None
        fb = np.array(wrench.force_body_ned_n)
        nb = np.array(wrench.torque_body_ned_nm)
        th = np.array(thrust_n)
        tq = np.array(tau_nm)
        k1 = self._xdot(x, th, tq, ft, nt, fb, nb)
        k2 = self._xdot(x + 0.5 * dt * k1, th, tq, ft, nt, fb, nb)
        k3 = self._xdot(x + 0.5 * dt * k2, th, tq, ft, nt, fb, nb)
        k4 = self._xdot(x + dt * k3, th, tq, ft, nt, fb, nb)
        out = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        qn = out[6:10]
        out[6:10] = qn / math.sqrt(float(qn @ qn))
        self._x = out

    def _xdot(self, x, thrusts, tau, f_tip_ned, torque_tip_ned, f_body_ned, torque_body_ned) -> np.ndarray:
        """CoupledModel's state derivative with an extra wrench on the vehicle body (NED,
        force at the CoM and torque about it): rows 0-5 of ``M u + b`` are the wrench the
        body's external forces supply (FRD), so it adds to the rotors' wrench."""
        cm = self.model
        w, qx, qy, qz = (float(v) for v in x[6:10])
        R = np.array(rotmat9(w, qx, qy, qz)).reshape(3, 3)
        RT = R.T
        f_tip = None if f_tip_ned is None else RT @ f_tip_ned
        torque_tip = None if torque_tip_ned is None else RT @ torque_tip_ned
        force_frd, torque_frd = cm.mixer.wrench(thrusts)
        rhs = np.empty(9)
        rhs[0:3] = force_frd + RT @ f_body_ned
        rhs[3:6] = torque_frd + RT @ torque_body_ned
        rhs[6:9] = tau - cm.damping * x[16:19]
        u = np.linalg.solve(cm.mass_matrix(x[13:16]), rhs - cm.bias(x, f_tip, torque_tip))
        xdot = np.empty(STATE_SIZE)
        xdot[0:3] = x[3:6]
        xdot[3:6] = R @ u[0:3] + cm.g_ned
        ox, oy, oz = (float(v) for v in x[10:13])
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


def _mujoco(vp: VehicleParams, model: CoupledModel, dt: float, mujoco_integrator: str, payloads) -> Engine:
    return MujocoEngine(vp, dt, mujoco_integrator, payloads)


def _rk4(vp: VehicleParams, model: CoupledModel, dt: float, mujoco_integrator: str, payloads) -> Engine:
    return Rk4Engine(model, dt, payloads)


# name -> factory(vp, model, dt, mujoco_integrator, payloads)
_FACTORIES = {"mujoco": _mujoco, "rk4": _rk4}
ENGINES = tuple(_FACTORIES)


def make_engine(
    name: str, vp: VehicleParams, model: CoupledModel, dt: float, mujoco_integrator: str = "RK4", payloads=()
) -> Engine:
    """The engine called ``name`` (one of :data:`ENGINES`) for the vehicle ``vp`` (``model``
    its coupled model) with ``payloads`` to attach when held; ``KeyError`` for another name."""
    return _FACTORIES[name](vp, model, dt, mujoco_integrator, payloads)
