"""Vehicle configuration: YAML loaded once into frozen dataclasses, validated at load.

``load_vehicle(path)`` reads ``config/vehicle.yaml`` (format documented in that file and in
the README). Every error raises :class:`ConfigError` whose message names the file and the
key path, e.g. ``config/vehicle.yaml: arm.links[1].mass: must be > 0, got -0.1``.

All quantities are SI (kg, m, s, rad, N). Vectors are read-only ``numpy`` arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .geometry import rpy_to_rotmat

__all__ = [
    "ConfigError",
    "RotorParams",
    "MotorParams",
    "JointParams",
    "LinkParams",
    "ArmParams",
    "WristParams",
    "ServoParams",
    "VehicleParams",
    "load_vehicle",
    "vehicle_from_dict",
    "load_yaml",
    "Reader",
]


class ConfigError(ValueError):
    """A configuration or mission file is invalid; the message names the file and key."""


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


class Reader:
    """Typed, validating access to one mapping of a YAML document.

    Each accessor removes the key it reads; :meth:`done` then rejects keys nobody read,
    so unknown keys fail at load. Messages carry ``<file>: <key.path>: <what is wrong>``.
    """

    def __init__(self, data: Any, source: str, path: str = ""):
        self.source = source
        self.path = path
        if not isinstance(data, dict):
            self.fail(f"must be a mapping, got {type(data).__name__}")
        self._data = dict(data)

    # -- error plumbing -------------------------------------------------------------
    def key_path(self, key: str | int | None = None) -> str:
        if key is None:
            return self.path or "<top>"
        if isinstance(key, int):
            return f"{self.path}[{key}]"
        return f"{self.path}.{key}" if self.path else key

    def fail(self, message: str, key: str | int | None = None):
        raise ConfigError(f"{self.source}: {self.key_path(key)}: {message}")

    # -- structure ------------------------------------------------------------------
    def has(self, key: str) -> bool:
        return key in self._data

    def raw(self, key: str, default: Any = ...) -> Any:
        if key not in self._data:
            if default is ...:
                self.fail("missing key", key)
            return default
        return self._data.pop(key)

    def section(self, key: str, default: Any = ...) -> Reader:
        value = self.raw(key, default)
        return Reader(value, self.source, self.key_path(key))

    def sections(self, key: str, min_len: int = 0, max_len: int | None = None, exact: int | None = None):
        value = self.raw(key)
        if not isinstance(value, list):
            self.fail(f"must be a list, got {type(value).__name__}", key)
        if exact is not None and len(value) != exact:
            self.fail(f"must have exactly {exact} entries, got {len(value)}", key)
        if len(value) < min_len or (max_len is not None and len(value) > max_len):
            self.fail(f"must have {min_len}..{max_len} entries, got {len(value)}", key)
        base = self.key_path(key)
        return [Reader(v, self.source, f"{base}[{i}]") for i, v in enumerate(value)]

    def done(self) -> None:
        if self._data:
            names = ", ".join(sorted(str(k) for k in self._data))
            self.fail(f"unknown key(s): {names}")

    # -- scalars --------------------------------------------------------------------
    def _number(self, value: Any, key: str | int) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(f"must be a number, got {value!r}", key)
        value = float(value)
        if not math.isfinite(value):
            self.fail(f"must be finite, got {value}", key)
        return value

    def float(self, key: str, default: Any = ..., *, gt=None, ge=None, lt=None, le=None) -> float:
        value = self._number(self.raw(key, default), key)
        _check_range(self, key, value, gt, ge, lt, le)
        return value

    def int(self, key: str, default: Any = ..., *, ge=None, le=None) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(f"must be an integer, got {value!r}", key)
        _check_range(self, key, value, None, ge, None, le)
        return value

    def bool(self, key: str, default: Any = ...) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            self.fail(f"must be true or false, got {value!r}", key)
        return value

    def str(self, key: str, default: Any = ..., *, choices=None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            self.fail(f"must be a string, got {value!r}", key)
        if choices is not None and value not in choices:
            self.fail(f"must be one of {', '.join(choices)}; got {value!r}", key)
        return value

    def vector(self, key: str, length: int | tuple[int, ...], default: Any = ..., *, gt=None, ge=None) -> np.ndarray:
        value = self.raw(key, default)
        lengths = (length,) if isinstance(length, int) else length
        if not isinstance(value, (list, tuple)) or len(value) not in lengths:
            want = " or ".join(str(n) for n in lengths)
            self.fail(f"must be a list of {want} numbers, got {value!r}", key)
        out = [self._number(v, f"{key}[{i}]") for i, v in enumerate(value)]
        for i, v in enumerate(out):
            _check_range(self, f"{key}[{i}]", v, gt, ge, None, None)
        return _frozen(out)

    def matrix3(self, key: str) -> np.ndarray:
        """A 3x3 matrix given as a nested list, or a 3-list meaning its diagonal."""
        value = self.raw(key)
        if isinstance(value, (list, tuple)) and len(value) == 3 and all(isinstance(r, (list, tuple)) for r in value):
            rows = []
            for r in value:
                if len(r) != 3:
                    self.fail(f"must be 3 numbers (diagonal) or a 3x3 nested list, got {value!r}", key)
                rows.append([self._number(v, key) for v in r])
            return _frozen(rows)
        if isinstance(value, (list, tuple)) and len(value) == 3:
            return _frozen(np.diag([self._number(v, key) for v in value]))
        self.fail(f"must be 3 numbers (diagonal) or a 3x3 nested list, got {value!r}", key)


def _check_range(reader: Reader, key, value, gt, ge, lt, le) -> None:
    if gt is not None and not value > gt:
        reader.fail(f"must be > {gt}, got {value}", key)
    if ge is not None and not value >= ge:
        reader.fail(f"must be >= {ge}, got {value}", key)
    if lt is not None and not value < lt:
        reader.fail(f"must be < {lt}, got {value}", key)
    if le is not None and not value <= le:
        reader.fail(f"must be <= {le}, got {value}", key)


def check_inertia(reader: Reader, key: str, inertia: np.ndarray) -> None:
    """Reject an inertia tensor that no rigid body can have.

    Symmetric (to 1e-12 relative), positive definite, and principal moments obeying the
    triangle inequality ``I1 + I2 >= I3`` (with a 1e-9 relative tolerance).
    """
    scale = float(np.max(np.abs(inertia))) or 1.0
    if not np.allclose(inertia, inertia.T, rtol=0.0, atol=1e-12 * scale):
        reader.fail(f"inertia must be symmetric, got {inertia.tolist()}", key)
    eig = np.linalg.eigvalsh(inertia)
    if not eig[0] > 0.0:
        reader.fail(f"inertia must be positive definite, principal moments {eig.tolist()}", key)
    if eig[0] + eig[1] < eig[2] * (1.0 - 1e-9):
        reader.fail(
            f"inertia violates the triangle inequality: principal moments {eig.tolist()} "
            f"({eig[0]:.6g} + {eig[1]:.6g} < {eig[2]:.6g})",
            key,
        )


# ----------------------------------------------------------------------------------
# Dataclasses
# ----------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class RotorParams:
    """One rotor. ``position_frd`` (m) relative to the vehicle CoM; thrust acts along -z FRD.

    ``spin`` is +1 for a rotor turning counter-clockwise seen from above (its drag
    torque on the body is then +z FRD, i.e. positive yaw), -1 for clockwise.
    """

    position_frd: np.ndarray
    spin: int


@dataclass(frozen=True, slots=True)
class MotorParams:
    """Rotor/motor model shared by all rotors.

    thrust = ``thrust_coefficient`` * speed^2 (N, speed in rad/s);
    drag torque = ``torque_coefficient`` * thrust (N m, ``torque_coefficient`` in m);
    speed = ``min_speed`` + command * (``max_speed`` - ``min_speed``), command in [0, 1];
    first-order speed response with ``time_constant`` (s).
    """

    thrust_coefficient: float
    torque_coefficient: float
    min_speed: float
    max_speed: float
    time_constant: float

    @property
    def max_thrust(self) -> float:
        """Thrust of one rotor at full command (N)."""
        return self.thrust_coefficient * self.max_speed**2

    @property
    def min_thrust(self) -> float:
        """Thrust of one rotor at zero command (N)."""
        return self.thrust_coefficient * self.min_speed**2


@dataclass(frozen=True, slots=True)
class JointParams:
    """Craig modified DH row of joint i: ``Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)``.

    ``theta_i = q_i + theta_offset``; ``limits`` (rad) bound ``q_i``.
    """

    alpha: float
    a: float
    d: float
    theta_offset: float
    limits: tuple[float, float]


@dataclass(frozen=True, slots=True)
class LinkParams:
    """Link i: ``mass`` (kg), ``com`` (m, frame i), ``inertia`` (kg m^2, 3x3 about the CoM, frame i)."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True, slots=True)
