"""Mission files: YAML loaded once into frozen dataclasses, validated at load.

A mission file has two top-level sections (format reference: ``config/missions/README.md``):

* ``mission:`` what the flight controller is told: a name, optionally the vehicle file, whether
  the vehicle starts on the ground, and an ordered list of steps (``takeoff``, ``goto``,
  ``hold``, ``arm_move``, ``ee_path``, ``land``). The reference generator that turns the plan
  into setpoints over time is :mod:`uam_fc.trajectory`.
* ``world:`` what the world does to the vehicle: random seed, initial state, contact planes,
  disturbance wrenches, sensor rates and noise, wind. Only the plant reads it
  (``uam_sitl.world``); this loader skips it, so no controller code can see its values.

``load_mission(path) -> MissionFile(mission, source)``. Every error raises
:class:`uam_fc.config.ConfigError` whose message names the file, the step (index and type)
and the key, e.g.
``config/missions/m.yaml: mission.steps[3] (ee_path).segments[1].arc.angle: must be non-zero``.

Decisions (documented in the README as well):

* Plane normals (``ee_path.plane.normal``, ``world.contact_planes[i].normal``) may be given
  with any non-zero length and are normalized; a norm below 1e-6 is rejected.
* In-plane axes are deterministic: ``u`` = NED north projected onto the plane (NED east if the
  normal is within ~5.7 deg of north, i.e. ``|n_north| > 0.995``), or the projection of an
  explicit ``u_axis``; ``v = u x n``. For a horizontal surface facing up (``n = [0, 0, -1]``)
  ``(u, v) = (north, east)``; positive arc angles turn from ``u`` towards ``v`` (clockwise
  seen from the tool side, like a positive NED yaw on a floor).
* ``mission.start: ground`` (default) requires the first step to be ``takeoff``; after a
  ``land`` only a ``takeoff`` may follow; ``takeoff`` while airborne is rejected.
* Path coordinates: with an explicit ``start: [u, v]`` segment ends/centres may be absolute
  (``to``, ``center``: plane coordinates, origin at ``plane.point``) or relative (``by``,
  ``center_by``: offsets from the segment's start point). Without ``start`` the path begins
  at the end effector's position when the step starts (projected onto the plane), so only
  relative coordinates are allowed; the path's shape is thus always known at load and zero
  length lines / zero radius arcs are rejected here.
* No task is skipped in silence: a ``tolerance`` wait (takeoff, goto, land) or an ``ee_path``
  settle that times out is a ``timeout`` failure of the run
  (:class:`uam_fc.trajectory.SequencerFailure`) unless the step says ``on_timeout: continue``
  (then a warning only); an approach that finds no surface is always one (``contact_not_found``).
* Not checked here: whether the arm can reach a target or a plane, which needs the vehicle.
  Body-fixed ``arm_move`` targets are checked against the vehicle's arm once both are loaded
  (:func:`uam_fc.mission_check.check_mission_arm`); world-fixed ones are the controller's job.

All quantities are SI (m, s, rad, N), world NED, body FRD. Vectors are read-only numpy arrays.

This module reads the file: the ``mission:`` section through :mod:`uam_fc.mission_reader`
(with the steps and the plan of :mod:`uam_fc.mission_steps` and the plane and path geometry of
:mod:`uam_fc.mission_geometry`), and gathers the public names of those parts.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .config import ConfigError, Reader, load_yaml
from .mission_geometry import ArcSegment, LineSegment, Plane, Segment, plane_axes
from .mission_reader import read_optional, read_plan, read_plane
from .mission_steps import *  # noqa: F403  (the steps, the plan, DEFAULTS and the choices)
from .mission_steps import MissionFile
from .mission_steps import __all__ as _steps_names

__all__ = [
    "ConfigError",
    "Plane",
    "LineSegment",
    "ArcSegment",
    "Segment",
    "plane_axes",
    *_steps_names,
    "load_mission",
    "mission_from_dict",
    "read_optional",
    "read_plane",
]


def load_mission(path: str | Path) -> MissionFile:
    """Load and validate a mission file; ``mission.vehicle`` is resolved relative to it."""
    path = Path(path)
    return mission_from_dict(load_yaml(path), str(path), base_dir=path.parent)


def mission_from_dict(data: Any, source: str = "<dict>", base_dir: str | Path | None = None) -> MissionFile:
    """Validate a parsed mission document. ``source`` names it in error messages; ``base_dir``
    resolves a relative ``mission.vehicle`` (default: the working directory)."""
    top = Reader(data, source)
    plan = read_plan(top.section("mission"), Path(source).stem if source != "<dict>" else "mission", base_dir)
    top.raw("world", None)  # the plant's (uam_sitl.world), never the controller's
    top.done()
    return MissionFile(plan, source)
