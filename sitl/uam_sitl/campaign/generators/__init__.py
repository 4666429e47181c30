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

from .base import MAX_ATTEMPTS, GenContext, Generator
from .geometry import TOUCH_MARGIN_M
from .params import ScenarioError
from .path import MIN_SEGMENT_M, PathGen
from .surface import APPROACH_CLEARANCE_M, FACE_MIN_TILT_DEG, GROUND_CLEARANCE_M, SurfaceGen
from .world_gens import NOISE_KEYS, SENSOR_KEYS, DisturbanceGen, PayloadGen, SensorsGen, VehicleErrorsGen, WindGen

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
    "SENSOR_KEYS",
    "NOISE_KEYS",
    "FACE_MIN_TILT_DEG",
    "APPROACH_CLEARANCE_M",
    "TOUCH_MARGIN_M",
    "MIN_SEGMENT_M",
    "GROUND_CLEARANCE_M",
]

GENERATORS: dict[str, type[Generator]] = {
    g.name: g for g in (SurfaceGen, PathGen, VehicleErrorsGen, PayloadGen, WindGen, SensorsGen, DisturbanceGen)
}
ORDER: tuple[str, ...] = ("surface", "path", "vehicle_errors", "payload", "wind", "sensors", "disturbance")
