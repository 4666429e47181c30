"""The simulated aerial manipulator (SITL plant): multibody, motors, servos, environment.

:class:`Plant` advances the truth at a fixed step (1 ms by default) on simulated time; it
does no I/O and reads no clock. Per step (:meth:`Plant.step`):

1. **Commands** are zero-order held: a ``None`` command keeps the last one (as an ESC or a
   servo holds its last setpoint). Invalid commands (wrong shape, non-finite) are dropped
   and counted (:meth:`Plant.status`). Before the first :class:`ActuatorCommand` the
   vehicle is disarmed; before the first :class:`ArmCommand` the servos hold the initial
   joint angles.
2. **Motors**: first-order speed response ``w += (w_cmd - w) (1 - exp(-dt / tau))`` with
   ``w_cmd = Mixer.command_to_speed(u)`` when armed and ``0`` when disarmed (spin-down);
   thrust ``k_f w^2`` along -z FRD at each rotor, drag torque ``spin k_m thrust`` about +z FRD.
3. **Servos** (position control inside the servo, as a Dynamixel does):
   ``tau = clip(kp (q_ref - q) + kd (qd_sp - qd), +-max_torque)``; above ``max_speed`` the
   part that would accelerate the joint further is cut (``tau = 0`` if it pushes the same
   way). ``q_ref`` is the servo's internal reference: it follows ``q_sp`` at up to
   ``max_speed`` (Dynamixel "profile velocity"; for setpoint streams slower than
   ``max_speed`` it equals ``q_sp`` within a step). Deviation from the bare law: without
   it a large setpoint step gives joint 1 (2.5e-4 kg m^2 with armature) 12 rad/s in a
   single 1 ms step at full torque, far past the limit the cut is meant to enforce.
   ``q_sp`` is clipped into the joint limits and ``qd_sp`` to ``+-max_speed``. Joint limits
   themselves act as a stiff spring-damper beyond the range (the same in both engines).
4. **Environment**, all computed from the state at the start of the step and held over it:
   - contact planes: a compliant spring-damper at the tool point (normal force
     ``max(0, k delta - c v_n)``, ``delta`` the penetration), regularised Coulomb friction
     ``mu F_n v_t / sqrt(|v_t|^2 + v_slip^2)`` plus viscous ``c_t v_t``. MuJoCo's own point
     contact chattered on a sliding tool in a feasibility trial (DESIGN.md, Pitfalls), and
     this model is identical in both engines;
   - scheduled disturbance wrenches at the tool (NED, :class:`Disturbance`);
   - ground: spring-damper feet (default at the rotor hubs, FRD z = 0) on the plane
     ``z = ground.z_ned`` (NED, down positive: the vehicle stays at ``p_z <~ z_ned``), with
     regularised Coulomb friction, so the vehicle can sit on the ground before take-off.
     Only the vehicle body touches the ground; the arm does not;
   - wind: constant plus sinusoidal gust force at the vehicle CoM (NED);
   - an optional external body wrench set by :meth:`Plant.set_external_body_wrench`.
5. **Integration**: ``engine="mujoco"`` (default) steps the MJCF model of
   :func:`uam_sitl.mjcf.build_mjcf` with MuJoCo's RK4 (servo torques and rotor thrusts as
   actuator controls, body wrench as ``xfrc_applied``, tip wrench through ``mj_applyFT``);
   ``engine="rk4"`` integrates :class:`uam_fc.model.coupled.CoupledModel`'s equations with
   classical RK4 (same inputs, plus the body wrench). Both hold all inputs over the step.
6. **Sensors** (:mod:`uam_sitl.sensors`) sample the new state at their rates.

Frames and units: NED world, FRD body at the vehicle CoM (the quadrotor without the arm),
quaternions ``[w, x, y, z]`` body -> NED, SI units. Time ``t_s`` starts at 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uam_fc.config import VehicleParams
from uam_fc.geometry import quat_from_euler, rotmat9
from uam_fc.messages import ActuatorCommand, ArmCommand
from uam_fc.model.coupled import STATE_SIZE, CoupledModel
from uam_fc.model.mixer import Mixer

from .sensors import Measurements, SensorConfig, SensorSuite

__all__ = [
    "ENGINES",
    "PlantError",
    "ContactPlane",
    "Disturbance",
    "Wind",
    "Ground",
    "PlantWorld",
    "TrueDisturbance",
    "PlantStatus",
    "Plant",
    "SensorConfig",
    "Measurements",
]

ENGINES = ("mujoco", "rk4")


class PlantError(ValueError):
    """Invalid plant or world configuration, or an invalid state."""


def _vec3(value: Any, name: str) -> np.ndarray:
    a = np.array(value, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise PlantError(f"{name}: must be 3 finite numbers, got {value!r}")
    a.setflags(write=False)
    return a


def _nonneg(value: Any, name: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise PlantError(f"{name}: must be a finite number, got {value!r}")
    if value < 0.0 or (positive and value == 0.0):
        raise PlantError(f"{name}: must be {'>' if positive else '>='} 0, got {value}")
    return float(value)


# ----------------------------------------------------------------------------------
# World configuration (read by the plant only; the mission loader builds it)
# ----------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class ContactPlane:
    """A rigid plane the tool point can press on, modelled as a spring-damper.

    ``point_ned`` (m): any point of the surface. ``normal_ned``: normal pointing out of the
    surface toward the tool (normalised here). ``stiffness`` (N/m) and ``damping`` (N s/m)
    of the normal force; ``friction``: Coulomb coefficient; ``viscous_friction`` (N s/m);
    ``slip_velocity`` (m/s): below it Coulomb friction fades linearly (regularisation).
    ``size`` (m, full side lengths along the in-plane axes ``u_ned``, ``v_ned``, centred on
    ``point_ned``) or None for an infinite plane; the tool is in contact only for
    penetration depths in (0, ``thickness``] (m), so a table top does not catch a tool
    coming from below or beside it.
    """

    point_ned: np.ndarray
    normal_ned: np.ndarray
    stiffness: float = 2000.0
    damping: float = 20.0
    friction: float = 0.3
    viscous_friction: float = 0.0
    slip_velocity: float = 0.02
    size: tuple[float, float] | None = None
    thickness: float = math.inf
    u_ned: np.ndarray | None = None
    v_ned: np.ndarray | None = None

    def __post_init__(self):
        object.__setattr__(self, "point_ned", _vec3(self.point_ned, "contact_plane.point_ned"))
        n = np.array(self.normal_ned, dtype=float).reshape(-1)
        norm = float(np.linalg.norm(n)) if n.shape == (3,) else 0.0
        if not (norm > 0.0 and math.isfinite(norm)):
            raise PlantError(f"contact_plane.normal_ned: must be a non-zero 3-vector, got {self.normal_ned!r}")
        object.__setattr__(self, "normal_ned", _vec3(n / norm, "contact_plane.normal_ned"))
        object.__setattr__(self, "stiffness", _nonneg(self.stiffness, "contact_plane.stiffness", positive=True))
        object.__setattr__(self, "damping", _nonneg(self.damping, "contact_plane.damping"))
        object.__setattr__(self, "friction", _nonneg(self.friction, "contact_plane.friction"))
        object.__setattr__(self, "viscous_friction", _nonneg(self.viscous_friction, "contact_plane.viscous_friction"))
        object.__setattr__(self, "slip_velocity", _nonneg(self.slip_velocity, "contact_plane.slip_velocity", positive=True))
        if not (self.thickness > 0.0):
            raise PlantError(f"contact_plane.thickness: must be > 0, got {self.thickness!r}")
        if self.size is not None:
            if len(self.size) != 2 or not all(math.isfinite(float(v)) and float(v) > 0.0 for v in self.size):
                raise PlantError(f"contact_plane.size: must be two positive lengths, got {self.size!r}")
            n = self.normal_ned
            u = np.array((1.0, 0.0, 0.0)) if self.u_ned is None else np.asarray(self.u_ned, dtype=float)
            u = u - float(u @ n) * n
            if float(np.linalg.norm(u)) < 1e-6:
                u = np.array((0.0, 1.0, 0.0)) - n[1] * n
            u = u / float(np.linalg.norm(u))
            v = np.array((u[1] * n[2] - u[2] * n[1], u[2] * n[0] - u[0] * n[2], u[0] * n[1] - u[1] * n[0]))
            object.__setattr__(self, "u_ned", u)
            object.__setattr__(self, "v_ned", v)
            object.__setattr__(self, "size", (float(self.size[0]), float(self.size[1])))


@dataclass(frozen=True, slots=True)
class Disturbance:
    """A wrench the environment applies at the tool point, NED, over ``[t_start, t_end)``
    (s, simulated time; ``t_end=None``: until the end). ``force_ned`` N, ``torque_ned`` N m."""

    t_start: float
    t_end: float | None = None
    force_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    torque_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    at: str = "end_effector"  # or "vehicle": at the vehicle CoM, torque about it

    def __post_init__(self):
        if self.at not in ("end_effector", "vehicle"):
            raise PlantError(f"disturbance.at: must be end_effector or vehicle, got {self.at!r}")
        object.__setattr__(self, "t_start", _nonneg(self.t_start, "disturbance.t_start"))
        if self.t_end is not None:
            t_end = _nonneg(self.t_end, "disturbance.t_end")
            if t_end <= self.t_start:
                raise PlantError(f"disturbance.t_end: must be > t_start ({self.t_start}), got {t_end}")
            object.__setattr__(self, "t_end", t_end)
        object.__setattr__(self, "force_ned", _vec3(self.force_ned, "disturbance.force_ned"))
        object.__setattr__(self, "torque_ned", _vec3(self.torque_ned, "disturbance.torque_ned"))

    def active(self, t_s: float) -> bool:
        return self.t_start <= t_s and (self.t_end is None or t_s < self.t_end)


@dataclass(frozen=True, slots=True)
class Wind:
    """Force on the vehicle CoM (NED, N): ``force_ned + gust_ned sin(2 pi gust_frequency_hz t)``."""

    force_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    gust_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    gust_frequency_hz: float = 0.2

    def __post_init__(self):
        object.__setattr__(self, "force_ned", _vec3(self.force_ned, "wind.force_ned"))
        object.__setattr__(self, "gust_ned", _vec3(self.gust_ned, "wind.gust_ned"))
        object.__setattr__(self, "gust_frequency_hz", _nonneg(self.gust_frequency_hz, "wind.gust_frequency_hz"))

    def force(self, t_s: float) -> tuple[float, float, float]:
        s = math.sin(2.0 * math.pi * self.gust_frequency_hz * t_s)
        f, g = self.force_ned, self.gust_ned
        return (float(f[0] + g[0] * s), float(f[1] + g[1] * s), float(f[2] + g[2] * s))


@dataclass(frozen=True, slots=True)
class Ground:
    """Horizontal ground at ``z_ned`` (m, NED) touched by the vehicle's feet.

    ``feet_frd`` ((n, 3) m, relative to the vehicle CoM; ``None``: the rotor hubs at FRD
    z = 0, so the CoM rests at about ``z_ned``). Per foot: ``stiffness`` N/m, ``damping``
    N s/m, Coulomb ``friction`` regularised below ``slip_velocity`` m/s.
    """

    z_ned: float = 0.0
    feet_frd: np.ndarray | None = None
    stiffness: float = 2.0e4
    damping: float = 150.0
    friction: float = 0.8
    slip_velocity: float = 0.02

    def __post_init__(self):
        if isinstance(self.z_ned, bool) or not isinstance(self.z_ned, (int, float)) or not math.isfinite(self.z_ned):
            raise PlantError(f"ground.z_ned: must be a finite number, got {self.z_ned!r}")
        object.__setattr__(self, "z_ned", float(self.z_ned))
        if self.feet_frd is not None:
            feet = np.array(self.feet_frd, dtype=float)
            if feet.ndim != 2 or feet.shape[1] != 3 or feet.shape[0] < 1 or not np.all(np.isfinite(feet)):
                raise PlantError(f"ground.feet_frd: must be a list of 3-vectors, got {self.feet_frd!r}")
            feet.setflags(write=False)
            object.__setattr__(self, "feet_frd", feet)
        object.__setattr__(self, "stiffness", _nonneg(self.stiffness, "ground.stiffness", positive=True))
        object.__setattr__(self, "damping", _nonneg(self.damping, "ground.damping"))
        object.__setattr__(self, "friction", _nonneg(self.friction, "ground.friction"))
        object.__setattr__(self, "slip_velocity", _nonneg(self.slip_velocity, "ground.slip_velocity", positive=True))


@dataclass(frozen=True, slots=True)
class PlantWorld:
    """Everything the world does to the vehicle; only the plant reads it.

    ``contact_planes``, ``disturbances``: see :class:`ContactPlane`, :class:`Disturbance`.
    ``sensors``: :class:`~uam_sitl.sensors.SensorConfig`. ``wind``: :class:`Wind` or ``None``.
    ``ground``: :class:`Ground` or ``None`` (free space). Initial state: vehicle CoM at
    ``initial_p_ned`` (m), level with heading ``initial_yaw`` (rad), at rest, joint angles
    ``initial_q_arm`` (rad).
    """

    contact_planes: tuple[ContactPlane, ...] = ()
    disturbances: tuple[Disturbance, ...] = ()
    sensors: SensorConfig = field(default_factory=SensorConfig)
    wind: Wind | None = None
    ground: Ground | None = field(default_factory=Ground)
    initial_p_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    initial_yaw: float = 0.0
    initial_q_arm: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self):
        planes = tuple(self.contact_planes)
        for k, p in enumerate(planes):
            if not isinstance(p, ContactPlane):
                raise PlantError(f"world.contact_planes[{k}]: must be a ContactPlane, got {type(p).__name__}")
        dists = tuple(self.disturbances)
        for k, d in enumerate(dists):
            if not isinstance(d, Disturbance):
                raise PlantError(f"world.disturbances[{k}]: must be a Disturbance, got {type(d).__name__}")
        if not isinstance(self.sensors, SensorConfig):
            raise PlantError(f"world.sensors: must be a SensorConfig, got {type(self.sensors).__name__}")
        if self.wind is not None and not isinstance(self.wind, Wind):
            raise PlantError(f"world.wind: must be a Wind or None, got {type(self.wind).__name__}")
        if self.ground is not None and not isinstance(self.ground, Ground):
            raise PlantError(f"world.ground: must be a Ground or None, got {type(self.ground).__name__}")
        object.__setattr__(self, "contact_planes", planes)
        object.__setattr__(self, "disturbances", dists)
        object.__setattr__(self, "initial_p_ned", _vec3(self.initial_p_ned, "world.initial_p_ned"))
        object.__setattr__(self, "initial_q_arm", _vec3(self.initial_q_arm, "world.initial_q_arm"))
        if not isinstance(self.initial_yaw, (int, float)) or not math.isfinite(self.initial_yaw):
            raise PlantError(f"world.initial_yaw: must be a finite number, got {self.initial_yaw!r}")
        object.__setattr__(self, "initial_yaw", float(self.initial_yaw))


# ----------------------------------------------------------------------------------
# Results
# ----------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class TrueDisturbance:
    """What the environment applied over the last step (held from ``t_s`` for one step).

    ``f_tip_ned`` (N), ``n_tip_ned`` (N m): total wrench at the tool point (contact planes
    plus scheduled disturbances), NED. ``torque_com_frd`` (N m): its moment about the
    vehicle CoM, FRD - the environment's share of the disturbance torque the controller's
    estimator sees (the arm's own reaction is not included). ``force_frd`` (N): ``f_tip``
    in FRD. ``contact_force_ned`` (N): the contact planes' part of ``f_tip_ned``;
    ``contact_normal_force`` (N, >= 0): its normal magnitude summed over planes;
    ``in_contact``: the tool penetrates a plane. ``body_force_ned`` (N) and
    ``body_torque_ned`` (N m, about the CoM): ground, wind and external wrench on the
    vehicle body.
    """

    t_s: float
    f_tip_ned: np.ndarray
    n_tip_ned: np.ndarray
    torque_com_frd: np.ndarray
    force_frd: np.ndarray
    contact_force_ned: np.ndarray
    contact_normal_force: float
    in_contact: bool
    body_force_ned: np.ndarray
    body_torque_ned: np.ndarray


@dataclass(frozen=True, slots=True)
class PlantStatus:
    """Counters and internals for logs: steps taken, commands dropped as invalid, armed flag,
    motor speeds (rad/s), rotor thrusts (N), servo torques (N m) of the last step."""

    t_s: float
    steps: int
    rejected_actuator_commands: int
    rejected_arm_commands: int
    armed: bool
    motor_speeds: np.ndarray
    rotor_thrusts: np.ndarray
    joint_torques: np.ndarray


_ZERO3 = (0.0, 0.0, 0.0)
_ZERO4 = (0.0, 0.0, 0.0, 0.0)


def _finite_floats(value: Any, n: int) -> list | None:
    """``value`` as a list of ``n`` finite floats, or ``None`` if it is not one."""
    if type(value) is np.ndarray and value.shape == (n,) and value.dtype.kind == "f":
        lst = value.tolist()  # the usual command: a float array (one sum catches inf/NaN)
        if math.isfinite(sum(lst)) or all(math.isfinite(v) for v in lst):
            return lst
        return None
    try:
        lst = value.tolist() if isinstance(value, np.ndarray) else list(value)
        if len(lst) != n:
            return None
        lst = [float(v) for v in lst]
    except (TypeError, ValueError):
        return None
    for v in lst:
        if not math.isfinite(v):
            return None
    return lst


# ----------------------------------------------------------------------------------
# The plant
# ----------------------------------------------------------------------------------
class Plant:
    """The simulated vehicle, arm and world, advanced by :meth:`step` in fixed steps.

    ``vp``: vehicle parameters; ``world``: :class:`PlantWorld` (default: ground at z = 0,
    nothing else); ``engine``: ``"mujoco"`` or ``"rk4"``; ``seed``: sensor noise seed;
    ``dt`` (s): step, 1 ms by default; ``mujoco_integrator``: MuJoCo's integrator
    (``"RK4"``, or ``"implicitfast"`` / ``"Euler"`` for speed at some accuracy cost).

    Use: ``meas = plant.step(actuator_cmd_or_None, arm_cmd_or_None)`` once per ``dt``;
    ``meas`` (also ``plant.sensors_due()``) is a :class:`~uam_sitl.sensors.Measurements`
    with ``odometry`` / ``imu`` / ``arm`` set when due at the new ``plant.t_s``.
    ``plant.state`` is the 19-value truth, ``plant.true_disturbance()`` what the world
    applied over the last step, ``plant.status()`` counters and actuator internals,
    ``plant.reset(x0=None)`` restarts at t = 0.
    """

    def __init__(
        self,
        vp: VehicleParams,
        world: PlantWorld | None = None,
        engine: str = "mujoco",
        seed: int = 0,
        *,
        dt: float = 1e-3,
        mujoco_integrator: str = "RK4",
    ):
        if engine not in ENGINES:
            raise PlantError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise PlantError(f"dt must be > 0 s, got {dt!r}")
        if len(vp.rotors) != 4:
            raise PlantError(f"the plant models 4 rotors, the vehicle has {len(vp.rotors)}")
        self.vp = vp
        self.world = world = PlantWorld() if world is None else world
        if not isinstance(world, PlantWorld):
            raise PlantError(f"world must be a PlantWorld, got {type(world).__name__}")
        self.engine = engine
        self.dt = float(dt)
        self.seed = seed
        self.model = CoupledModel(vp)
        self.mixer = Mixer(vp)
        m = vp.motor
        self._k_f = float(m.thrust_coefficient)
        self._w_min, self._w_span = float(m.min_speed), float(m.max_speed - m.min_speed)
        self._alpha = 1.0 - math.exp(-self.dt / float(m.time_constant)) if m.time_constant > 0.0 else 1.0
        s = vp.servos
        self._kp, self._kd = float(s.kp), float(s.kd)
        self._tau_max, self._qd_max = float(s.max_torque), float(s.max_speed)
        self._q_min = [float(j.limits[0]) for j in vp.arm.joints]
        self._q_max = [float(j.limits[1]) for j in vp.arm.joints]
        # Joint-limit spring-damper (N m/rad, N m s/rad), stable at 1 ms with the armature.
        self._k_limit, self._c_limit = 20.0, 0.1
        self._g = float(vp.gravity)
        self._planes = [
            (
                tuple(p.point_ned.tolist()), tuple(p.normal_ned.tolist()), p.stiffness, p.damping,
                p.friction, p.viscous_friction, p.slip_velocity, float(p.thickness),
                None if p.size is None else (tuple(p.u_ned.tolist()), tuple(p.v_ned.tolist()), 0.5 * p.size[0], 0.5 * p.size[1]),
            )
            for p in world.contact_planes
        ]
        g = world.ground
        if g is not None:
            feet = np.array([r.position_frd for r in vp.rotors], dtype=float) if g.feet_frd is None else g.feet_frd
            self._feet = [tuple(float(v) for v in r) for r in feet]
            self._feet_reach = max(math.sqrt(sum(v * v for v in r)) for r in self._feet)
        else:
            self._feet = []
            self._feet_reach = 0.0
        # The world's schedule as floats, split by where it acts (read every step):
        # (t_start, t_end or None, fx, fy, fz, nx, ny, nz), in the world's order.
        def _sched(at: str) -> tuple:
            return tuple(
                (d.t_start, d.t_end, *d.force_ned.tolist(), *d.torque_ned.tolist())
                for d in world.disturbances if d.at == at
            )

        self._tip_schedule = _sched("end_effector")
        self._body_schedule = _sched("vehicle")
        w = world.wind
        self._wind = None if w is None else (
            *w.force_ned.tolist(), *w.gust_ned.tolist(), 2.0 * math.pi * w.gust_frequency_hz
        )
        # The tool's largest distance from the vehicle CoM, with a margin far above round-off,
        # for the contact planes' quick rejection (_tool_may_touch).
        self._tool_reach = self.model.arm.reach_bound * (1.0 + 1e-9) + 1e-6
        self._sensors = SensorSuite(world.sensors, seed, self.dt)
        if engine == "mujoco":
            self._init_mujoco(mujoco_integrator)
        self.reset()

    # ------------------------------------------------------------------------------
    def _init_mujoco(self, integrator: str) -> None:
        import mujoco

        from .mjcf import ACTUATOR_THRUST0, build_mjcf

        self._mj = mujoco
        xml = build_mjcf(self.vp, timestep=self.dt, integrator=integrator, joint_limits=False)
        self._mjm = mujoco.MjModel.from_xml_string(xml)
        self._mjd = mujoco.MjData(self._mjm)
        self._mj_vehicle = self._mjm.body("vehicle").id
        self._mj_link3 = self._mjm.body("link3").id
        self._mj_tool = self._mjm.site("tool").id
        self._mj_thrust0 = ACTUATOR_THRUST0
        # The plant clips the servo torque itself; the joint-limit spring adds on top of it,
        # so MuJoCo must not clip the control again (the rk4 engine does not either).
        self._mjm.actuator_ctrllimited[:] = 0
        # The plant computes every contact itself (contact planes, ground) and the model has no
        # joint limits, equality constraints or sensors: MuJoCo's collision detection and
        # constraint stage find nothing, four times per RK4 step (~10 % of mj_step). Switched
        # off, the step does the same arithmetic on the same state.
        if self._mjm.neq == 0 and self._mjm.nsensor == 0 and not self._mjm.jnt_limited.any():
            D = mujoco.mjtDisableBit
            self._mjm.opt.disableflags |= D.mjDSBL_CONTACT | D.mjDSBL_CONSTRAINT | D.mjDSBL_LIMIT | D.mjDSBL_EQUALITY
        self._mj_jacp = np.zeros((3, self._mjm.nv))
        self._mj_f = np.zeros(3)
        self._mj_n = np.zeros(3)
        self._mj_p = np.zeros(3)
        # Servo torques then rotor thrusts fill data.ctrl exactly: one assignment per step.
        self._mj_ctrl_packed = ACTUATOR_THRUST0 == 3 and self._mjm.nu == 7
        # MjData's arrays are fixed buffers; each attribute access builds a new numpy view,
        # so the step keeps one view of each.
        d = self._mjd
        self._mj_qpos, self._mj_qvel, self._mj_ctrl = d.qpos, d.qvel, d.ctrl
        self._mj_xfrc, self._mj_qfrc, self._mj_site_xpos = d.xfrc_applied, d.qfrc_applied, d.site_xpos
        self._mj_tool_xpos = d.site_xpos[self._mj_tool]  # the tool site's row (a view, like the above)

    def reset(self, x0=None) -> None:
        """Back to time 0 with state ``x0`` (19,) or the world's initial state; disarmed,
        motors stopped, servos holding the initial joint angles, sensor noise re-seeded."""
        if x0 is None:
            w = self.world
            x0 = np.zeros(STATE_SIZE)
            x0[0:3] = w.initial_p_ned
            x0[6:10] = quat_from_euler(0.0, 0.0, w.initial_yaw)
            x0[13:16] = w.initial_q_arm
        x0 = np.array(x0, dtype=float).reshape(-1)
        if x0.shape != (STATE_SIZE,) or not np.all(np.isfinite(x0)):
            raise PlantError(f"state must be {STATE_SIZE} finite numbers")
        n = float(np.linalg.norm(x0[6:10]))
        if not n > 0.0:
            raise PlantError("state quaternion must be non-zero")
        x0[6:10] /= n
        self._t = 0.0
        self._k = 0
        self._armed = False
        self._w = [0.0, 0.0, 0.0, 0.0]
        self._w_cmd = [0.0, 0.0, 0.0, 0.0]
        self._f = [0.0, 0.0, 0.0, 0.0]
        self._tau = [0.0, 0.0, 0.0]
        self._q_sp = [min(max(float(v), lo), hi) for v, lo, hi in zip(x0[13:16], self._q_min, self._q_max)]
        self._qd_sp = [0.0, 0.0, 0.0]
        self._q_ref = [float(v) for v in x0[13:16]]
        self._rejected_act = 0
        self._rejected_arm = 0
        self._ext_f = _ZERO3
        self._ext_n = _ZERO3
        self._sensors = SensorSuite(self.world.sensors, self.seed, self.dt)
        self._last = Measurements()
        self._set_state(x0)
        # Environment of the last step, for true_disturbance().
        self._env_t = 0.0
        self._env = (_ZERO3, _ZERO3, _ZERO3, 0.0, False, _ZERO3, _ZERO3, _ZERO3, (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0))

    def _set_state(self, x: np.ndarray) -> None:
        if self.engine == "mujoco":
            d = self._mjd
            d.qpos[0:3] = x[0:3]
            d.qpos[3:7] = x[6:10]
            d.qpos[7:10] = x[13:16]
            d.qvel[0:3] = x[3:6]
            d.qvel[3:6] = x[10:13]
            d.qvel[6:9] = x[16:19]
            d.ctrl[:] = 0.0
            d.xfrc_applied[:] = 0.0
            d.qfrc_applied[:] = 0.0
            d.time = 0.0
            self._mj.mj_forward(self._mjm, d)
            self._xfrc_body = (0.0,) * 6  # what xfrc_applied holds for the vehicle body
        else:
            self._x = x.copy()
        # The state as floats and its R_ned_frd, kept from the end of the last step (the
        # state changes only in step() and here): the next step and the read-outs reuse them.
        self._xl = self._state_list()
        self._Rl = rotmat9(*self._xl[6:10])

    def _state_list(self) -> list:
        if self.engine == "mujoco":
            px, py, pz, qw, qx, qy, qz, a1, a2, a3 = self._mj_qpos.tolist()
            vx, vy, vz, wx, wy, wz, r1, r2, r3 = self._mj_qvel.tolist()
            return [px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, a1, a2, a3, r1, r2, r3]
        return self._x.tolist()

    # ------------------------------------------------------------------------------
    # Public read-out
    # ------------------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        """Simulated time (s) of the current state."""
        return self._t

    @property
    def state(self) -> np.ndarray:
        """Truth (19,): ``[p_ned, v_ned, q_wxyz, omega_frd, q_arm, qd_arm]`` (a copy)."""
        return np.array(self._xl)

    def state_tuple(self) -> tuple:
        """:attr:`state` as a tuple of 19 Python floats (the logger's form, no array)."""
        return tuple(self._xl)

    def tool_position_ned(self) -> np.ndarray:
        """True tool point (m, NED) at the current state."""
        return np.array(self.tool_position_ned_tuple())

    def tool_position_ned_tuple(self) -> tuple:
        """:meth:`tool_position_ned` as three Python floats."""
        x = self._xl
        R = self._Rl
        p = self.model.arm.forward_kinematics_tuple(x[13:16])
        return (
            x[0] + R[0] * p[0] + R[1] * p[1] + R[2] * p[2],
            x[1] + R[3] * p[0] + R[4] * p[1] + R[5] * p[2],
            x[2] + R[6] * p[0] + R[7] * p[1] + R[8] * p[2],
        )

    @property
    def mujoco_model_data(self):
        """``(MjModel, MjData)`` of the MuJoCo engine (e.g. for a viewer), ``None`` for rk4.
        Read-only use: the plant owns the data."""
        return (self._mjm, self._mjd) if self.engine == "mujoco" else None

    def sensors_due(self) -> Measurements:
        """Measurements produced by the last :meth:`step` (``None`` for streams not due)."""
        return self._last

    def true_disturbance(self) -> TrueDisturbance:
        """What the environment applied during the last step (see :class:`TrueDisturbance`)."""
        t_s, f_tip, n_tip, t_frd, f_frd, contact, fn, in_contact, f_body, n_body = self.true_disturbance_tuple()
        return TrueDisturbance(
            t_s, np.array(f_tip), np.array(n_tip), np.array(t_frd), np.array(f_frd),
            np.array(contact), float(fn), bool(in_contact), np.array(f_body), np.array(n_body),
        )

    def true_disturbance_tuple(self) -> tuple:
        """:meth:`true_disturbance` as a tuple in :class:`TrueDisturbance`'s field order, the
        vectors as 3-tuples of floats (the logger's form: no arrays, no result object)."""
        f_tip, n_tip, contact, fn, in_contact, r_ned, f_body, n_body, R = self._env
        fx, fy, fz = f_tip
        rx, ry, rz = r_ned
        # moment about the vehicle CoM (NED), then into FRD
        mx = n_tip[0] + ry * fz - rz * fy
        my = n_tip[1] + rz * fx - rx * fz
        mz = n_tip[2] + rx * fy - ry * fx
        t_frd = (
            R[0] * mx + R[3] * my + R[6] * mz,
            R[1] * mx + R[4] * my + R[7] * mz,
            R[2] * mx + R[5] * my + R[8] * mz,
        )
        f_frd = (
            R[0] * fx + R[3] * fy + R[6] * fz,
            R[1] * fx + R[4] * fy + R[7] * fz,
            R[2] * fx + R[5] * fy + R[8] * fz,
        )
        return (self._env_t, f_tip, n_tip, t_frd, f_frd, contact, float(fn), bool(in_contact), f_body, n_body)

    def status(self) -> PlantStatus:
        return PlantStatus(
            self._t, self._k, self._rejected_act, self._rejected_arm, self._armed,
            np.array(self._w), np.array(self._f), np.array(self._tau),
        )

    # ------------------------------------------------------------------------------
    # Inputs
    # ------------------------------------------------------------------------------
    def set_external_body_wrench(self, force_ned=_ZERO3, torque_ned=_ZERO3) -> None:
        """Hold an extra wrench on the vehicle body (force N at the CoM and torque N m, NED)
        until changed - a tether, a test rig, a hand."""
        self._ext_f = tuple(_vec3(force_ned, "force_ned").tolist())
        self._ext_n = tuple(_vec3(torque_ned, "torque_ned").tolist())

    def _accept_actuator(self, cmd: ActuatorCommand) -> None:
        u = _finite_floats(getattr(cmd, "motors", None), 4)
        if u is None:
            self._rejected_act += 1
            return
        self._armed = bool(cmd.armed)
        w0, span = self._w_min, self._w_span
        self._w_cmd = [w0 + (0.0 if v < 0.0 else (1.0 if v > 1.0 else v)) * span for v in u]

    def _accept_arm(self, cmd: ArmCommand) -> None:
        q = _finite_floats(getattr(cmd, "q_sp", None), 3)
        qd = _finite_floats(getattr(cmd, "qd_sp", None), 3)
        if q is None or qd is None:
            self._rejected_arm += 1
            return
        (q0, q1, q2), (lo0, lo1, lo2), (hi0, hi1, hi2) = q, self._q_min, self._q_max
        self._q_sp = [min(max(q0, lo0), hi0), min(max(q1, lo1), hi1), min(max(q2, lo2), hi2)]
        vmax = self._qd_max
        self._qd_sp = [min(max(qd[0], -vmax), vmax), min(max(qd[1], -vmax), vmax), min(max(qd[2], -vmax), vmax)]

    # ------------------------------------------------------------------------------
    # Step
    # ------------------------------------------------------------------------------
    def step(self, actuator: ActuatorCommand | None = None, arm_cmd: ArmCommand | None = None) -> Measurements:
        """Advance one step ``dt`` with the given commands (``None``: keep the last one).

        Returns the measurements due at the new time (also :meth:`sensors_due`).
        """
        if actuator is not None:
            self._accept_actuator(actuator)
        if arm_cmd is not None:
            self._accept_arm(arm_cmd)
        x = self._xl
        t = self._t
        # -- motors -----------------------------------------------------------------
        a, k_f = self._alpha, self._k_f
        w0, w1, w2, w3 = self._w
        c0, c1, c2, c3 = self._w_cmd if self._armed else _ZERO4
        w0, w1, w2, w3 = w0 + a * (c0 - w0), w1 + a * (c1 - w1), w2 + a * (c2 - w2), w3 + a * (c3 - w3)
        self._w = [w0, w1, w2, w3]
        self._f = f = [k_f * w0 * w0, k_f * w1 * w1, k_f * w2 * w2, k_f * w3 * w3]
        # -- servos and joint limits -------------------------------------------------
        kp, kd, tmax, qdmax = self._kp, self._kd, self._tau_max, self._qd_max
        dq_max = qdmax * self.dt
        tau, q_ref = [], []
        # per joint, zipped rather than indexed (the same arithmetic, fewer lookups at 1 kHz)
        for q, qd, qs, qds, qr, lo, hi in zip(x[13:16], x[16:19], self._q_sp, self._qd_sp, self._q_ref,
                                             self._q_min, self._q_max):
            e = qs - qr
            qr = qr + (dq_max if e > dq_max else (-dq_max if e < -dq_max else e))
            q_ref.append(qr)
            ti = kp * (qr - q) + kd * (qds - qd)
            ti = tmax if ti > tmax else (-tmax if ti < -tmax else ti)
            if (qd > qdmax and ti > 0.0) or (qd < -qdmax and ti < 0.0):
                ti = 0.0
            if q > hi:
                ti += -self._k_limit * (q - hi) - (self._c_limit * qd if qd > 0.0 else 0.0)
            elif q < lo:
                ti += -self._k_limit * (q - lo) - (self._c_limit * qd if qd < 0.0 else 0.0)
            tau.append(ti)
        self._tau, self._q_ref = tau, q_ref
        # -- environment ---------------------------------------------------------------
        R = self._Rl
        f_tip, n_tip, r_tool = self._tip_wrench(t, x, R)
        f_body, n_body = self._body_wrench(t, x, R)
        self._env_t = t
        # -- integrate -------------------------------------------------------------------
        v0 = x[3], x[4], x[5]
        if self.engine == "mujoco":
            self._mujoco_step(f, tau, f_tip, n_tip, r_tool, f_body, n_body)
        else:
            self._rk4_step(f, tau, f_tip, n_tip, f_body, n_body)
        self._k += 1
        self._t = self._k * self.dt
        # -- sensors ---------------------------------------------------------------------
        self._xl = xn = self._state_list()
        self._Rl = Rn = rotmat9(xn[6], xn[7], xn[8], xn[9])
        k, sensors = self._k, self._sensors
        # The accelerometer's and the wrist sensor's inputs, only on steps they sample.
        sf = f_tip_frd = None
        if k % sensors.div_imu == 0:
            inv_dt = 1.0 / self.dt
            ax = (xn[3] - v0[0]) * inv_dt
            ay = (xn[4] - v0[1]) * inv_dt
            az = (xn[5] - v0[2]) * inv_dt - self._g
            sf = (
                Rn[0] * ax + Rn[3] * ay + Rn[6] * az,
                Rn[1] * ax + Rn[4] * ay + Rn[7] * az,
                Rn[2] * ax + Rn[5] * ay + Rn[8] * az,
            )
        if k % sensors.div_arm == 0:
            fx, fy, fz = f_tip
            f_tip_frd = (
                R[0] * fx + R[3] * fy + R[6] * fz,
                R[1] * fx + R[4] * fy + R[7] * fz,
                R[2] * fx + R[5] * fy + R[8] * fz,
            )
        self._last = sensors.update(k, self._t, xn, sf, f_tip_frd)
        return self._last

    def _tool_kinematics(self, x: list, R: tuple) -> tuple[tuple, tuple]:
        """Tool point relative to the vehicle CoM (NED, m) and tool velocity (NED, m/s)."""
        if self.engine == "mujoco":
            mj, m, d = self._mj, self._mjm, self._mjd
            mj.mj_kinematics(m, d)
            mj.mj_comPos(m, d)
            p = self._mj_tool_xpos.tolist()
            mj.mj_jacSite(m, d, self._mj_jacp, None, self._mj_tool)
            # ndarray.dot: the same BLAS product as ``@`` without the matmul ufunc's overhead
            v = self._mj_jacp.dot(self._mj_qvel).tolist()
            return (p[0] - x[0], p[1] - x[1], p[2] - x[2]), (v[0], v[1], v[2])
        arm = self.model.arm
        qa = x[13:16]
        p = arm.forward_kinematics(qa).tolist()
        J = arm.jacobian(qa)
        jq = (J @ np.array(x[16:19])).tolist()
        wx, wy, wz = x[10], x[11], x[12]
        # body-frame velocity of the tool relative to the CoM: omega x p + J qd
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

    def _tip_wrench(self, t: float, x: list, R: tuple):
        """Wrench at the tool (NED) from the contact planes and the schedule; stores it."""
        fx = fy = fz = 0.0
        nx = ny = nz = 0.0
        for (t0, t1, dfx, dfy, dfz, dnx, dny, dnz) in self._tip_schedule:
            if t0 <= t and (t1 is None or t < t1):  # Disturbance.active
                fx += dfx
                fy += dfy
                fz += dfz
                nx += dnx
                ny += dny
                nz += dnz
        cx = cy = cz = 0.0
        fn_total = 0.0
        in_contact = False
        r = _ZERO3
        if fx or fy or fz or ((nx or ny or nz) and self._planes) or (self._planes and self._tool_may_touch(x)):
            r, v = self._tool_kinematics(x, R)
            px, py, pz = x[0] + r[0], x[1] + r[1], x[2] + r[2]
            for (p0, n, k, c, mu, c_t, v_slip, thick, patch) in self._planes:
                depth = (p0[0] - px) * n[0] + (p0[1] - py) * n[1] + (p0[2] - pz) * n[2]
                if depth <= 0.0 or depth > thick:
                    continue
                if patch is not None:
                    u, w, hu, hw = patch
                    dx, dy, dz = px - p0[0], py - p0[1], pz - p0[2]
                    if abs(dx * u[0] + dy * u[1] + dz * u[2]) > hu or abs(dx * w[0] + dy * w[1] + dz * w[2]) > hw:
                        continue
                in_contact = True
                vn = v[0] * n[0] + v[1] * n[1] + v[2] * n[2]
                fn = k * depth - c * vn
                if fn <= 0.0:
                    continue
                fn_total += fn
                tx, ty, tz = v[0] - vn * n[0], v[1] - vn * n[1], v[2] - vn * n[2]
                g = mu * fn / math.sqrt(tx * tx + ty * ty + tz * tz + v_slip * v_slip) + c_t
                cx += fn * n[0] - g * tx
                cy += fn * n[1] - g * ty
                cz += fn * n[2] - g * tz
        f_tip = (fx + cx, fy + cy, fz + cz)
        n_tip = (nx, ny, nz)
        self._env = (f_tip, n_tip, (cx, cy, cz), fn_total, in_contact, r, _ZERO3, _ZERO3, R)
        return f_tip, n_tip, r

    def _tool_may_touch(self, x: list) -> bool:
        """Whether the tool can be in contact with a plane, from the CoM position alone (the
        tool is within ``_tool_reach`` of it): if not, the contact loop would find no contact,
        so the tool kinematics can be skipped."""
        px, py, pz = x[0], x[1], x[2]
        reach = self._tool_reach
        for (p0, n, _k, _c, _mu, _ct, _vs, thick, patch) in self._planes:
            # The tool's penetration depth lies in [depth_com - reach, depth_com + reach].
            depth_com = (p0[0] - px) * n[0] + (p0[1] - py) * n[1] + (p0[2] - pz) * n[2]
            if depth_com + reach <= 0.0 or depth_com - reach > thick:
                continue
            if patch is not None:
                u, w, hu, hw = patch
                dx, dy, dz = px - p0[0], py - p0[1], pz - p0[2]
                if abs(dx * u[0] + dy * u[1] + dz * u[2]) > hu + reach or abs(dx * w[0] + dy * w[1] + dz * w[2]) > hw + reach:
                    continue
            return True
        return False

    def _body_wrench(self, t: float, x: list, R: tuple):
        """Force (NED, at the CoM) and torque (NED, about the CoM) on the vehicle body."""
        Fx, Fy, Fz = self._ext_f
        Nx, Ny, Nz = self._ext_n
        if self._wind is not None:
            # Wind.force(t), on the floats kept at construction
            wfx, wfy, wfz, gx, gy, gz, omega_gust = self._wind
            sg = math.sin(omega_gust * t)
            Fx, Fy, Fz = Fx + (wfx + gx * sg), Fy + (wfy + gy * sg), Fz + (wfz + gz * sg)
        for (t0, t1, dfx, dfy, dfz, dnx, dny, dnz) in self._body_schedule:
            if t0 <= t and (t1 is None or t < t1):  # Disturbance.active
                Fx, Fy, Fz = Fx + dfx, Fy + dfy, Fz + dfz
                Nx, Ny, Nz = Nx + dnx, Ny + dny, Nz + dnz
        g = self.world.ground
        if g is not None and x[2] + self._feet_reach > g.z_ned:
            k, c, mu, vs, z0 = g.stiffness, g.damping, g.friction, g.slip_velocity, g.z_ned
            vx, vy, vz = x[3], x[4], x[5]
            ox, oy, oz = x[10], x[11], x[12]
            for (a, b, e) in self._feet:
                # foot offset in NED
                rx = R[0] * a + R[1] * b + R[2] * e
                ry = R[3] * a + R[4] * b + R[5] * e
                rz = R[6] * a + R[7] * b + R[8] * e
                depth = x[2] + rz - z0
                if depth <= 0.0:
                    continue
                # foot velocity: v + R (omega x r_frd)
                ux, uy, uz = oy * e - oz * b, oz * a - ox * e, ox * b - oy * a
                fvx = vx + R[0] * ux + R[1] * uy + R[2] * uz
                fvy = vy + R[3] * ux + R[4] * uy + R[5] * uz
                fvz = vz + R[6] * ux + R[7] * uy + R[8] * uz
                fn = k * depth + c * fvz
                if fn <= 0.0:
                    continue
                s = mu * fn / math.sqrt(fvx * fvx + fvy * fvy + vs * vs)
                gx, gy, gz = -s * fvx, -s * fvy, -fn
                Fx, Fy, Fz = Fx + gx, Fy + gy, Fz + gz
                Nx += ry * gz - rz * gy
                Ny += rz * gx - rx * gz
                Nz += rx * gy - ry * gx
        f_body, n_body = (Fx, Fy, Fz), (Nx, Ny, Nz)
        e = self._env
        self._env = e[:6] + (f_body, n_body, e[8])
        return f_body, n_body

    # -- engines ---------------------------------------------------------------------
    def _mujoco_step(self, f, tau, f_tip, n_tip, r_tool, f_body, n_body) -> None:
        mj, m, d = self._mj, self._mjm, self._mjd
        if self._mj_ctrl_packed:
            self._mj_ctrl[:] = tau + f
        else:
            d.ctrl[0:3] = tau
            d.ctrl[self._mj_thrust0:self._mj_thrust0 + 4] = f
        body = f_body + n_body
        if body != self._xfrc_body:  # MuJoCo only reads it; most steps in the air it stays zero
            self._mj_xfrc[self._mj_vehicle] = body
            self._xfrc_body = body
        qfrc = self._mj_qfrc
        if f_tip[0] or f_tip[1] or f_tip[2] or n_tip[0] or n_tip[1] or n_tip[2]:
            x = self._xl  # the state at the start of the step: qpos[0:3] as floats
            if not (f_tip[0] or f_tip[1] or f_tip[2]):
                # Torque only: the kinematics below has not run yet.
                mj.mj_kinematics(m, d)
                mj.mj_comPos(m, d)
            p = self._mj_p
            p[0], p[1], p[2] = x[0] + r_tool[0], x[1] + r_tool[1], x[2] + r_tool[2]
            fv, nv = self._mj_f, self._mj_n
            fv[0], fv[1], fv[2] = f_tip
            nv[0], nv[1], nv[2] = n_tip
            qfrc.fill(0.0)
            mj.mj_applyFT(m, d, fv, nv, p, self._mj_link3, qfrc)
            self._qfrc_dirty = True
        elif getattr(self, "_qfrc_dirty", False):
            qfrc[:] = 0.0
            self._qfrc_dirty = False
        mj.mj_step(m, d)

    def _rk4_step(self, f, tau, f_tip, n_tip, f_body, n_body) -> None:
        x = self._x
        dt = self.dt
        has_tip = bool(f_tip[0] or f_tip[1] or f_tip[2] or n_tip[0] or n_tip[1] or n_tip[2])
        ft = np.array(f_tip) if has_tip else None
        nt = np.array(n_tip) if has_tip else None
        fb = np.array(f_body)
        nb = np.array(n_body)
        th = np.array(f)
        tq = np.array(tau)
        k1 = self._xdot(x, th, tq, ft, nt, fb, nb)
        k2 = self._xdot(x + 0.5 * dt * k1, th, tq, ft, nt, fb, nb)
        k3 = self._xdot(x + 0.5 * dt * k2, th, tq, ft, nt, fb, nb)
        k4 = self._xdot(x + dt * k3, th, tq, ft, nt, fb, nb)
        out = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        qn = out[6:10]
        out[6:10] = qn / math.sqrt(float(qn @ qn))
        self._x = out

    def _xdot(self, x, thrusts, tau, f_tip_ned, n_tip_ned, f_body_ned, n_body_ned) -> np.ndarray:
        """CoupledModel's state derivative with an extra wrench on the vehicle body (NED,
        force at the CoM and torque about it): rows 0-5 of ``M u + b`` are the wrench the
        body's external forces supply (FRD), so it adds to the rotors' wrench."""
        cm = self.model
        w, qx, qy, qz = (float(v) for v in x[6:10])
        R = np.array(rotmat9(w, qx, qy, qz)).reshape(3, 3)
        RT = R.T
        f_tip = None if f_tip_ned is None else RT @ f_tip_ned
        n_tip = None if n_tip_ned is None else RT @ n_tip_ned
        force_frd, torque_frd = cm.mixer.wrench(thrusts)
        rhs = np.empty(9)
        rhs[0:3] = force_frd + RT @ f_body_ned
        rhs[3:6] = torque_frd + RT @ n_body_ned
        rhs[6:9] = tau - cm.damping * x[16:19]
        u = np.linalg.solve(cm.mass_matrix(x[13:16]), rhs - cm.bias(x, f_tip, n_tip))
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