class WristParams:
    """The wrist force/torque sensor and the tool beyond it (``arm.wrist``), all in frame 3.

    The sensor sits on link 3 at ``sensor_position`` (m) with its axes along frame 3's; what
    lies beyond it - the tool: ``tool_mass`` (kg), its CoM ``tool_com`` (m) and ``tool_inertia``
    (kg m^2, 3x3 about that CoM) - is *part of* link 3: ``links[2]`` already holds its mass and
    inertia, so these values change no dynamics. They say what the sensor carries: it reads
    the contact force plus the tool's weight and inertia, ``m_tool (g - a_tool_com)``.
    """

    sensor_position: np.ndarray
    tool_mass: float
    tool_com: np.ndarray
    tool_inertia: np.ndarray


@dataclass(frozen=True, slots=True)
class ArmParams:
    """The 3-DOF serial arm. Frame 0 is fixed to the body at the mount."""

    mount_position: np.ndarray  # frame 0 origin in FRD, relative to the vehicle CoM, m
    mount_rpy: np.ndarray  # frame 0 orientation in FRD, rad
    joints: tuple[JointParams, ...]
    links: tuple[LinkParams, ...]
    tool: np.ndarray  # end-effector point in frame 3, m
    wrist: WristParams | None = None  # None: a massless tool (no sensor model)

    @property
    def R_frd_0(self) -> np.ndarray:
        """Rotation mapping frame-0 vectors into the body frame (FRD)."""
        return rpy_to_rotmat(self.mount_rpy)

    @property
    def mass(self) -> float:
        return float(sum(link.mass for link in self.links))


