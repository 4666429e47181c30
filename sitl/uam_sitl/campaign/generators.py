"""Derived generators of a campaign's ``vary:``: one name, several keys changed consistently.

A campaign file's ``vary:`` maps key paths to values (:mod:`.distributions`) and, for the
names in :data:`GENERATORS`, a generator name to its parameters::

    vary:
      surface: {tilt_deg: {uniform: [0, 45]}, azimuth_deg: {uniform: [0, 360]}, offset: 0.0}
      path: {segments: {integers: [2, 4]}, speed: {uniform: [0.05, 0.15]}}

Every parameter is a constant or a distribution (:func:`~.distributions.parse_value`;
``{grid: ...}`` is refused inside a generator: a grid belongs directly under ``vary:``).
A generator is validated when the campaign loads (:class:`Generator` ``__init__``: unknown
parameters, wrong types and values outside a parameter's range raise
:class:`~uam_fc.config.ConfigError` ``"<file>: vary.<name>.<param>: <what>"``). Per run,
:meth:`Generator.apply` draws its values from the run's ``numpy.random.Generator``, mutates
the run's documents ``doc = {"mission": ..., "world": ..., "controller": ...}`` (plain YAML
data) and returns the drawn values by short name (JSON scalars). Generators run in the fixed
order :data:`ORDER`; the campaign's plain key paths are applied after them.

Redraws: a draw that gives an infeasible scenario (a value outside its parameter's range from
an unbounded distribution, a path that does not fit its surface, a moved surface the approach
cannot reach without crossing it, ...) is thrown away and the generator draws again from the
same stream, at most :data:`MAX_ATTEMPTS` times; then :class:`ScenarioError`. So a run's
scenario depends on its stream only, and the document is changed only by a successful draw.

The rules of each generator are in its class docstring and in ``docs/campaign-generators.md``.
Pure: no I/O, no clocks, no globals but constants. Units SI, angles in degrees only in
parameter names ending ``_deg``; NED world, FRD body, as everywhere.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from uam_fc.config import ConfigError, VehicleParams
from uam_fc.mission import plane_axes
from uam_fc.model.arm import Arm
from uam_sitl.world import SensorConfig

from .distributions import Const, Dist, parse_value

__all__ = [
    "GenContext",
    "Generator",
    "ScenarioError",
    "GENERATORS",
    "ORDER",
    "MAX_ATTEMPTS",
    "SurfaceGen",
    "PathGen",
    "VehicleErrorsGen",
    "PayloadGen",
    "WindGen",
    "SensorsGen",
    "DisturbanceGen",
]

#: Draws of one generator per run before :class:`ScenarioError`.
MAX_ATTEMPTS = 100
#: A surface tilted less than this (deg) counts as flat: the vehicle keeps the base heading.
FACE_MIN_TILT_DEG = 1.0
#: m: the tool keeps this far from a moved surface's patch when the approach flies round it
#: (above its highest point on the way in, in front of it otherwise).
APPROACH_CLEARANCE_M = 0.10
#: m: a tool point closer than this to a surface's slab (in front, behind, beside the patch)
#: counts as touching it on an approach or departure leg.
TOUCH_MARGIN_M = 0.02
#: m: the shortest path segment the path generator draws.
MIN_SEGMENT_M = 0.02
#: m: moved surfaces and the vehicle stay at least this far above the ground (NED z 0).
GROUND_CLEARANCE_M = 0.10
_TOL = 1e-9  # equality of points and unit normals read from the same YAML numbers


class ScenarioError(ValueError):
    """No feasible scenario in :data:`MAX_ATTEMPTS` draws of one generator for one run."""


class _Infeasible(Exception):
    """One draw was infeasible: draw again (internal)."""


@dataclass(frozen=True)
class GenContext:
    """What a generator may know besides the documents: ``vehicle``, the controller's vehicle
    (the mission's vehicle file), and ``source``, the campaign file (for messages)."""

    vehicle: VehicleParams
    source: str


# ----------------------------------------------------------------------------------
# Parameters
# ----------------------------------------------------------------------------------
_REQUIRED = object()


@dataclass(frozen=True)
class _Spec:
    """One generator parameter. ``kind``: ``number`` (float), ``int``, ``vec3`` (3
    numbers, each a value or a distribution), ``enum`` (a string of ``choices``), ``axis``
    (``random`` or a fixed non-zero 3-vector), ``any`` (passed through unvalidated).
    ``lo``/``hi`` bound numbers (``lo_open``/``hi_open``: strict); ``nullable``: null allowed."""

    kind: str = "number"
    default: Any = _REQUIRED
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    nullable: bool = False
    choices: tuple = ()
    scalar_or_vec3: bool = False  # number kind that may also be given as a list of 3

    def in_range(self, v: float) -> bool:
        if not math.isfinite(v):
            return False
        if v < self.lo or (self.lo_open and v == self.lo):
            return False
        return not (v > self.hi or (self.hi_open and v == self.hi))

    def range_text(self) -> str:
        lo = "" if self.lo == -math.inf else f"{'>' if self.lo_open else '>='} {self.lo:g}"
        hi = "" if self.hi == math.inf else f"{'<' if self.hi_open else '<='} {self.hi:g}"
        return " and ".join(p for p in (lo, hi) if p) or "finite"


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class _Params:
    """The validated parameters of one generator: ``values[name]`` is a :class:`Const`, a
    :class:`Dist`, or for ``vec3`` a tuple of three of them."""

    def __init__(self, specs: dict[str, _Spec], params: Any, source: str, key: str, extra: tuple = ()):
        self.source, self.key, self.specs = source, key, specs
        if params is None:
            params = {}
        if not isinstance(params, dict):
            raise ConfigError(f"{source}: {key}: must be a mapping of parameters, got {type(params).__name__}")
        unknown = sorted(str(k) for k in params if k not in specs)
        if unknown:
            raise ConfigError(f"{source}: {key}: unknown parameter(s): {', '.join(unknown)} "
                              f"(known: {', '.join((*specs, *extra))})")
        self.given = tuple(k for k in specs if k in params)
        self.values: dict[str, Any] = {}
        for name, spec in specs.items():
            if name in params:
                self.values[name] = self._parse(name, spec, params[name])
            elif spec.default is _REQUIRED:
                raise ConfigError(f"{source}: {key}.{name}: missing parameter")
            elif spec.default is not None or spec.nullable:
                self.values[name] = self._parse(name, spec, spec.default) if spec.default is not None else Const(None)

    def fail(self, name: str, msg: str):
        raise ConfigError(f"{self.source}: {self.key}.{name}: {msg}")

    def _parse(self, name: str, spec: _Spec, value: Any):
        if spec.kind == "vec3" or (spec.scalar_or_vec3 and isinstance(value, list)):
            if not isinstance(value, list) or len(value) != 3:
                self.fail(name, f"must be a list of 3 values or distributions, got {value!r}")
            item = _Spec("number", lo=spec.lo, hi=spec.hi, lo_open=spec.lo_open, hi_open=spec.hi_open)
            return tuple(self._parse_one(f"{name}[{i}]", item, v) for i, v in enumerate(value))
        if spec.kind == "axis":
            if value == "random":
                return Const("random")
            v = self._fixed_vector(name, value)
            return Const(v)
        return self._parse_one(name, spec, value)

    def _fixed_vector(self, name: str, value: Any) -> list:
        if not (isinstance(value, list) and len(value) == 3 and all(_is_num(x) and math.isfinite(x) for x in value)):
            self.fail(name, f"must be random or a fixed vector of 3 numbers, got {value!r}")
        if not math.hypot(*value) > 1e-9:
            self.fail(name, f"must be a non-zero vector, got {value!r}")
        return [float(x) for x in value]

    def _parse_one(self, name: str, spec: _Spec, value: Any):
        d = parse_value(value, self.source, f"{self.key}.{name}")
        if isinstance(d, Dist) and d.kind == "grid":
            self.fail(name, "{grid: ...} is not allowed inside a generator; put the grid directly under vary: "
                            "(a key path) or draw the parameter")
        if spec.kind == "any":
            return d
        if isinstance(d, Const):
            self._check_const(name, spec, d.value)
            return d
        if d.kind == "choice":
            for v in d.args:
                self._check_const(name, spec, v)
            return d
        if spec.kind == "enum":
            self.fail(name, f"must be one of {', '.join(spec.choices)} or {{choice: [...]}} of them, got {value!r}")
        if spec.kind == "int" and d.kind != "integers":
            self.fail(name, f"must be an integer or {{integers: [a, b]}} / {{choice: [...]}}, got {value!r}")
        if d.kind in ("uniform", "loguniform", "integers"):
            for v in d.args:  # the support's ends: a draw at an open end is redrawn
                if not (spec.lo <= v <= spec.hi):
                    self.fail(name, f"{{{d.kind}: {list(d.args)}}} reaches outside the range ({spec.range_text()})")
        # normal: unbounded; draws outside the range are redrawn (then ScenarioError)
        return d

    def _check_const(self, name: str, spec: _Spec, v: Any) -> None:
        if v is None:
            if not spec.nullable:
                self.fail(name, "must not be null")
            return
        if spec.kind == "enum":
            if v not in spec.choices:
                self.fail(name, f"must be one of {', '.join(spec.choices)}, got {v!r}")
            return
        if spec.kind == "int":
            if isinstance(v, bool) or not isinstance(v, int):
                self.fail(name, f"must be an integer, got {v!r}")
        elif not _is_num(v):
            self.fail(name, f"must be a number, got {v!r}")
        if not spec.in_range(float(v)):
            self.fail(name, f"must be {spec.range_text()}, got {v!r}")

    # -- drawing -------------------------------------------------------------------
    def has(self, name: str) -> bool:
        return name in self.values

    def draw(self, name: str, rng: np.random.Generator) -> Any:
        """One draw of ``name`` (a list of 3 for a vec3); :class:`_Infeasible` when it falls
        outside the parameter's range (an unbounded distribution)."""
        spec, v = self.specs[name], self.values[name]
        if isinstance(v, tuple):
            item = _Spec("number", lo=spec.lo, hi=spec.hi, lo_open=spec.lo_open, hi_open=spec.hi_open)
            return [self._checked(f"{name}[{i}]", item, x.sample(rng)) for i, x in enumerate(v)]
        return self._checked(name, spec, v.sample(rng))

    def _checked(self, name: str, spec: _Spec, x: Any) -> Any:
        if spec.kind in ("any", "enum", "axis") or x is None:
            return x
        if not spec.in_range(float(x)):
            raise _Infeasible(f"{name} = {x!r} drawn outside its range ({spec.range_text()})")
        return int(x) if spec.kind == "int" else float(x)


# ----------------------------------------------------------------------------------
# Base class
# ----------------------------------------------------------------------------------
class Generator:
    """A derived generator: validated parameters at load, a consistent draw per run.

    ``params``: the mapping under ``vary.<name>``; ``source``: the campaign file; ``key``:
    ``"vary.<name>"`` for messages. Subclasses declare ``SPECS`` and implement ``_draw``.
    """

    name: ClassVar[str]
    SPECS: ClassVar[dict[str, _Spec]]
    EXTRA: ClassVar[tuple] = ()  # parameters a subclass reads itself

    def __init__(self, params: Any, source: str, key: str):
        self.source, self.key = source, key
        self.p = _Params(self.SPECS, params, source, key, self.EXTRA)
        self._check()

    def _check(self) -> None:
        """Cross-parameter checks at load (override)."""

    def fail(self, msg: str, param: str | None = None):
        where = self.key if param is None else f"{self.key}.{param}"
        raise ConfigError(f"{self.source}: {where}: {msg}")

    def apply(self, rng: np.random.Generator, doc: dict, ctx: GenContext) -> dict[str, Any]:
        """Draw, mutate ``doc`` consistently, return the drawn values by short name.

        Deterministic for a given ``rng`` state. An infeasible draw is thrown away and drawn
        again from ``rng`` (at most :data:`MAX_ATTEMPTS` times, then :class:`ScenarioError`);
        ``doc`` changes only on success. A base document the generator cannot work on (no
        ``ee_path`` step for ``surface``, ...) raises :class:`~uam_fc.config.ConfigError`.
        """
        last = None
        for _ in range(MAX_ATTEMPTS):
            trial = copy.deepcopy(doc)
            try:
                drawn = self._draw(rng, trial, ctx)
            except _Infeasible as exc:
                last = exc
                continue
            for k in list(doc):
                if k not in trial:
                    del doc[k]
            doc.update(trial)
            return drawn
        raise ScenarioError(f"{self.source}: {self.key}: no feasible scenario in {MAX_ATTEMPTS} draws; "
                            f"the last: {last}")

    def _draw(self, rng: np.random.Generator, doc: dict, ctx: GenContext) -> dict[str, Any]:
        raise NotImplementedError

    # -- helpers -------------------------------------------------------------------
    def _world(self, doc: dict) -> dict:
        w = doc.get("world")
        if w is None:
            w = doc["world"] = {}
        if not isinstance(w, dict):
            self.fail(f"the run's world: must be a mapping, got {type(w).__name__}")
        return w

    def _world_section(self, doc: dict, key: str) -> tuple[dict, dict]:
        """The run's ``world:`` and a copy of its mapping ``key`` (empty when absent), to
        write back once the draw succeeded."""
        world = self._world(doc)
        sec = world.get(key)
        return world, dict(sec) if isinstance(sec, dict) else {}

    def _steps(self, doc: dict) -> list:
        m = doc.get("mission")
        steps = m.get("steps") if isinstance(m, dict) else None
        if not isinstance(steps, list):
            self.fail("the base mission has no mission.steps list")
        return steps


def _num(x: Any) -> float:
    return float(x)


def _vec(x: Any) -> np.ndarray:
    return np.asarray([float(v) for v in x], dtype=float)


def _list(v: np.ndarray) -> list:
    return [float(x) + 0.0 for x in v]


def _rz(yaw: float, x) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array((c * x[0] - s * x[1], s * x[0] + c * x[1], float(x[2])))


def _wrap(a: float) -> float:
    return math.remainder(a, 2.0 * math.pi)


def _unit_sphere(rng: np.random.Generator) -> np.ndarray:
    """A direction uniform on the unit sphere (normalised Gaussian; redrawn if degenerate)."""
    while True:
        v = rng.standard_normal(3)
        n = float(np.linalg.norm(v))
        if n > 1e-9:
            return v / n


# ----------------------------------------------------------------------------------
# surface
# ----------------------------------------------------------------------------------
def _rotation_between(a: np.ndarray, b: np.ndarray, fallback_axis: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit ``a`` to unit ``b`` (Rodrigues); for opposite
    vectors a half turn about ``fallback_axis`` (a unit vector perpendicular to ``a``)."""
    v = np.cross(a, b)
    c = float(a @ b)
    if c < -1.0 + 1e-12:
        k = fallback_axis
        return 2.0 * np.outer(k, k) - np.eye(3)
    vx = np.array(((0.0, -v[2], v[1]), (v[2], 0.0, -v[0]), (-v[1], v[0], 0.0)))
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


def _normal_of(tilt_deg: float, azimuth_deg: float) -> np.ndarray:
    """Unit normal (NED) of a surface tilted ``tilt_deg`` from facing up, facing the
    horizontal direction ``azimuth_deg`` (from north towards east)."""
    t, a = math.radians(tilt_deg), math.radians(azimuth_deg)
    return np.array((math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), -math.cos(t)))


@dataclass
class _Patch:
    """A contact plane as the approach checks see it (after the move)."""

    point: np.ndarray
    n: np.ndarray
    u: np.ndarray
    v: np.ndarray
    size: tuple | None
    thickness: float

    def touches(self, tool: np.ndarray) -> bool:
        """The tool point (NED) is within :data:`TOUCH_MARGIN_M` of the surface's slab."""
        d = tool - self.point
        w = float(d @ self.n)
        if self.size is None:
            return w < TOUCH_MARGIN_M  # an infinite plane: the tool must stay in front of it
        if abs(float(d @ self.u)) > 0.5 * self.size[0] + TOUCH_MARGIN_M:
            return False
        if abs(float(d @ self.v)) > 0.5 * self.size[1] + TOUCH_MARGIN_M:
            return False
        return -self.thickness - TOUCH_MARGIN_M < w < TOUCH_MARGIN_M

    def top_z(self) -> float:
        """NED z of the patch's highest point (-inf for an infinite tilted plane)."""
        if self.size is None:
            return -math.inf if abs(float(self.n[2])) < 1.0 - 1e-12 else float(self.point[2])
        hu, hv = 0.5 * self.size[0], 0.5 * self.size[1]
        return min(float((self.point + su * hu * self.u + sv * hv * self.v)[2]) for su in (-1, 1) for sv in (-1, 1))

    def bottom_z(self) -> float:
        if self.size is None:
            return math.inf if abs(float(self.n[2])) < 1.0 - 1e-12 else float(self.point[2])
        hu, hv = 0.5 * self.size[0], 0.5 * self.size[1]
        return max(float((self.point + su * hu * self.u + sv * hv * self.v)[2]) for su in (-1, 1) for sv in (-1, 1))


def _leg_touches(p0, yaw0, p1, yaw1, tool_frd, patches) -> bool:
    """Does the tool touch a patch on a goto leg from ``(p0, yaw0)`` to ``(p1, yaw1)``?
    Position and yaw follow the same min-jerk fraction (the sequencer's goto), so the leg is
    sampled in that fraction, every 5 mm of vehicle travel and 0.02 rad of yaw at least."""
    p0, p1 = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
    dyaw = _wrap(yaw1 - yaw0)
    n = max(20, int(math.ceil(float(np.linalg.norm(p1 - p0)) / 0.005)), int(math.ceil(abs(dyaw) / 0.02)))
    for s in np.linspace(0.0, 1.0, n + 1):
        tool = p0 + s * (p1 - p0) + _rz(yaw0 + s * dyaw, tool_frd)
        if any(pt.touches(tool) for pt in patches):
            return True
    return False


class SurfaceGen(Generator):
    """``surface``: move the work surface to a drawn orientation, and the approach with it.

    Parameters (each a value or a distribution):

    * ``tilt_deg`` (0-90, default 0): angle of the surface from facing up (0 = a table, 90 = a
      vertical wall). ``wall_fraction`` (0-1, default 0): the share of runs whose surface is a
      vertical wall (tilt 90) instead of ``tilt_deg`` - slopes and walls in one campaign.
    * ``azimuth_deg`` (default 0): the horizontal direction the surface faces (its normal's
      horizontal part), from north towards east. New unit normal (NED)
      ``n = [sin t cos a, sin t sin a, -cos t]``.
    * ``offset`` (m, default 0): then moved this far along the new normal (towards the tool).
    * ``heading_offset_deg`` (default 0): the vehicle's heading relative to facing the surface
      (0 = facing it; 90 = the surface on the vehicle's right), to study sideways contact.
    * ``stiffness`` (N/m, > 0), ``damping`` (N s/m, >= 0), ``friction`` (>= 0): optional,
      written to the moved contact plane(s).

    Rules: ONE rigid motion ``x -> c + R (x - c) + offset n`` with ``c`` the first ``ee_path``
    plane's point and ``R`` the smallest rotation taking its normal to ``n`` (a half turn
    about its u axis if they are opposite). It moves every ``ee_path`` plane (point, normal,
    and its u axis, written out as ``u_axis`` so that the plane coordinates - and a path in
    them - move rigidly too) and every ``world.contact_planes`` entry that coincides with one
    of them (same point and unit normal; others stay). At least one must coincide.

    The vehicle: a *surface section* is a run of ``goto``/``hold``/``ee_path`` steps holding
    an ``ee_path`` (bounded by takeoff, arm_move, land or the mission's ends); its gotos
    before the first ``ee_path`` are the approach (there must be one), the others the
    departure. Each such goto's *tool point* (vehicle position plus the body-fixed arm target
    it carries, rotated by its yaw) moves by the rigid motion; the vehicle goes where that
    tool point is reached at the new heading: ``p = T(tool) - R_z(yaw) tool_frd``. The new
    heading faces the surface, ``yaw = atan2(-n_e, -n_n)`` (the contact's normal force then
    lies in the arm's vertical plane, so it has no yaw moment about the CoM - the ``ee_path``
    step keeps the heading the last goto left, and carries ``posture_frd`` rotated by it),
    plus ``heading_offset_deg``, plus any turn the base mission made inside the section.
    A surface tilted less than :data:`FACE_MIN_TILT_DEG` keeps the base heading.

    The way in: if the straight leg from where the vehicle is before the section to the first
    approach goto would bring the tool within :data:`TOUCH_MARGIN_M` of a moved surface
    (through a wall facing away, across a slope), a goto is inserted first: above the
    approach point, high enough that the tool clears the patch's highest point by
    :data:`APPROACH_CLEARANCE_M` (and no lower than the vehicle already is), at the new
    heading - so the vehicle turns and crosses above the surface, then descends vertically in
    front of it. A draw whose legs still touch, or whose surface or vehicle would come within
    :data:`GROUND_CLEARANCE_M` of the ground, is drawn again. With tilt 0 and offset 0 the
    mission flies as before (only ``u_axis`` and the gotos' ``yaw`` are written out).

    Returns ``tilt_deg`` (the tilt used: 90 for a wall), ``azimuth_deg``, ``offset``,
    ``yaw_deg`` (the approach heading), ``wall`` and ``via`` (a goto was inserted), and the
    other parameters given.
    """

    name = "surface"
    SPECS = {
        "tilt_deg": _Spec(default=0.0, lo=0.0, hi=90.0),
        "wall_fraction": _Spec(default=0.0, lo=0.0, hi=1.0),
        "azimuth_deg": _Spec(default=0.0),
        "offset": _Spec(default=0.0),
        "heading_offset_deg": _Spec(default=0.0),
        "stiffness": _Spec(default=None, lo=0.0, lo_open=True),
        "damping": _Spec(default=None, lo=0.0),
        "friction": _Spec(default=None, lo=0.0),
    }

    def _draw(self, rng, doc, ctx):
        p = self.p
        tilt = p.draw("tilt_deg", rng)
        wall_fraction = p.draw("wall_fraction", rng)
        wall = bool(rng.random() < wall_fraction) if wall_fraction > 0.0 else False
        if wall:
            tilt = 90.0
        azimuth = p.draw("azimuth_deg", rng)
        offset = p.draw("offset", rng)
        heading_offset = p.draw("heading_offset_deg", rng)
        contact = {k: p.draw(k, rng) for k in ("stiffness", "damping", "friction") if p.has(k)}

        steps = self._steps(doc)
        world = self._world(doc)
        ee = [i for i, s in enumerate(steps) if isinstance(s, dict) and s.get("type") == "ee_path"]
        if not ee:
            self.fail("the base mission has no ee_path step to move")
        base_planes = []
        for i in ee:
            pl = steps[i].get("plane")
            if not isinstance(pl, dict):
                self.fail(f"mission.steps[{i}] (ee_path) has no plane mapping")
            n0, u0, _ = plane_axes(pl["normal"], pl.get("u_axis"))
            base_planes.append((_vec(pl["point"]), n0, u0))
        c, n_base, u_base = base_planes[0]
        n1 = _normal_of(tilt, azimuth)
        R = _rotation_between(n_base, n1, u_base)
        shift = offset * n1

        def move_point(x):
            return c + R @ (np.asarray(x, dtype=float) - c) + shift

        # contact planes coinciding with an ee_path plane (before the move)
        planes = world.get("contact_planes") or []
        moved = []
        for k, cp in enumerate(planes):
            if not isinstance(cp, dict) or "point" not in cp or "normal" not in cp:
                continue
            cn, cu, _ = plane_axes(cp["normal"], cp.get("u_axis"))
            cpt = _vec(cp["point"])
            if any(np.allclose(cpt, bp, rtol=0.0, atol=_TOL) and np.allclose(cn, bn, rtol=0.0, atol=_TOL)
                   for bp, bn, _ in base_planes):
                moved.append((k, cu))
        if not moved:
            self.fail("no world.contact_planes entry coincides with the ee_path plane (same point and normal): "
                      "the surface to move is missing")
        for i, (bp, bn, bu) in zip(ee, base_planes):
            pl = steps[i]["plane"]
            pl["point"] = _list(move_point(bp))
            pl["normal"] = _list(R @ bn)
            pl["u_axis"] = _list(R @ bu)
        patches = []
        for k, cu in moved:
            cp = planes[k]
            cn, _, _ = plane_axes(cp["normal"], cp.get("u_axis"))
            cp["point"] = _list(move_point(_vec(cp["point"])))
            cp["normal"] = _list(R @ cn)
            cp["u_axis"] = _list(R @ cu)
            cp.update(contact)
            n_, u_, v_ = plane_axes(cp["normal"], cp["u_axis"])
            size = cp.get("size")
            patches.append(_Patch(_vec(cp["point"]), n_, u_, v_, None if size is None else tuple(size),
                                  float(cp.get("thickness", 0.1))))
        for pt in patches:
            if pt.bottom_z() > -GROUND_CLEARANCE_M:
                raise _Infeasible(f"the moved surface reaches down to NED z {pt.bottom_z():.3f} m, "
                                  f"within {GROUND_CLEARANCE_M} m of the ground")

        horizontal = math.hypot(n1[0], n1[1])
        face = math.atan2(-n1[1], -n1[0]) if tilt >= FACE_MIN_TILT_DEG and horizontal > 1e-9 else None
        via_any, yaw_first = self._move_vehicle(steps, world, ctx, move_point, face,
                                                math.radians(heading_offset), patches)
        out = {"tilt_deg": tilt, "azimuth_deg": azimuth, "offset": offset}
        if p.has("wall_fraction") and "wall_fraction" in p.given:
            out["wall"] = wall
        if "heading_offset_deg" in p.given:
            out["heading_offset_deg"] = heading_offset
        out.update(contact)
        out["yaw_deg"] = math.degrees(yaw_first)
        out["via"] = via_any
        return out

    # -- the vehicle ---------------------------------------------------------------
    def _move_vehicle(self, steps, world, ctx, move_point, face, heading_offset, patches):
        """Move the gotos of every surface section (class docstring); returns (a goto was
        inserted, the first section's approach heading in rad)."""
        states = self._states(steps, world, ctx)
        # sections
        sections, cur = [], []
        for i, s in enumerate(steps):
            if s.get("type") in ("goto", "hold", "ee_path"):
                cur.append(i)
            else:
                if cur:
                    sections.append(cur)
                cur = []
        if cur:
            sections.append(cur)
        sections = [sec for sec in sections if any(steps[i].get("type") == "ee_path" for i in sec)]
        via_any = self._clear_other_gotos(steps, world, ctx, sections, patches)
        states = self._states(steps, world, ctx)
        inserts = []  # (index, goto mapping) inserted before steps[index]
        yaw_first = None
        for sec in sections:
            first_ee = next(i for i in sec if steps[i].get("type") == "ee_path")
            approach = [i for i in sec if i < first_ee and steps[i].get("type") == "goto"]
            if not approach:
                self.fail(f"mission.steps[{first_ee}] (ee_path): the base mission needs a goto between the last "
                          "takeoff/arm_move and the ee_path (the approach), so the vehicle can turn to the moved "
                          "surface")
            base_yaw_ee = states[first_ee][1]
            new_goto = {}
            for i in sec:
                if steps[i].get("type") != "goto":
                    continue
                _, yaw_before, tool_frd = states[i]
                g = steps[i]
                base_yaw = yaw_before if g.get("yaw") is None else _wrap(_num(g["yaw"]))
                tool_ned = _vec(g["position"]) + _rz(base_yaw, tool_frd)
                ref = base_yaw_ee if face is None else face
                new_yaw = _wrap(ref + heading_offset + _wrap(base_yaw - base_yaw_ee))
                p_new = move_point(tool_ned) - _rz(new_yaw, tool_frd)
                new_goto[i] = (p_new, new_yaw, tool_frd)
                g["position"] = _list(p_new)
                g["yaw"] = new_yaw
                if p_new[2] > -GROUND_CLEARANCE_M or (p_new + _rz(new_yaw, tool_frd))[2] > -GROUND_CLEARANCE_M:
                    raise _Infeasible(f"mission.steps[{i}] (goto) would go to {_list(p_new)} (NED), within "
                                      f"{GROUND_CLEARANCE_M} m of the ground")
            a0 = approach[0]
            p1, yaw1, tool_frd = new_goto[a0]
            if yaw_first is None:
                yaw_first = yaw1
            prev_veh, prev_yaw, _ = self._states(steps, world, ctx)[sec[0]]  # after earlier sections moved
            if prev_veh is None:
                continue  # after an ee_path with no goto since: where the vehicle is is not known here
            if not _leg_touches(prev_veh, prev_yaw, p1, yaw1, tool_frd, patches):
                continue
            top = min(pt.top_z() for pt in patches)
            if top == -math.inf:
                raise _Infeasible("the approach crosses an infinite tilted contact plane")
            z_via = min(float(prev_veh[2]), top - APPROACH_CLEARANCE_M - float(tool_frd[2]))
            via = np.array((p1[0], p1[1], z_via))
            if (_leg_touches(prev_veh, prev_yaw, via, yaw1, tool_frd, patches)
                    or _leg_touches(via, yaw1, p1, yaw1, tool_frd, patches)):
                raise _Infeasible("the approach touches the moved surface even over it")
            g = {k: v for k, v in steps[a0].items() if k not in ("position", "yaw", "tolerance", "timeout")}
            g["position"] = _list(via)
            g["yaw"] = yaw1
            inserts.append((a0, g))
            via_any = True
        for index, g in sorted(inserts, key=lambda x: -x[0]):
            steps.insert(index, g)
        return via_any, (yaw_first if yaw_first is not None else 0.0)

    def _clear_other_gotos(self, steps, world, ctx, sections, patches) -> bool:
        """The gotos outside the surface sections (the way out from the takeoff, flown with the
        arm still in its start posture) are not moved, and the moved surface may stand in
        their way: such a goto is raised until its tool clears the patches' highest point by
        :data:`APPROACH_CLEARANCE_M`. Returns whether one was raised."""
        in_section = {i for sec in sections for i in sec}
        raised = False
        for i in range(len(steps)):
            g = steps[i]
            if i in in_section or g.get("type") != "goto":
                continue
            veh, yaw, tool_frd = self._states(steps, world, ctx)[i]
            if veh is None:
                continue
            yaw1 = yaw if g.get("yaw") is None else _wrap(_num(g["yaw"]))
            p1 = _vec(g["position"])
            if not _leg_touches(veh, yaw, p1, yaw1, tool_frd, patches):
                continue
            top = min(pt.top_z() for pt in patches)
            if top == -math.inf:
                raise _Infeasible(f"mission.steps[{i}] (goto) crosses an infinite tilted contact plane")
            p1[2] = min(float(p1[2]), top - APPROACH_CLEARANCE_M - float(tool_frd[2]))
            if _leg_touches(veh, yaw, p1, yaw1, tool_frd, patches):
                raise _Infeasible(f"mission.steps[{i}] (goto) would drag the tool through the moved surface")
            g["position"] = _list(p1)
            raised = True
        return raised

    def _states(self, steps, world, ctx) -> list:
        """The reference state before each step, ``(vehicle position or None, yaw, body-fixed
        tool target)``, as the sequencer makes it (``trajectory.MissionSequencer``). The
        vehicle position is None where it is not known without flying (after an ee_path
        until a goto)."""
        initial = world.get("initial") or {}
        arm = Arm(ctx.vehicle.arm)
        tool0 = arm.forward_kinematics(_vec(initial.get("q_arm", (0.0, 0.0, 0.0))))
        # base reference states before each step: vehicle position (None: not known without
        # flying an ee_path), yaw, body-fixed tool target
        veh = _vec(initial.get("p_ned", (0.0, 0.0, 0.0)))
        yaw = _num(initial.get("yaw", 0.0))
        tool = np.asarray(tool0, dtype=float)
        ground_z = veh[2]
        states = []
        for s in steps:
            states.append((None if veh is None else veh.copy(), yaw, tool.copy()))
            t = s.get("type")
            if t == "takeoff":
                ground_z = None if veh is None else veh[2]
                veh = None if veh is None else veh - np.array((0.0, 0.0, _num(s["altitude"])))
            elif t == "goto":
                veh = _vec(s["position"])
                if s.get("yaw") is not None:
                    yaw = _wrap(_num(s["yaw"]))
            elif t == "land":
                if veh is not None:
                    gz = s.get("ground_z", ground_z)
                    veh = None if gz is None else np.array((veh[0], veh[1], _num(gz)))
            elif t == "arm_move":
                if s.get("target_frd") is not None:
                    tool = _vec(s["target_frd"])
                elif veh is not None:
                    tool = _rz(-yaw, _vec(s["target_ned"]) - veh)
                else:
                    tool = None
            elif t == "ee_path":
                if s.get("posture_frd") is not None:
                    tool = _vec(s["posture_frd"])
                veh = None
            if tool is None:
                self.fail("a world-fixed arm_move (target_ned) after an ee_path: the surface generator cannot "
                          "follow the tool there")
        return states


# ----------------------------------------------------------------------------------
# path
# ----------------------------------------------------------------------------------
def _arc_points(center, r, phi0, angle, n=None):
    if n is None:
        n = max(64, int(math.ceil(abs(angle) * r / 0.001)))
    phi = phi0 + np.linspace(0.0, angle, n + 1)
    return np.column_stack((center[0] + r * np.cos(phi), center[1] + r * np.sin(phi)))


class PathGen(Generator):
    """``path``: a random chain of lines and arcs replacing every ``ee_path`` step's path.

    Parameters (each a value or a distribution; segment parameters are drawn per segment):

    * ``segments`` (integer >= 1, default ``{integers: [2, 4]}``): number of segments.
    * ``arc_fraction`` (0-1, default 0.5): probability that a segment is an arc.
    * ``length`` (m, >= 0.02, default ``{uniform: [0.05, 0.2]}``): a line's length.
    * ``turn_deg`` (-180..180, default ``{uniform: [-150, 150]}``): a line's direction
      relative to the end tangent of the segment before it (a corner; 0 goes straight on).
      The first segment's direction is uniform in 0-360 deg.
    * ``radius`` (m, > 0, default ``{uniform: [0.03, 0.12]}``), ``arc_angle_deg`` (> 0,
      default ``{uniform: [45, 270]}``): an arc's radius and turn; it turns left or right
      (towards +v or -v from its start tangent) with equal probability, and starts tangent to
      the segment before it (no corner).
    * ``margin`` (m, >= 0, default 0.03): the path stays inside the contact plane's ``size``
      minus this on every side: ``|u| <= size_u / 2 - margin``, ``|v| <= size_v / 2 - margin``
      (plane coordinates centred on the plane's point; arcs checked every 1 mm).
    * ``size`` ([lu, lv] m): the region instead of the contact plane's (needed for an infinite
      plane).
    * ``max_length`` (m, > 0, optional): redraw chains longer than this in total.
    * ``speed`` (m/s, > 0), ``force`` (N, >= 0): optional, written to the step.

    Rules: the path's start is uniform in the region; each segment is drawn until it fits
    (30 tries, then the whole draw is made again; :data:`MAX_ATTEMPTS` draws, then
    :class:`ScenarioError`). Every segment is at least :data:`MIN_SEGMENT_M` long (an arc:
    ``radius * angle``). Written as ``start: [u, v]`` and absolute ``line: {to: [u, v]}`` /
    ``arc: {center: [u, v], angle: rad}``. The region is that of the contact plane that
    coincides with the step's plane (same point, normal and u axis; run after ``surface``,
    this is the moved one). The approach gotos are not moved: the step's transfer brings the
    tool from above the old start to above the new one.

    Returns ``n_segments``, ``n_arcs``, ``length_m`` (the whole path), ``start_u``,
    ``start_v`` and ``speed``/``force`` when given; with several ``ee_path`` steps each name
    gets ``[k]`` (k-th ``ee_path`` step).
    """

    name = "path"
    EXTRA = ("size",)
    SPECS = {
        "segments": _Spec("int", default={"integers": [2, 4]}, lo=1),
        "arc_fraction": _Spec(default=0.5, lo=0.0, hi=1.0),
        "length": _Spec(default={"uniform": [0.05, 0.2]}, lo=MIN_SEGMENT_M),
        "turn_deg": _Spec(default={"uniform": [-150.0, 150.0]}, lo=-180.0, hi=180.0),
        "radius": _Spec(default={"uniform": [0.03, 0.12]}, lo=0.0, lo_open=True),
        "arc_angle_deg": _Spec(default={"uniform": [45.0, 270.0]}, lo=0.0, lo_open=True),
        "margin": _Spec(default=0.03, lo=0.0),
        "max_length": _Spec(default=None, lo=0.0, lo_open=True),
        "speed": _Spec(default=None, lo=0.0, lo_open=True),
        "force": _Spec(default=None, lo=0.0),
    }
    def __init__(self, params: Any, source: str, key: str):
        # size is two lengths, not a value or distribution: read here, the rest by _Params
        params = dict(params or {}) if isinstance(params, dict) or params is None else params
        self._size = None
        if isinstance(params, dict) and "size" in params:  # not in SPECS: two lengths, no distribution
            size = params.pop("size")
            if not (isinstance(size, list) and len(size) == 2 and all(_is_num(x) and math.isfinite(x) and x > 0
                                                                      for x in size)):
                raise ConfigError(f"{source}: {key}.size: must be two positive lengths [lu, lv] (m), got {size!r}")
            self._size = (float(size[0]), float(size[1]))
        super().__init__(params, source, key)

    def _draw(self, rng, doc, ctx):
        p = self.p
        steps = self._steps(doc)
        world = self._world(doc)
        ee = [i for i, s in enumerate(steps) if isinstance(s, dict) and s.get("type") == "ee_path"]
        if not ee:
            self.fail("the base mission has no ee_path step")
        out = {}
        for k, i in enumerate(ee):
            step = steps[i]
            half = self._region(step, world, i)
            margin = p.draw("margin", rng)
            hu, hv = half[0] - margin, half[1] - margin
            if not (hu > 0.0 and hv > 0.0):
                self.fail(f"the margin {margin} m leaves no room on the surface of mission.steps[{i}] "
                          f"(half sizes {list(half)} m)", "margin")
            start, segs, n_arcs, total = self._chain(rng, hu, hv)
            step["start"] = [float(start[0]), float(start[1])]
            step["segments"] = segs
            vals = {"n_segments": len(segs), "n_arcs": n_arcs, "length_m": total,
                    "start_u": float(start[0]), "start_v": float(start[1])}
            for name in ("speed", "force"):
                if p.has(name):
                    step[name] = vals[name] = p.draw(name, rng)
            suffix = "" if len(ee) == 1 else f"[{k}]"
            out.update({f"{n}{suffix}": v for n, v in vals.items()})
        return out

    def _region(self, step, world, i) -> tuple:
        """Half sizes (m) of the region the step's path must stay in."""
        if self._size is not None:
            return 0.5 * self._size[0], 0.5 * self._size[1]
        pl = step.get("plane") or {}
        n, u, _ = plane_axes(pl["normal"], pl.get("u_axis"))
        pt = _vec(pl["point"])
        for cp in world.get("contact_planes") or []:
            if not isinstance(cp, dict) or "point" not in cp or "normal" not in cp:
                continue
            cn, cu, _ = plane_axes(cp["normal"], cp.get("u_axis"))
            if (np.allclose(_vec(cp["point"]), pt, rtol=0.0, atol=_TOL) and np.allclose(cn, n, rtol=0.0, atol=_TOL)
                    and np.allclose(cu, u, rtol=0.0, atol=_TOL)):
                size = cp.get("size")
                if size is None:
                    self.fail(f"the contact plane of mission.steps[{i}] (ee_path) is infinite (no size): give "
                              "size: [lu, lv] for the path's region", "size")
                return 0.5 * float(size[0]), 0.5 * float(size[1])
        self.fail(f"no world.contact_planes entry coincides with the plane of mission.steps[{i}] (ee_path) "
                  "(same point, normal and u axis): give size: [lu, lv] for the path's region", "size")

    def _chain(self, rng, hu, hv):
        p = self.p

        def inside(pts) -> bool:
            pts = np.atleast_2d(pts)
            return bool(np.all(np.abs(pts[:, 0]) <= hu + 1e-12) and np.all(np.abs(pts[:, 1]) <= hv + 1e-12))

        n_seg = p.draw("segments", rng)
        start = np.array((hu * (2.0 * rng.random() - 1.0), hv * (2.0 * rng.random() - 1.0)))
        pos, heading = start.copy(), 2.0 * math.pi * rng.random()
        segs, n_arcs, total = [], 0, 0.0
        for j in range(n_seg):
            placed = False
            for _ in range(30):
                is_arc = bool(rng.random() < p.draw("arc_fraction", rng))
                if is_arc:
                    r = p.draw("radius", rng)
                    ang = math.radians(p.draw("arc_angle_deg", rng)) * (1.0 if rng.random() < 0.5 else -1.0)
                    if r * abs(ang) < MIN_SEGMENT_M:
                        continue
                    sgn = 1.0 if ang > 0.0 else -1.0
                    # centre to the left (+v side, angle > 0) or right of the start tangent
                    center = pos + r * np.array((-sgn * math.sin(heading), sgn * math.cos(heading)))
                    phi0 = math.atan2(pos[1] - center[1], pos[0] - center[0])
                    pts = _arc_points(center, r, phi0, ang)
                    if not inside(pts):
                        continue
                    end = pts[-1]
                    segs.append({"arc": {"center": [float(center[0]), float(center[1])], "angle": float(ang)}})
                    pos, heading, total, n_arcs = end.copy(), heading + ang, total + r * abs(ang), n_arcs + 1
                else:
                    L = p.draw("length", rng)
                    h = heading + (math.radians(p.draw("turn_deg", rng)) if j > 0 else 0.0)
                    end = pos + L * np.array((math.cos(h), math.sin(h)))
                    if not inside(end):  # the region is convex: the end points decide
                        continue
                    segs.append({"line": {"to": [float(end[0]), float(end[1])]}})
                    pos, heading, total = end, h, total + L
                placed = True
                break
            if not placed:
                raise _Infeasible(f"no path fits the region |u| <= {hu:.3f}, |v| <= {hv:.3f} m: segment {j} did "
                                  "not fit in 30 tries")
        if p.has("max_length") and total > p.draw("max_length", rng):
            raise _Infeasible(f"the path is {total:.3f} m long, over max_length")
        return start, segs, n_arcs, total


# ----------------------------------------------------------------------------------
# vehicle_errors
# ----------------------------------------------------------------------------------
class VehicleErrorsGen(Generator):
    """``vehicle_errors``: the plant's vehicle differs from the controller's belief.

    Writes ``world.vehicle_errors`` (format: config/missions/README.md), only the keys of the
    parameters given; the others stay as the base (or plant overlay) has them.

    * ``mass_scale``, ``arm_mass_scale``, ``servo_kp_scale`` (> 0): one draw each.
    * ``inertia_scale`` (> 0): one draw for all three FRD axes, or a list of 3 (a draw per
      axis); a draw whose scaled body inertia breaks the triangle inequality (no rigid body)
      is drawn again (the controller's vehicle inertia, ``ctx.vehicle``, is what is scaled).
    * ``com_offset`` (m, >= 0): the magnitude of ``com_offset_frd``; its direction is uniform
      in the body xy plane (z = 0).
    * ``thrust_scale`` (> 0): drawn independently for each rotor.
    * ``motor_time_constant`` (s, in (0, 1]).

    Returns each parameter given; ``inertia_scale[i]`` per axis when given as a list;
    ``com_offset`` with ``com_azimuth_deg`` (its direction, from body forward towards right);
    ``thrust_scale[i]`` per rotor.
    """

    name = "vehicle_errors"
    SPECS = {
        "mass_scale": _Spec(default=None, lo=0.0, lo_open=True),
        "inertia_scale": _Spec(default=None, lo=0.0, lo_open=True, scalar_or_vec3=True),
        "com_offset": _Spec(default=None, lo=0.0),
        "arm_mass_scale": _Spec(default=None, lo=0.0, lo_open=True),
        "thrust_scale": _Spec(default=None, lo=0.0, lo_open=True),
        "motor_time_constant": _Spec(default=None, lo=0.0, hi=1.0, lo_open=True),
        "servo_kp_scale": _Spec(default=None, lo=0.0, lo_open=True),
    }

    def _draw(self, rng, doc, ctx):
        p = self.p
        world, ve = self._world_section(doc, "vehicle_errors")
        out = {}
        for name in ("mass_scale", "arm_mass_scale", "servo_kp_scale", "motor_time_constant"):
            if p.has(name):
                ve[name] = out[name] = p.draw(name, rng)
        if p.has("inertia_scale"):
            s = p.draw("inertia_scale", rng)
            s3 = s if isinstance(s, list) else [s, s, s]
            root = np.sqrt(np.asarray(s3, dtype=float))
            eig = np.linalg.eigvalsh(root[:, None] * np.asarray(ctx.vehicle.inertia, dtype=float) * root[None, :])
            a, b, c = (float(x) for x in eig)
            tol = 1e-9 * max(abs(a), abs(b), abs(c))
            if not (a > 0.0 and a + b >= c - tol):
                raise _Infeasible(f"inertia_scale {s3}: the scaled body inertia has principal moments "
                                  f"{eig.tolist()}, which no rigid body has")
            ve["inertia_scale"] = s3
            if isinstance(s, list):
                out.update({f"inertia_scale[{i}]": v for i, v in enumerate(s3)})
            else:
                out["inertia_scale"] = s
        if p.has("com_offset"):
            r = p.draw("com_offset", rng)
            phi = 2.0 * math.pi * rng.random()
            ve["com_offset_frd"] = [r * math.cos(phi), r * math.sin(phi), 0.0]
            out["com_offset"] = r
            out["com_azimuth_deg"] = math.degrees(phi)
        if p.has("thrust_scale"):
            ts = [p.draw("thrust_scale", rng) for _ in range(len(ctx.vehicle.rotors))]
            ve["thrust_scale"] = ts
            out.update({f"thrust_scale[{i}]": v for i, v in enumerate(ts)})
        world["vehicle_errors"] = ve
        return out


# ----------------------------------------------------------------------------------
# payload
# ----------------------------------------------------------------------------------
class PayloadGen(Generator):
    """``payload``: a payload at the tool that the controller is not told about.

    Writes ``world.payloads`` as one entry (the list is replaced):

    * ``mass`` (kg, > 0, required); ``t_grasp`` (s, >= 0, default 0); ``t_release`` (s, or
      null = kept to the end; default null): a draw with ``t_release <= t_grasp`` is drawn
      again.
    * ``com`` (m, list of 3 values or distributions, default [0, 0, 0]): its CoM in arm frame
      3, relative to the tool point.
    * ``radius`` (m, >= 0, default 0.02): inertia of a solid sphere of the mass,
      ``0.4 m r^2`` about each axis; or ``inertia`` (list of 3, kg m^2, >= 0) instead, a draw
      breaking the triangle inequality drawn again.

    Returns ``mass``, ``t_grasp``, ``t_release`` (null when kept), ``radius`` or
    ``inertia[i]``, ``com[i]`` when given.
    """

    name = "payload"
    SPECS = {
        "mass": _Spec(lo=0.0, lo_open=True),
        "t_grasp": _Spec(default=0.0, lo=0.0),
        "t_release": _Spec(default=None, lo=0.0, nullable=True),
        "com": _Spec("vec3", default=None),
        "radius": _Spec(default=0.02, lo=0.0),
        "inertia": _Spec("vec3", default=None, lo=0.0),
    }

    def _check(self):
        if "radius" in self.p.given and "inertia" in self.p.given:
            self.fail("give radius (a solid sphere) or inertia, not both", "inertia")

    def _draw(self, rng, doc, ctx):
        p = self.p
        world = self._world(doc)
        mass = p.draw("mass", rng)
        t_grasp = p.draw("t_grasp", rng)
        t_release = p.draw("t_release", rng)
        if t_release is not None and not t_release > t_grasp:
            raise _Infeasible(f"t_release {t_release} <= t_grasp {t_grasp}")
        out = {"mass": mass, "t_grasp": t_grasp, "t_release": t_release}
        entry = {"mass": mass, "t_grasp": t_grasp, "t_release": t_release}
        if p.has("com"):
            com = p.draw("com", rng)
            entry["com"] = com
            out.update({f"com[{i}]": v for i, v in enumerate(com)})
        if p.has("inertia"):
            inertia = p.draw("inertia", rng)
            a, b, c = inertia
            tol = 1e-9 * max(a, b, c)
            if not (a + b >= c - tol and b + c >= a - tol and a + c >= b - tol):
                raise _Infeasible(f"payload inertia {inertia} breaks the triangle inequality")
            out.update({f"inertia[{i}]": v for i, v in enumerate(inertia)})
        else:
            r = p.draw("radius", rng)
            inertia = [0.4 * mass * r * r] * 3
            out["radius"] = r
        entry["inertia"] = inertia
        world["payloads"] = [entry]
        return out


# ----------------------------------------------------------------------------------
# wind
# ----------------------------------------------------------------------------------
class WindGen(Generator):
    """``wind``: a steady wind with gusts (``world.wind``).

    * ``speed`` (m/s, >= 0) and ``azimuth_deg`` (default 0): the horizontal air velocity,
      the direction the air moves *towards* (from north towards east; a wind "from the
      north" has azimuth 180); ``vertical`` (m/s, NED down positive, default 0).
      ``mean_ned = [speed cos a, speed sin a, vertical]`` is written when any of the three is
      given.
    * ``gust_std`` (m/s, >= 0), ``gust_time_constant`` (s, > 0): written when given.

    Other keys of ``world.wind`` stay. Returns each parameter given.
    """

    name = "wind"
    SPECS = {
        "speed": _Spec(default=None, lo=0.0),
        "azimuth_deg": _Spec(default=None),
        "vertical": _Spec(default=None),
        "gust_std": _Spec(default=None, lo=0.0),
        "gust_time_constant": _Spec(default=None, lo=0.0, lo_open=True),
    }

    def _draw(self, rng, doc, ctx):
        p = self.p
        world, wind = self._world_section(doc, "wind")
        out = {}
        vals = {k: p.draw(k, rng) for k in ("speed", "azimuth_deg", "vertical", "gust_std", "gust_time_constant")
                if p.has(k)}
        out.update(vals)
        if any(k in vals for k in ("speed", "azimuth_deg", "vertical")):
            s, a = vals.get("speed", 0.0), math.radians(vals.get("azimuth_deg", 0.0))
            wind["mean_ned"] = [s * math.cos(a) + 0.0, s * math.sin(a) + 0.0, vals.get("vertical", 0.0)]
        for k in ("gust_std", "gust_time_constant"):
            if k in vals:
                wind[k] = vals[k]
        world["wind"] = wind
        return out


# ----------------------------------------------------------------------------------
# sensors
# ----------------------------------------------------------------------------------
_D = SensorConfig()
#: world.sensors keys (uam_sitl.world._read_sensors) and their defaults in file units
SENSOR_KEYS = {
    "odometry_rate": _D.odometry_rate_hz,
    "position_noise": _D.position_noise,
    "velocity_noise": _D.velocity_noise,
    "attitude_noise_deg": math.degrees(_D.attitude_noise),
    "gyro_rate": _D.imu_rate_hz,
    "gyro_noise": _D.gyro_noise,
    "accel_noise": _D.accel_noise,
    "arm_rate": _D.arm_rate_hz,
    "joint_noise": _D.joint_angle_noise,
    "force_noise": _D.force_noise,
}
NOISE_KEYS = tuple(k for k in SENSOR_KEYS if "noise" in k)


class SensorsGen(Generator):
    """``sensors``: sensor rates and noise (``world.sensors``).

    * any ``world.sensors`` key: ``odometry_rate``, ``gyro_rate``, ``arm_rate`` (Hz, > 0),
      ``position_noise``, ``velocity_noise``, ``attitude_noise_deg``, ``gyro_noise``,
      ``accel_noise``, ``joint_noise``, ``force_noise`` (standard deviations, >= 0): written.
    * ``noise_scale`` (>= 0): multiplies every noise key - the drawn ones, the base's, and the
      defaults of those neither gives - after the draws.
    * ``preset``: passed straight through as ``world.sensors.preset`` (not validated here).
      ``noise_scale`` cannot be combined with a preset (its noise values are not known here).

    Other keys of ``world.sensors`` stay. Returns each parameter given.
    """

    name = "sensors"
    SPECS = {
        **{k: _Spec(default=None, lo=0.0, lo_open=k.endswith("_rate")) for k in SENSOR_KEYS},
        "noise_scale": _Spec(default=None, lo=0.0),
        "preset": _Spec("any", default=None),
    }

    def _check(self):
        if "noise_scale" in self.p.given and "preset" in self.p.given:
            self.fail("noise_scale cannot be combined with preset (the preset's noise values are not known here)",
                      "noise_scale")

    def _draw(self, rng, doc, ctx):
        p = self.p
        world, sensors = self._world_section(doc, "sensors")
        out = {}
        for k in SENSOR_KEYS:
            if p.has(k):
                sensors[k] = out[k] = p.draw(k, rng)
        if p.has("preset"):
            sensors["preset"] = out["preset"] = p.draw("preset", rng)
        if p.has("noise_scale"):
            if "preset" in sensors:
                self.fail("the run's world.sensors has a preset: noise_scale cannot scale its unknown noise values",
                          "noise_scale")
            scale = out["noise_scale"] = p.draw("noise_scale", rng)
            for k in NOISE_KEYS:
                sensors[k] = float(sensors.get(k, SENSOR_KEYS[k])) * scale
        world["sensors"] = sensors
        return out


# ----------------------------------------------------------------------------------
# disturbance
# ----------------------------------------------------------------------------------
class DisturbanceGen(Generator):
    """``disturbance``: wrench steps (``world.disturbances``, the list is replaced).

    ``count`` (integer >= 1, default 1) entries, each drawn on its own:

    * ``torque`` (N m, >= 0, default 0) and ``force`` (N, >= 0, default 0): magnitudes;
    * ``axis``: ``random`` (default; a direction uniform on the sphere, drawn separately for
      the torque and the force) or a fixed vector (normalised; the same for both);
      ``torque_axis`` / ``force_axis`` override it for one of them;
    * ``t_start`` (s, mission time, >= 0, default 0) and ``duration`` (s, > 0, or null =
      stays on; default null): ``t_end = t_start + duration``;
    * ``at``: ``end_effector`` (default, the tool point) or ``vehicle`` (the CoM).

    Each entry is ``{t_start, t_end, torque_ned, force_ned, at}`` (NED). Returns per entry
    ``torque``, ``torque_z`` (its NED z component, signed: the yaw part), ``force``,
    ``t_start``, ``duration`` and ``at``; with ``count`` > 1 each name gets ``[k]``.
    """

    name = "disturbance"
    SPECS = {
        "torque": _Spec(default=0.0, lo=0.0),
        "force": _Spec(default=0.0, lo=0.0),
        "axis": _Spec("axis", default="random"),
        "torque_axis": _Spec("axis", default=None),
        "force_axis": _Spec("axis", default=None),
        "t_start": _Spec(default=0.0, lo=0.0),
        "duration": _Spec(default=None, lo=0.0, lo_open=True, nullable=True),
        "at": _Spec("enum", default="end_effector", choices=("end_effector", "vehicle")),
        "count": _Spec("int", default=1, lo=1),
    }

    def _draw(self, rng, doc, ctx):
        p = self.p
        world = self._world(doc)
        count = p.draw("count", rng)
        entries, out = [], {}
        for k in range(count):
            torque = p.draw("torque", rng)
            t_dir = self._direction("torque_axis", rng)
            force = p.draw("force", rng)
            f_dir = self._direction("force_axis", rng)
            t_start = p.draw("t_start", rng)
            duration = p.draw("duration", rng)
            at = p.draw("at", rng)
            torque_ned = torque * t_dir
            entries.append({
                "t_start": t_start,
                "t_end": None if duration is None else t_start + duration,
                "torque_ned": _list(torque_ned),
                "force_ned": _list(force * f_dir),
                "at": at,
            })
            vals = {"torque": torque, "torque_z": float(torque_ned[2]), "force": force, "t_start": t_start,
                    "duration": duration, "at": at}
            suffix = "" if count == 1 else f"[{k}]"
            out.update({f"{n}{suffix}": v for n, v in vals.items()})
        world["disturbances"] = entries
        return out

    def _direction(self, name: str, rng) -> np.ndarray:
        axis = self.p.values[name].value if self.p.has(name) and self.p.values[name].value is not None else None
        if axis is None:
            axis = self.p.values["axis"].value
        if axis == "random":
            return _unit_sphere(rng)
        a = np.asarray(axis, dtype=float)
        return a / float(np.linalg.norm(a))


GENERATORS: dict[str, type[Generator]] = {
    g.name: g for g in (SurfaceGen, PathGen, VehicleErrorsGen, PayloadGen, WindGen, SensorsGen, DisturbanceGen)
}
ORDER: tuple[str, ...] = ("surface", "path", "vehicle_errors", "payload", "wind", "sensors", "disturbance")
