"""What the world pushes the vehicle with: contact planes, disturbances, ground, wind.

:meth:`Environment.wrench` computes, from the state at the start of a plant step, the
wrench held over that step as an :class:`EnvironmentWrench`:

- contact planes: a compliant spring-damper at the tool point (normal force
  ``max(0, k delta - c v_n)``, ``delta`` the penetration), regularised Coulomb friction
  ``mu F_n v_t / sqrt(|v_t|^2 + v_slip^2)`` plus viscous ``c_t v_t``. MuJoCo's own point
  contact chattered on a sliding tool (its normal force dropped to zero on about a fifth of
  the samples with friction off and the base fixed), and this
  model is the same whichever engine integrates. A plane with ``changes``
  (:class:`~uam_sitl.world.PlaneChange`) has, at the step's start time ``t``, the stiffness
  and the offset ``o`` along its normal of :meth:`ContactPlane.state_at
  <uam_sitl.world.ContactPlane.state_at>`: the surface point is ``point + o n``, the
  penetration ``delta + o``, and the damper sees the normal velocity relative to the moving
  surface, ``v_n - o_dot``. This is the only place the planes act: the MuJoCo engine's model
  has no plane geoms and its collision detection is off (:mod:`uam_sitl.engines`), the
  ground is a horizontal plane of its own, and the plant log's true normal force
  (``contact_force_n``) is this model's;
- scheduled disturbance wrenches (NED, :class:`~uam_sitl.world.Disturbance`) at the tool
  or at the vehicle CoM;
- ground: spring-damper feet (default at the rotor hubs, FRD z = 0) on the plane
  ``z = ground.z_ned`` (NED, down positive: the vehicle stays at ``p_z <~ z_ned``), with
  regularised Coulomb friction, so the vehicle can sit on the ground before take-off.
  Only the vehicle body touches the ground; the arm does not;
- wind: constant plus sinusoidal gust force at the vehicle CoM (NED);
- an extra body wrench held until changed (:meth:`Environment.set_external_body_wrench`).

The tool point and its velocity come from the engine (``tool_kinematics``), so the contact
sees the same kinematics the engine integrates. Pure: no I/O, no clock; the world's values
are unpacked into floats once, at construction, for the 1 kHz step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uam_fc.config import VehicleParams

from .world import World, finite_vec3, ramp_schedule

__all__ = ["EnvironmentWrench", "NO_WRENCH", "Environment", "ZERO3"]

ZERO3 = (0.0, 0.0, 0.0)

# (x, R) -> (tool point relative to the vehicle CoM (NED, m), tool velocity (NED, m/s))
ToolKinematics = Callable[[list, tuple], tuple[tuple, tuple]]


@dataclass(frozen=True, slots=True)
class EnvironmentWrench:
    """The wrench the environment applies over one plant step, each vector 3 floats, NED.

    ``force_tip_ned_n`` (N), ``torque_tip_ned_nm`` (N m): the total at the tool point
    (contact planes plus scheduled tip disturbances); ``r_tool_ned_m`` (m): the tool point
    relative to the vehicle CoM where the tool kinematics ran this step, else zeros (then
    the tip force is zero). ``contact_force_ned_n`` (N): the contact planes' part of the tip
    force; ``contact_normal_force_n`` (N, >= 0): its normal magnitude summed over planes;
    ``in_contact``: the tool penetrates a plane. ``force_body_ned_n`` (N, at the CoM) and
    ``torque_body_ned_nm`` (N m, about the CoM): ground, wind, vehicle disturbances and the
    external wrench on the vehicle body.
    """

    force_tip_ned_n: tuple
    torque_tip_ned_nm: tuple
    r_tool_ned_m: tuple
    contact_force_ned_n: tuple
    contact_normal_force_n: float
    in_contact: bool
    force_body_ned_n: tuple
    torque_body_ned_nm: tuple


NO_WRENCH = EnvironmentWrench(ZERO3, ZERO3, ZERO3, ZERO3, 0.0, False, ZERO3, ZERO3)


class Environment:
    """The world's forces on the vehicle ``vp`` and its tool.

    ``world``: :class:`~uam_sitl.world.World`; ``tool_reach_m``: an upper bound of the
    tool's distance from the vehicle CoM (m), for a quick rejection of planes out of reach;
    ``tool_kinematics``: the engine's ``(x, R) -> (r_tool_ned, v_tool_ned)``.
    """

    def __init__(self, vp: VehicleParams, world: World, tool_reach_m: float, tool_kinematics: ToolKinematics):
        self.world = world
        self._tool_kinematics = tool_kinematics
        # Per plane, as floats: point, normal, stiffness, damping, friction, viscous friction,
        # slip velocity, thickness, patch (None: infinite), changes (None: fixed, else its
        # (stiffness, offset) schedules of ramp_schedule).
        self._planes = [
            (
                tuple(p.point_ned.tolist()),
                tuple(p.normal_ned.tolist()),
                p.stiffness,
                p.damping,
                p.friction,
                p.viscous_friction,
                p.slip_velocity,
                float(p.thickness),
                None
                if p.size is None
                else (tuple(p.u_ned.tolist()), tuple(p.v_ned.tolist()), 0.5 * p.size[0], 0.5 * p.size[1]),
                p.schedules() if p.changes else None,
            )
            for p in world.contact_planes
        ]
        # Per plane: the range (min, max) of its offset over all time (linear ramps between the
        # targets stay inside it), for the quick rejection, which does not depend on time.
        self._offset_range = [
            (0.0, 0.0) if c is None else (min([0.0] + [e[2] for e in c[1]]), max([0.0] + [e[2] for e in c[1]]))
            for c in (pl[9] for pl in self._planes)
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
                for d in world.disturbances
                if d.at == at
            )

        self._tip_schedule = _sched("end_effector")
        self._body_schedule = _sched("vehicle")
        w = world.wind
        self._wind = (
            None if w is None else (*w.force_ned.tolist(), *w.gust_ned.tolist(), 2.0 * math.pi * w.gust_frequency_hz)
        )
        # With a margin far above round-off, for the contact planes' quick rejection.
        self._tool_reach = tool_reach_m * (1.0 + 1e-9) + 1e-6
        self.reset()

    def reset(self) -> None:
        """No external body wrench."""
        self._ext_force_ned = ZERO3
        self._ext_torque_ned = ZERO3

    def set_external_body_wrench(self, force_ned=ZERO3, torque_ned=ZERO3) -> None:
        """Hold an extra wrench on the vehicle body (force N at the CoM and torque N m about
        it, NED) until changed - a tether, a test rig, a hand."""
        self._ext_force_ned = tuple(finite_vec3(force_ned, "force_ned").tolist())
        self._ext_torque_ned = tuple(finite_vec3(torque_ned, "torque_ned").tolist())

    def wrench(self, t: float, x: list, R: tuple) -> EnvironmentWrench:
        """The wrench held over the step from ``t`` (s) at the state ``x`` (the plant's 19
        floats) with ``R`` its ``R_ned_frd`` (9 floats, row-major)."""
        f_tip, torque_tip, contact, fn_total, in_contact, r = self._tip_wrench(t, x, R)
        f_body, torque_body = self._body_wrench(t, x, R)
        return EnvironmentWrench(f_tip, torque_tip, r, contact, fn_total, in_contact, f_body, torque_body)

    def _tip_wrench(self, t: float, x: list, R: tuple):
        """Wrench at the tool (NED) from the contact planes and the schedule."""
        fx = fy = fz = 0.0
        nx = ny = nz = 0.0
        for t0, t1, dfx, dfy, dfz, dnx, dny, dnz in self._tip_schedule:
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
        r = ZERO3
        if fx or fy or fz or ((nx or ny or nz) and self._planes) or (self._planes and self.tool_may_touch(x)):
            r, v = self._tool_kinematics(x, R)
            px, py, pz = x[0] + r[0], x[1] + r[1], x[2] + r[2]
            for p0, n, k, c, mu, c_t, v_slip, thick, patch, sched in self._planes:
                depth = (p0[0] - px) * n[0] + (p0[1] - py) * n[1] + (p0[2] - pz) * n[2]
                o_dot = 0.0
                if sched is not None:
                    k = ramp_schedule(k, sched[0], t)[0]
                    o, o_dot = ramp_schedule(0.0, sched[1], t)
                    depth += o
                if depth <= 0.0 or depth > thick:
                    continue
                if patch is not None:
                    u, w, hu, hw = patch
                    dx, dy, dz = px - p0[0], py - p0[1], pz - p0[2]
                    if abs(dx * u[0] + dy * u[1] + dz * u[2]) > hu or abs(dx * w[0] + dy * w[1] + dz * w[2]) > hw:
                        continue
                in_contact = True
                vn = v[0] * n[0] + v[1] * n[1] + v[2] * n[2]
                fn = k * depth - c * (vn - o_dot)
                if fn <= 0.0:
                    continue
                fn_total += fn
                tx, ty, tz = v[0] - vn * n[0], v[1] - vn * n[1], v[2] - vn * n[2]
                g = mu * fn / math.sqrt(tx * tx + ty * ty + tz * tz + v_slip * v_slip) + c_t
                cx += fn * n[0] - g * tx
                cy += fn * n[1] - g * ty
                cz += fn * n[2] - g * tz
        return (fx + cx, fy + cy, fz + cz), (nx, ny, nz), (cx, cy, cz), fn_total, in_contact, r

    def tool_may_touch(self, x: list) -> bool:
        """Whether the tool can be in contact with a plane, from the CoM position alone (the
        tool is within ``_tool_reach`` of it; a moving plane anywhere in its offset range): if
        not, the contact loop would find no contact, so the tool kinematics can be skipped."""
        px, py, pz = x[0], x[1], x[2]
        reach = self._tool_reach
        for (p0, n, _k, _c, _mu, _ct, _vs, thick, patch, _ch), (o_min, o_max) in zip(self._planes, self._offset_range):
            # The tool's penetration depth lies in [depth_com - reach, depth_com + reach],
            # plus the plane's offset.
            depth_com = (p0[0] - px) * n[0] + (p0[1] - py) * n[1] + (p0[2] - pz) * n[2]
            if depth_com + o_max + reach <= 0.0 or depth_com + o_min - reach > thick:
                continue
            if patch is not None:
                u, w, hu, hw = patch
                dx, dy, dz = px - p0[0], py - p0[1], pz - p0[2]
                if (
                    abs(dx * u[0] + dy * u[1] + dz * u[2]) > hu + reach
                    or abs(dx * w[0] + dy * w[1] + dz * w[2]) > hw + reach
                ):
                    continue
            return True
        return False

    def _body_wrench(self, t: float, x: list, R: tuple):
        """Force (NED, at the CoM) and torque (NED, about the CoM) on the vehicle body."""
        Fx, Fy, Fz = self._ext_force_ned
        Nx, Ny, Nz = self._ext_torque_ned
        if self._wind is not None:
            # Wind.force(t), on the floats kept at construction
            wfx, wfy, wfz, gx, gy, gz, omega_gust = self._wind
            sg = math.sin(omega_gust * t)
            Fx, Fy, Fz = Fx + (wfx + gx * sg), Fy + (wfy + gy * sg), Fz + (wfz + gz * sg)
        for t0, t1, dfx, dfy, dfz, dnx, dny, dnz in self._body_schedule:
            if t0 <= t and (t1 is None or t < t1):  # Disturbance.active
                Fx, Fy, Fz = Fx + dfx, Fy + dfy, Fz + dfz
                Nx, Ny, Nz = Nx + dnx, Ny + dny, Nz + dnz
        g = self.world.ground
        if g is not None and x[2] + self._feet_reach > g.z_ned:
            k, c, mu, vs, z0 = g.stiffness, g.damping, g.friction, g.slip_velocity, g.z_ned
            vx, vy, vz = x[3], x[4], x[5]
            ox, oy, oz = x[10], x[11], x[12]
            for a, b, e in self._feet:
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
        return (Fx, Fy, Fz), (Nx, Ny, Nz)
