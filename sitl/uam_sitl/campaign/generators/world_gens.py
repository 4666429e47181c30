"""The generators of the world's other sections: ``vehicle_errors``, ``payload``, ``wind``,
``sensors`` and ``disturbance``, each writing its ``world:`` section of the run's document
(rules in each class docstring and in ``docs/campaign-generators.md``)."""

from __future__ import annotations

import math

import numpy as np

from uam_sitl.world import SensorConfig
from uam_sitl.world.sensor_table import SENSOR_TABLE

from .base import Generator, _list
from .geometry import _unit_sphere
from .params import _Infeasible, _Spec

__all__ = ["VehicleErrorsGen", "PayloadGen", "WindGen", "SensorsGen", "DisturbanceGen", "SENSOR_KEYS", "NOISE_KEYS"]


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
                raise _Infeasible(
                    f"inertia_scale {s3}: the scaled body inertia has principal moments "
                    f"{eig.tolist()}, which no rigid body has"
                )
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
        vals = {
            k: p.draw(k, rng)
            for k in ("speed", "azimuth_deg", "vertical", "gust_std", "gust_time_constant")
            if p.has(k)
        }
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
#: world.sensors keys the generator may set (the declarations of uam_sitl.world.sensor_table
#: marked ``vary``, in their order: the order of the draws) and their defaults in file units
SENSOR_KEYS = {k.vary_key: k.to_file(getattr(_D, k.field)) for k in SENSOR_TABLE if k.vary}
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
            self.fail(
                "noise_scale cannot be combined with preset (the preset's noise values are not known here)",
                "noise_scale",
            )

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
                self.fail(
                    "the run's world.sensors has a preset: noise_scale cannot scale its unknown noise values",
                    "noise_scale",
                )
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
            entries.append(
                {
                    "t_start": t_start,
                    "t_end": None if duration is None else t_start + duration,
                    "torque_ned": _list(torque_ned),
                    "force_ned": _list(force * f_dir),
                    "at": at,
                }
            )
            vals = {
                "torque": torque,
                "torque_z": float(torque_ned[2]),
                "force": force,
                "t_start": t_start,
                "duration": duration,
                "at": at,
            }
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