@dataclass(frozen=True, slots=True)
class ServoParams:
    """Joint position servos (shared by the three joints; the plant reads them).

    torque = clip(``kp`` (q_sp - q) - ``kd`` qdot, +-``max_torque``), speed limited to
    ``max_speed``; ``armature`` is the rotor inertia reflected to the joint (kg m^2),
    ``damping`` the joint's viscous friction (N m s/rad).
    """

    kp: float
    kd: float
    max_torque: float
    max_speed: float
    armature: float
    damping: float


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """The whole aerial manipulator: quadrotor body, rotors, arm, servos."""

    name: str
    mass: float  # kg, quadrotor without the arm
    inertia: np.ndarray  # kg m^2, 3x3 about the vehicle CoM, FRD
    rotors: tuple[RotorParams, ...]
    motor: MotorParams
    arm: ArmParams
    servos: ServoParams
    gravity: float  # m/s^2, magnitude; g_ned = (0, 0, gravity)
    source: str = "<dict>"

    @property
    def total_mass(self) -> float:
        return self.mass + self.arm.mass

    @property
    def g_ned(self) -> np.ndarray:
        return np.array((0.0, 0.0, self.gravity))


# ----------------------------------------------------------------------------------
# Loading
# ----------------------------------------------------------------------------------
# libyaml's loader when PyYAML was built with it (the same safe subset, ~7x faster: every
# process of a SITL run parses four files at start-up).
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def load_yaml(path: str | Path) -> Any:
    """Parse a YAML file, turning I/O and syntax errors into :class:`ConfigError`."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        return yaml.load(text, Loader=_YAML_LOADER)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError(f"{path}: invalid YAML{where}: {getattr(exc, 'problem', exc)}") from None


def load_vehicle(path: str | Path) -> VehicleParams:
    """Load and validate a vehicle file (see ``config/vehicle.yaml``)."""
    return vehicle_from_dict(load_yaml(path), str(path))


def vehicle_from_dict(data: Any, source: str = "<dict>") -> VehicleParams:
    """Validate a parsed vehicle document; ``source`` names it in error messages."""
    top = Reader(data, source)
    v = top.section("vehicle")
    name = v.str("name", "uam")
    mass = v.float("mass", gt=0.0)
    inertia = v.matrix3("inertia")
    check_inertia(v, "inertia", inertia)
    rotors = []
    for r in v.sections("rotors", min_len=4, max_len=8):
        pos = r.vector("position", 3)
        spin_name = r.str("spin", choices=("ccw", "cw"))
        r.done()
        rotors.append(RotorParams(pos, 1 if spin_name == "ccw" else -1))
    m = v.section("motor")
    min_speed = m.float("min_speed", ge=0.0)
    motor = MotorParams(
        thrust_coefficient=m.float("thrust_coefficient", gt=0.0),
        torque_coefficient=m.float("torque_coefficient", gt=0.0),
        min_speed=min_speed,
        max_speed=m.float("max_speed", gt=min_speed),
        time_constant=m.float("time_constant", gt=0.0, le=1.0),
    )
    m.done()
    v.done()

    a = top.section("arm")
    mount_position = a.vector("mount_position", 3)
    mount_rpy = a.vector("mount_rpy", 3)
    joints = []
    for j in a.sections("joints", exact=3):
        limits = j.vector("limits", 2)
        if not limits[0] < limits[1]:
            j.fail(f"must be [lower, upper] with lower < upper, got {limits.tolist()}", "limits")
        joints.append(
            JointParams(
                alpha=j.float("alpha"),
                a=j.float("a"),
                d=j.float("d"),
                theta_offset=j.float("theta_offset", 0.0),
                limits=(float(limits[0]), float(limits[1])),
            )
        )
        j.done()
    links = []
    for lk in a.sections("links", exact=3):
        lmass = lk.float("mass", gt=0.0)
        com = lk.vector("com", 3)
        inertia_i = _inertia6(lk, "inertia")
        lk.done()
        links.append(LinkParams(lmass, com, inertia_i))
    tool = a.vector("tool", 3)
    wrist = None
    if a.has("wrist"):
        w = a.section("wrist")
        sensor_position = w.vector("sensor_position", 3)
        tool_mass = w.float("tool_mass", ge=0.0)
        if not tool_mass < links[2].mass:
            w.fail(
                f"must be less than links[2].mass ({links[2].mass:g} kg), which includes it, got {tool_mass:g}",
                "tool_mass",
            )
        tool_com = w.vector("tool_com", 3)
        tool_inertia = _inertia6(w, "tool_inertia")
        w.done()
        wrist = WristParams(sensor_position, tool_mass, tool_com, tool_inertia)
    a.done()

    s = top.section("servos")
    servos = ServoParams(
        kp=s.float("kp", gt=0.0),
        kd=s.float("kd", ge=0.0),
        max_torque=s.float("max_torque", gt=0.0),
        max_speed=s.float("max_speed", gt=0.0),
        armature=s.float("armature", ge=0.0),
        damping=s.float("damping", 0.0, ge=0.0),
    )
    s.done()
    gravity = top.float("gravity", 9.81, ge=0.0)
    top.done()
    return VehicleParams(
        name=name,
        mass=mass,
        inertia=inertia,
        rotors=tuple(rotors),
        motor=motor,
        arm=ArmParams(mount_position, mount_rpy, tuple(joints), tuple(links), tool, wrist),
        servos=servos,
        gravity=gravity,
        source=source,
    )


def _inertia6(r: Reader, key: str) -> np.ndarray:
    """``key``: ``[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]`` (kg m^2) as a checked, frozen 3x3 matrix."""
    ixx, iyy, izz, ixy, ixz, iyz = r.vector(key, 6)
    inertia = _frozen(((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz)))
    check_inertia(r, key, inertia)
    return inertia


def default_vehicle_path() -> Path:
    """``vehicle.yaml`` of the default configuration (:mod:`uam_fc.defaults`)."""
    from .defaults import default_path

    return default_path("vehicle.yaml")
