"""The world: one schema for a mission file's ``world:`` section, read by the plant only.

What the world does to the vehicle - initial state, contact planes, disturbance wrenches,
ground, wind, sensor rates and noise, and the vehicle the plant really flies (another vehicle
file, named model errors, payloads the controller is not told about) - as frozen dataclasses
that validate themselves (:class:`WorldError` on a bad value), and the loader that parses a
mission file's ``world:`` section into them once (:func:`load_world`,
:func:`world_from_document`; a bad key raises :class:`uam_fc.config.ConfigError` naming the
file and the key path, e.g. ``config/missions/m.yaml: world.contact_planes[0].stiffness:
must be > 0.0, got 0.0``). The format is documented in ``config/missions/README.md``. A
plant overlay (``load_world(mission, plant_path)``, e.g. ``config/plants/model_errors.yaml``)
replaces the mission's ``world:`` keys one by one, at the top level of ``world:``.

The flight controller never reads this: ``uam_fc.mission`` skips ``world:``. The plant's
world is the truth and the controller's configuration its belief (docs/architecture.md).

Modules: :mod:`.schema` (the dataclasses), :mod:`.sensor_config` (``world.sensors``'s),
:mod:`.sensor_table` (every sensor key declared once), :mod:`.checks` (the value rules'
helpers and :class:`WorldError`), :mod:`.loader` (the YAML), :mod:`.sensors_doc` (the tables
of ``docs/sensors.md``). A value rule is checked once, by the dataclass; the loader checks
what only the file has (its structure, the types of its values, its own keys) and reports a
rule the dataclass finds broken at the file's key.

Conversions at load: ``attitude_noise_deg`` to rad; the wind's air velocity (m/s) to a force
on the vehicle CoM with the linear drag :data:`WIND_DRAG`, and its gust correlation time to
the frequency of a sinusoidal gust (:class:`Wind`); a contact plane without ``size`` is
infinite and touches at any depth (its ``thickness`` is ignored).

Faults the world injects, as pure functions of simulated time (deterministic, resumable):
a contact plane's ``changes`` (:class:`PlaneChange`: its stiffness and its position along
its normal change in flight, ramped linearly) and the wrist force sensor's ``force_fault``
(:class:`ForceFault`: NaN, frozen or zero from a time on).

Frames and units: NED world, FRD body at the vehicle CoM, SI units, angles in rad.
"""

from __future__ import annotations

from .checks import WorldError, finite_vec3
from .loader import WIND_DRAG, load_world, world_from_document
from .schema import ContactPlane, Disturbance, Ground, Payload, PlaneChange, VehicleErrors, Wind, World, ramp_schedule
from .sensor_config import FORCE_FAULT_MODES, ODOMETRY_RATE_RANGE_HZ, ForceFault, SensorConfig

__all__ = [
    "WorldError",
    "PlaneChange",
    "ContactPlane",
    "Disturbance",
    "Wind",
    "Ground",
    "ForceFault",
    "FORCE_FAULT_MODES",
    "SensorConfig",
    "VehicleErrors",
    "Payload",
    "World",
    "WIND_DRAG",
    "load_world",
    "world_from_document",
    "finite_vec3",
    "ramp_schedule",
    "ODOMETRY_RATE_RANGE_HZ",
]
