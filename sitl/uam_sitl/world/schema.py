"""The world's schema: what the world does to the vehicle, as frozen dataclasses that validate
themselves (:class:`~.checks.WorldError` on a bad value).

Contact planes and their changes in flight, disturbance wrenches, wind, ground, the
vehicle the plant really flies (named model errors, payloads) and :class:`World`, which
holds them with the sensors (:mod:`.sensor_config`) and the initial state. Frames and units:
NED world, FRD body at the vehicle CoM, SI units, angles in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uam_fc.config import VehicleParams

from .checks import WorldError, choice, finite_vec3, invalid, number, positive_scales
from .sensor_config import SensorConfig

__all__ = [
    "PlaneChange",
    "ContactPlane",
    "Disturbance",
    "Wind",
    "Ground",
    "VehicleErrors",
    "Payload",
    "World",
    "ramp_schedule",
    "check_thickness",
]


@dataclass(frozen=True, slots=True)
class PlaneChange:
    """A change of a contact plane in flight (``world.contact_planes[i].changes[j]``).

    From ``t_s`` (s, simulated time, >= 0) over ``ramp_s`` (s, >= 0; 0: a step) the plane's
    ``stiffness`` (N/m, > 0) goes linearly from its value at ``t_s`` to this one, and its
    ``offset_m`` (m) - the plane's displacement along its own ``normal_ned`` from its
    original position: positive out of the surface towards the tool (the tool penetrates
    deeper), negative the surface recedes - likewise. ``None``: this change leaves that
    value alone (an earlier change's ramp of it goes on). See :meth:`ContactPlane.state_at`.
    """

    t_s: float
    ramp_s: float = 0.0
    stiffness: float | None = None
    offset_m: float | None = None

    def __post_init__(self):
        where = "contact_plane.changes"
        object.__setattr__(self, "t_s", number(self.t_s, where, "t_s", ge=0.0))
        object.__setattr__(self, "ramp_s", number(self.ramp_s, where, "ramp_s", ge=0.0))
        if self.stiffness is None and self.offset_m is None:
            raise invalid(where, None, "give stiffness and/or offset")
        if self.stiffness is not None:
            object.__setattr__(self, "stiffness", number(self.stiffness, where, "stiffness", gt=0.0))
        if self.offset_m is not None:
            object.__setattr__(self, "offset_m", number(self.offset_m, where, "offset_m"))


def ramp_schedule(base: float, entries: tuple, t_s: float) -> tuple[float, float]:
    """``(value, rate)`` at ``t_s`` (s) of a quantity that starts at ``base`` and is changed by
    ``entries``, ``(t_i, ramp_i, target_i)`` in increasing ``t_i``: from ``t_i`` it goes
    linearly over ``ramp_i`` from its value at ``t_i`` to ``target_i`` (``ramp_i = 0``: at
    once). A change that starts while an earlier one still ramps takes over from the value
    reached. ``rate``: the time derivative (per s) there, 0 outside ramps. Pure: a function
    of time only."""
    v = base
    rate = 0.0
    n = len(entries)
    for i in range(n):
        t0, ramp, target = entries[i]
        if t_s < t0:
            break
        # the end of this entry's influence: the next entry's start, if it has started
        t1 = entries[i + 1][0] if i + 1 < n and entries[i + 1][0] <= t_s else t_s
        if ramp <= 0.0 or t1 - t0 >= ramp:
            v, rate = target, 0.0
        else:
            rate = (target - v) / ramp
            v += rate * (t1 - t0)
    return v, rate


def check_thickness(thickness) -> None:
    """A contact plane's ``thickness`` (m) must be > 0 (``inf``: any depth); else
    :class:`~.checks.WorldError`. The loader checks an infinite plane's with it too: the
    plane itself ignores it."""
    if not (thickness > 0.0):
        raise invalid("contact_plane", "thickness", "must be > 0.0", thickness)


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

    ``changes``: :class:`PlaneChange` entries in increasing ``t_s`` (default none): the
    plane's stiffness and its offset along ``normal_ned`` as functions of time
    (:meth:`state_at`); ``point_ned`` and ``stiffness`` are the values before the first.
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
    changes: tuple[PlaneChange, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "point_ned", finite_vec3(self.point_ned, "contact_plane.point_ned"))
        changes = tuple(self.changes)
        for j, c in enumerate(changes):
            if not isinstance(c, PlaneChange):
                raise WorldError(f"contact_plane.changes[{j}]: must be a PlaneChange, got {type(c).__name__}")
            if j and not c.t_s > changes[j - 1].t_s:
                raise invalid(
                    "contact_plane",
                    f"changes[{j}].t_s",
                    f"must be > changes[{j - 1}].t_s ({changes[j - 1].t_s}): changes in increasing time",
                )
        object.__setattr__(self, "changes", changes)
        n = np.array(self.normal_ned, dtype=float).reshape(-1)
        norm = float(np.linalg.norm(n)) if n.shape == (3,) else 0.0
        if not (norm > 0.0 and math.isfinite(norm)):
            raise WorldError(f"contact_plane.normal_ned: must be a non-zero 3-vector, got {self.normal_ned!r}")
        object.__setattr__(self, "normal_ned", finite_vec3(n / norm, "contact_plane.normal_ned"))
        for name, bound in (
            ("stiffness", "gt"),
            ("damping", "ge"),
            ("friction", "ge"),
            ("viscous_friction", "ge"),
            ("slip_velocity", "gt"),
        ):
            object.__setattr__(self, name, number(getattr(self, name), "contact_plane", name, **{bound: 0.0}))
        check_thickness(self.thickness)
        if self.size is not None:
            if len(self.size) != 2:
                raise invalid("contact_plane", "size", f"must be two positive lengths, got {self.size!r}")
            for i, v in enumerate(self.size):
                number(float(v), "contact_plane", f"size[{i}]", gt=0.0)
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

    def schedules(self) -> tuple[tuple, tuple]:
        """``(stiffness entries, offset entries)`` of :func:`ramp_schedule`: ``(t_s, ramp_s,
        target)`` of the changes that give each value (the environment keeps them as floats)."""
        k = tuple((c.t_s, c.ramp_s, c.stiffness) for c in self.changes if c.stiffness is not None)
        o = tuple((c.t_s, c.ramp_s, c.offset_m) for c in self.changes if c.offset_m is not None)
        return k, o

    def state_at(self, t_s: float) -> tuple[float, float, float]:
        """``(stiffness N/m, offset m, offset rate m/s)`` at time ``t_s`` (s) after the changes;
        the offset is the surface's displacement along ``normal_ned`` from ``point_ned``."""
        k, o = self.schedules()
        offset, rate = ramp_schedule(0.0, o, t_s)
        return ramp_schedule(self.stiffness, k, t_s)[0], offset, rate


@dataclass(frozen=True, slots=True)
class Disturbance:
    """A wrench the environment applies over ``[t_start, t_end)`` (s, simulated time;
    ``t_end=None``: until the end): ``force_ned`` N, ``torque_ned`` N m, NED, at ``at`` =
    ``"end_effector"`` (the tool point) or ``"vehicle"`` (the vehicle CoM, torque about it)."""

    t_start: float
    t_end: float | None = None
    force_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    torque_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    at: str = "end_effector"

    def __post_init__(self):
        choice(self.at, "disturbance", "at", ("end_effector", "vehicle"))
        object.__setattr__(self, "t_start", number(self.t_start, "disturbance", "t_start", ge=0.0))
        if self.t_end is not None:
            t_end = number(self.t_end, "disturbance", "t_end")
            if not t_end > self.t_start:
                raise invalid("disturbance", "t_end", f"must be > t_start ({self.t_start}) or null", t_end)
            object.__setattr__(self, "t_end", t_end)
        object.__setattr__(self, "force_ned", finite_vec3(self.force_ned, "disturbance.force_ned"))
        object.__setattr__(self, "torque_ned", finite_vec3(self.torque_ned, "disturbance.torque_ned"))

    def active(self, t_s: float) -> bool:
        return self.t_start <= t_s and (self.t_end is None or t_s < self.t_end)


@dataclass(frozen=True, slots=True)
class Wind:
    """Force on the vehicle CoM (NED, N): ``force_ned + gust_ned sin(2 pi gust_frequency_hz t)``."""

    force_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    gust_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    gust_frequency_hz: float = 0.2

    def __post_init__(self):
        object.__setattr__(self, "force_ned", finite_vec3(self.force_ned, "wind.force_ned"))
        object.__setattr__(self, "gust_ned", finite_vec3(self.gust_ned, "wind.gust_ned"))
        object.__setattr__(
            self, "gust_frequency_hz", number(self.gust_frequency_hz, "wind", "gust_frequency_hz", ge=0.0)
        )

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
        object.__setattr__(self, "z_ned", number(self.z_ned, "ground", "z_ned"))
        if self.feet_frd is not None:
            feet = np.array(self.feet_frd, dtype=float)
            if feet.ndim != 2 or feet.shape[1] != 3 or feet.shape[0] < 1 or not np.all(np.isfinite(feet)):
                raise WorldError(f"ground.feet_frd: must be a list of 3-vectors, got {self.feet_frd!r}")
            feet.setflags(write=False)
            object.__setattr__(self, "feet_frd", feet)
        for name, bound in (("stiffness", "gt"), ("damping", "ge"), ("friction", "ge"), ("slip_velocity", "gt")):
            object.__setattr__(self, name, number(getattr(self, name), "ground", name, **{bound: 0.0}))


@dataclass(frozen=True, slots=True)
class VehicleErrors:
    """Named perturbations of the vehicle the plant flies (``world.vehicle_errors``); the
    defaults change nothing. The controller keeps its own vehicle file: these are the
    differences between its belief and the truth.

    ``mass_scale``: body mass (the quadrotor without the arm). ``inertia_scale`` (3, FRD
    axes): body inertia ``S I S`` with ``S = diag(sqrt(s))``, so a diagonal inertia's entries
    scale by ``s``. ``com_offset_frd`` (m, FRD): the body's true CoM relative to the point the
    controller believes is its CoM; the plant's body frame sits at the true CoM, so the rotor
    positions and the arm mount move by ``-com_offset_frd`` in it. ``arm_mass_scale``: every
    link's mass (not its inertia about its CoM). ``arm_com_offset`` (3 x 3, m): added to each
    link's CoM, in that link's frame. ``thrust_scale`` (4): each rotor's thrust (and with it
    its drag torque, ``k_m`` times the thrust); a single number scales all four.
    ``motor_time_constant`` (s) or ``None``: replaces the motors' first-order lag.
    ``servo_kp_scale``: the servos' position gain ``kp``.
    """

    mass_scale: float = 1.0
    inertia_scale: tuple = (1.0, 1.0, 1.0)
    com_offset_frd: np.ndarray = field(default_factory=lambda: np.zeros(3))
    arm_mass_scale: float = 1.0
    arm_com_offset: tuple = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    thrust_scale: tuple = (1.0, 1.0, 1.0, 1.0)
    motor_time_constant: float | None = None
    servo_kp_scale: float = 1.0

    def __post_init__(self):
        where = "vehicle_errors"
        object.__setattr__(self, "mass_scale", number(self.mass_scale, where, "mass_scale", gt=0.0))
        object.__setattr__(self, "inertia_scale", positive_scales(self.inertia_scale, 3, where, "inertia_scale"))
        object.__setattr__(self, "com_offset_frd", finite_vec3(self.com_offset_frd, "vehicle_errors.com_offset_frd"))
        object.__setattr__(self, "arm_mass_scale", number(self.arm_mass_scale, where, "arm_mass_scale", gt=0.0))
        offsets = tuple(self.arm_com_offset)
        if len(offsets) != 3:
            raise WorldError(f"vehicle_errors.arm_com_offset: must be 3 vectors (one per link), got {offsets!r}")
        object.__setattr__(
            self,
            "arm_com_offset",
            tuple(tuple(finite_vec3(v, f"vehicle_errors.arm_com_offset[{i}]").tolist()) for i, v in enumerate(offsets)),
        )
        object.__setattr__(self, "thrust_scale", positive_scales(self.thrust_scale, 4, where, "thrust_scale"))
        if self.motor_time_constant is not None:
            tau = number(self.motor_time_constant, where, "motor_time_constant", gt=0.0)
            object.__setattr__(self, "motor_time_constant", tau)
        object.__setattr__(self, "servo_kp_scale", number(self.servo_kp_scale, where, "servo_kp_scale", gt=0.0))

    @property
    def nominal(self) -> bool:
        """Nothing is changed (every field at its default)."""
        return (
            self.mass_scale == 1.0
            and self.inertia_scale == (1.0, 1.0, 1.0)
            and not np.any(self.com_offset_frd)
            and self.arm_mass_scale == 1.0
            and not any(any(v) for v in self.arm_com_offset)
            and self.thrust_scale == (1.0, 1.0, 1.0, 1.0)
            and self.motor_time_constant is None
            and self.servo_kp_scale == 1.0
        )


_TRIANGLE = "no rigid body has these principal moments (each must be <= the sum of the other two)"


def _principal_moments_ok(a: float, b: float, c: float) -> bool:
    """The triangle inequality of principal moments (1e-9 relative slack, as the vehicle file's)."""
    tol = 1e-9 * max(a, b, c)
    return a + b >= c - tol and b + c >= a - tol and a + c >= b - tol


@dataclass(frozen=True, slots=True)
class Payload:
    """A payload rigidly attached to link 3 while held, ``t_grasp <= t < t_release`` (s,
    simulated time; ``t_release=None``: kept to the end). The controller is not told.

    ``mass`` (kg, > 0); ``com`` (m): its CoM in arm frame 3, relative to the tool point;
    ``inertia`` (kg m^2, >= 0): ``[Ixx, Iyy, Izz]`` about its CoM along frame 3's axes
    (zeros: a point mass).
    """

    mass: float
    t_grasp: float = 0.0
    t_release: float | None = None
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self):
        object.__setattr__(self, "mass", number(self.mass, "payload", "mass", gt=0.0))
        object.__setattr__(self, "t_grasp", number(self.t_grasp, "payload", "t_grasp", ge=0.0))
        if self.t_release is not None:
            t_release = number(self.t_release, "payload", "t_release")
            if not t_release > self.t_grasp:
                raise invalid("payload", "t_release", f"must be > t_grasp ({self.t_grasp}) or null", t_release)
            object.__setattr__(self, "t_release", t_release)
        object.__setattr__(self, "com", finite_vec3(self.com, "payload.com"))
        inertia = finite_vec3(self.inertia, "payload.inertia")
        a, b, c = inertia.tolist()
        for i, moment in enumerate((a, b, c)):
            number(moment, "payload", f"inertia[{i}]", ge=0.0)
        if not _principal_moments_ok(a, b, c):
            raise invalid("payload", "inertia", _TRIANGLE, inertia.tolist())
        object.__setattr__(self, "inertia", inertia)

    def held(self, t_s: float) -> bool:
        """Attached at time ``t_s``."""
        return self.t_grasp <= t_s and (self.t_release is None or t_s < self.t_release)


@dataclass(frozen=True, slots=True)
class World:
    """Everything the world does to the vehicle; only the plant reads it.

    ``seed``: sensor noise seed. ``contact_planes``, ``disturbances``: see
    :class:`ContactPlane`, :class:`Disturbance`. ``sensors``: :class:`SensorConfig`.
    ``wind``: :class:`Wind` or ``None``. ``ground``: :class:`Ground` or ``None`` (free
    space). Initial state: vehicle CoM at ``initial_p_ned`` (m), level with heading
    ``initial_yaw`` (rad), at rest, joint angles ``initial_q_arm`` (rad).

    The vehicle the plant flies (:func:`uam_sitl.vehicle_truth.plant_vehicle`): ``vehicle``
    (:class:`~uam_fc.config.VehicleParams`) or ``None`` for the mission's own, perturbed by
    ``vehicle_errors`` (:class:`VehicleErrors`), with the ``payloads``
    (:class:`Payload`) attached to link 3 while held.
    """

    contact_planes: tuple[ContactPlane, ...] = ()
    disturbances: tuple[Disturbance, ...] = ()
    sensors: SensorConfig = field(default_factory=SensorConfig)
    wind: Wind | None = None
    ground: Ground | None = field(default_factory=Ground)
    initial_p_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    initial_yaw: float = 0.0
    initial_q_arm: np.ndarray = field(default_factory=lambda: np.zeros(3))
    seed: int = 0
    vehicle: VehicleParams | None = None
    vehicle_errors: VehicleErrors = field(default_factory=VehicleErrors)
    payloads: tuple[Payload, ...] = ()

    def __post_init__(self):
        if self.vehicle is not None and not isinstance(self.vehicle, VehicleParams):
            raise WorldError(f"world.vehicle: must be a VehicleParams or None, got {type(self.vehicle).__name__}")
        if not isinstance(self.vehicle_errors, VehicleErrors):
            raise WorldError(f"world.vehicle_errors: must be a VehicleErrors, got {type(self.vehicle_errors).__name__}")
        payloads = tuple(self.payloads)
        for k, p in enumerate(payloads):
            if not isinstance(p, Payload):
                raise WorldError(f"world.payloads[{k}]: must be a Payload, got {type(p).__name__}")
        object.__setattr__(self, "payloads", payloads)
        planes = tuple(self.contact_planes)
        for k, p in enumerate(planes):
            if not isinstance(p, ContactPlane):
                raise WorldError(f"world.contact_planes[{k}]: must be a ContactPlane, got {type(p).__name__}")
        dists = tuple(self.disturbances)
        for k, d in enumerate(dists):
            if not isinstance(d, Disturbance):
                raise WorldError(f"world.disturbances[{k}]: must be a Disturbance, got {type(d).__name__}")
        if not isinstance(self.sensors, SensorConfig):
            raise WorldError(f"world.sensors: must be a SensorConfig, got {type(self.sensors).__name__}")
        if self.wind is not None and not isinstance(self.wind, Wind):
            raise WorldError(f"world.wind: must be a Wind or None, got {type(self.wind).__name__}")
        if self.ground is not None and not isinstance(self.ground, Ground):
            raise WorldError(f"world.ground: must be a Ground or None, got {type(self.ground).__name__}")
        object.__setattr__(self, "contact_planes", planes)
        object.__setattr__(self, "disturbances", dists)
        object.__setattr__(self, "initial_p_ned", finite_vec3(self.initial_p_ned, "world.initial_p_ned"))
        object.__setattr__(self, "initial_q_arm", finite_vec3(self.initial_q_arm, "world.initial_q_arm"))
        if not isinstance(self.initial_yaw, (int, float)) or not math.isfinite(self.initial_yaw):
            raise WorldError(f"world.initial_yaw: must be a finite number, got {self.initial_yaw!r}")
        object.__setattr__(self, "initial_yaw", float(self.initial_yaw))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise invalid("world", "seed", f"must be an integer, got {self.seed!r}")
        if self.seed < 0:
            raise invalid("world", "seed", "must be >= 0", self.seed)
