"""MuJoCo model (MJCF text) of the aerial manipulator, generated from the vehicle YAML.

Frames and conventions of the generated model:

* The MuJoCo world frame is NED: gravity is ``(0, 0, +g)`` (z points down).
* Body ``vehicle`` carries a free joint (``root``). Its body frame is the vehicle CoM
  (the quadrotor without the arm) with FRD axes; ``inertial pos = 0``, so MuJoCo's free
  joint ``qpos = [p_ned(3), q_wxyz(4)]`` and ``qvel = [v_ned(3), omega_frd(3)]`` are
  exactly the project's ``p_ned``, ``q_wxyz``, ``v_ned``, ``omega_frd``.
* Arm bodies ``link1..link3`` nest in Craig's modified DH convention: body ``i`` sits at
  ``Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_offset_i) Tz(d_i)`` relative to its parent (for
  link 1 the parent frame is the mount, frame 0, at ``mount_position`` / ``mount_rpy`` in
  the vehicle body), and hinge ``joint<i>`` turns about the body's local z, so the body
  frame *is* DH frame ``i`` and MuJoCo's hinge angle is ``q_i``.
* Sites: ``tool`` (the tool point, in link 3), ``rotor1..rotorN`` (rotor hubs, axes FRD),
  ``mount`` (frame 0).
* Payloads (``payloads=``): body ``payload<k>`` (k = 1..) fixed in link 3 (no joint) with
  its frame at the payload's CoM, ``tool + com`` in frame 3, axes those of frame 3, and the
  payload's mass and diagonal inertia. The plant's MuJoCo engine sets ``body_mass`` /
  ``body_inertia`` of these bodies at run time (zero while a payload is not held).
* Actuators, in this order (``data.ctrl`` indices):
  ``0..2``: ``servo1..3``, motor on each hinge, gear 1, ``ctrlrange = +-servos.max_torque``
  (N m);
  ``3..3+N-1``: ``thrust1..N``, one per rotor on its site with gear
  ``(0, 0, -1, 0, 0, spin * k_m)``: ``ctrl`` is the rotor thrust (N), applied along -z of
  the body together with its drag torque ``spin k_m f`` about body z. Being site
  transmissions, they stay body-fixed within an RK4 step.
* Geoms: a small tool sphere (``tool_geom``) is the only geom that collides; contact
  planes (``plane<k>``) collide with it. All other geoms are visual only
  (``contype = conaffinity = 0``) and carry no mass (the inertias come from the YAML).

The plant (``uam_sitl.plant``) does not rely on MuJoCo's contact solver by default (see its
docstring); the planes here exist for MuJoCo-native contact experiments and for viewing.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from uam_fc.config import VehicleParams
from uam_fc.geometry import rotmat_to_quat, rpy_to_rotmat

# The vehicle's visual geoms, which the plant's clearance checks use as well
# (:mod:`uam_sitl.extremes`): the frame box's half sizes, the rotor hubs' and the links' radii (m).
FRAME_HALF_M = (0.12, 0.12, 0.02)
ROTOR_HUB_RADIUS_M = 0.02
LINK_RADIUS_M = 0.008

__all__ = ["build_mjcf", "MjcfError", "ACTUATOR_SERVO0", "ACTUATOR_THRUST0"]

#: ``data.ctrl`` index of the first joint servo actuator.
ACTUATOR_SERVO0 = 0
#: ``data.ctrl`` index of the first rotor-thrust actuator.
ACTUATOR_THRUST0 = 3


class MjcfError(ValueError):
    """An input cannot be turned into a valid MJCF model."""


def _f(v: float) -> str:
    return repr(float(v))


def _vec(v: Iterable[float]) -> str:
    return " ".join(_f(x) for x in v)


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array(((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c)))


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array(((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0)))


def _pose_attrs(R: np.ndarray, p: np.ndarray) -> str:
    return f'pos="{_vec(p)}" quat="{_vec(rotmat_to_quat(R))}"'


def _fullinertia(I: Any) -> str:
    I = np.asarray(I, dtype=float)
    return _vec((I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]))


def _plane_fields(plane: Any, k: int) -> tuple[np.ndarray, np.ndarray, float]:
    """(point, unit normal, friction) of a plane given as an object or a 3-tuple."""
    if hasattr(plane, "point_ned"):
        point, normal, friction = plane.point_ned, plane.normal_ned, getattr(plane, "friction", 0.0)
    elif isinstance(plane, dict):
        point, normal, friction = plane["point"], plane["normal"], plane.get("friction", 0.0)
    else:
        try:
            point, normal, friction = plane
        except (TypeError, ValueError):
            raise MjcfError(f"contact_planes[{k}]: expected (point, normal, friction), got {plane!r}") from None
    point = np.asarray(point, dtype=float).reshape(-1)
    normal = np.asarray(normal, dtype=float).reshape(-1)
    n = float(np.linalg.norm(normal)) if normal.shape == (3,) else 0.0
    if point.shape != (3,) or not np.all(np.isfinite(point)):
        raise MjcfError(f"contact_planes[{k}]: point must be 3 finite numbers, got {point.tolist()}")
    if not (n > 0.0 and math.isfinite(n)):
        raise MjcfError(f"contact_planes[{k}]: normal must be a non-zero 3-vector, got {normal.tolist()}")
    friction = float(friction)
    if not (friction >= 0.0 and math.isfinite(friction)):
        raise MjcfError(f"contact_planes[{k}]: friction must be >= 0, got {friction}")
    return point, normal / n, friction


def build_mjcf(
    vp: VehicleParams,
    *,
    contact_planes: Sequence[Any] = (),
    timestep: float = 0.001,
    armature: float | None = None,
    damping: float | None = None,
    gravity: float | None = None,
    integrator: str = "RK4",
    joint_limits: bool = True,
    tool_radius: float = 0.005,
    solref: Sequence[float] = (0.01, 1.0),
    solimp: Sequence[float] = (0.95, 0.99, 0.001, 0.5, 2.0),
    condim: int = 3,
    cone: str = "elliptic",
    impratio: float = 1.0,
    payloads: Sequence[Any] = (),
) -> str:
    """MJCF text of the vehicle and arm described by ``vp`` (see the module docstring).

    ``contact_planes``: planes the tool sphere (radius ``tool_radius``, m) can touch, each an
    object with ``point_ned``, ``normal_ned`` (unit, pointing out of the surface toward the
    tool) and ``friction``, or a ``(point, normal, friction)`` tuple, NED.
    ``armature`` (kg m^2) and ``damping`` (N m s/rad) default to ``vp.servos``; ``gravity``
    (m/s^2, along +z NED) to ``vp.gravity``. ``joint_limits=False`` leaves the hinges
    unlimited. ``solref``, ``solimp``, ``condim``, ``cone``, ``impratio`` are MuJoCo's contact
    parameters for the tool-plane pairs. ``integrator``: MuJoCo's ``Euler``, ``RK4``,
    ``implicit`` or ``implicitfast``. ``payloads``: objects with ``mass`` (kg), ``com`` (3, m,
    frame 3, from the tool point) and ``inertia`` (3, kg m^2, diagonal about their CoM), e.g.
    :class:`uam_sitl.world.Payload`, each a body fixed to link 3.
    """
    if not (timestep > 0.0 and math.isfinite(timestep)):
        raise MjcfError(f"timestep must be > 0, got {timestep}")
    if integrator not in ("Euler", "RK4", "implicit", "implicitfast"):
        raise MjcfError(f"integrator must be Euler, RK4, implicit or implicitfast, got {integrator!r}")
    if cone not in ("pyramidal", "elliptic"):
        raise MjcfError(f"cone must be pyramidal or elliptic, got {cone!r}")
    if condim not in (1, 3, 4, 6):
        raise MjcfError(f"condim must be 1, 3, 4 or 6, got {condim}")
    if not tool_radius > 0.0:
        raise MjcfError(f"tool_radius must be > 0, got {tool_radius}")
    servos = vp.servos
    arm = vp.arm
    g = float(vp.gravity if gravity is None else gravity)
    arm_armature = float(servos.armature if armature is None else armature)
    arm_damping = float(servos.damping if damping is None else damping)
    if arm_armature < 0.0 or arm_damping < 0.0:
        raise MjcfError(f"armature and damping must be >= 0, got {arm_armature}, {arm_damping}")
    k_m = float(vp.motor.torque_coefficient)
    sr = _vec(solref)
    si = _vec(solimp)

    lines: list[str] = []
    out = lines.append
    out(f'<mujoco model="{vp.name}">')
    out('  <compiler angle="radian" inertiafromgeom="false" autolimits="false"/>')
    out(
        f'  <option timestep="{_f(timestep)}" gravity="0 0 {_f(g)}" integrator="{integrator}" '
        f'cone="{cone}" impratio="{_f(impratio)}"/>'
    )
    out("  <default>")
    out('    <geom contype="0" conaffinity="0" rgba="0.6 0.6 0.7 1"/>')
    out("  </default>")
    out("  <worldbody>")
    for k, plane in enumerate(contact_planes):
        point, normal, friction = _plane_fields(plane, k)
        out(
            f'    <geom name="plane{k}" type="plane" size="0 0 1" pos="{_vec(point)}" zaxis="{_vec(normal)}" '
            f'contype="1" conaffinity="1" condim="{condim}" friction="{_f(friction)} 0.005 0.0001" '
            f'solref="{sr}" solimp="{si}" rgba="0.8 0.8 0.8 0.5"/>'
        )
    out('    <body name="vehicle" pos="0 0 0">')
    out('      <freejoint name="root"/>')
    out(f'      <inertial pos="0 0 0" mass="{_f(vp.mass)}" fullinertia="{_fullinertia(vp.inertia)}"/>')
    out(f'      <geom name="frame" type="box" size="{FRAME_HALF_M[0]} {FRAME_HALF_M[1]} {FRAME_HALF_M[2]}"/>')
    for i, rotor in enumerate(vp.rotors):
        out(f'      <site name="rotor{i + 1}" pos="{_vec(rotor.position_frd)}" size="{ROTOR_HUB_RADIUS_M}"/>')
    R0 = np.asarray(rpy_to_rotmat(arm.mount_rpy), dtype=float)
    p0 = np.asarray(arm.mount_position, dtype=float)
    out(f'      <site name="mount" {_pose_attrs(R0, p0)} size="0.01"/>')
    # Frame-0 transform folded into link 1's placement (MuJoCo needs no massless mount body).
    R_parent, p_parent = R0, p0
    indent = "      "
    for i, (joint, link) in enumerate(zip(arm.joints, arm.links)):
        Rx = _rx(joint.alpha)
        R_rel = Rx @ _rz(joint.theta_offset)
        p_rel = np.array((joint.a, 0.0, 0.0)) + Rx @ np.array((0.0, 0.0, joint.d))
        R = R_parent @ R_rel
        p = p_parent + R_parent @ p_rel
        out(f'{indent}<body name="link{i + 1}" {_pose_attrs(R_rel, p_rel) if i else _pose_attrs(R, p)}>')
        lo, hi = (float(v) for v in joint.limits)
        limit_attrs = f'limited="true" range="{_f(lo)} {_f(hi)}"' if joint_limits else 'limited="false"'
        out(
            f'{indent}  <joint name="joint{i + 1}" type="hinge" axis="0 0 1" pos="0 0 0" '
            f'{limit_attrs} armature="{_f(arm_armature)}" damping="{_f(arm_damping)}"/>'
        )
        out(
            f'{indent}  <inertial pos="{_vec(link.com)}" mass="{_f(link.mass)}" '
            f'fullinertia="{_fullinertia(link.inertia)}"/>'
        )
        # Visual capsule from the frame origin to the next frame's origin (or the tool).
        if i + 1 < len(arm.joints):
            nxt = arm.joints[i + 1]
            end = np.array((nxt.a, 0.0, 0.0)) + _rx(nxt.alpha) @ np.array((0.0, 0.0, nxt.d))
        else:
            end = np.asarray(arm.tool, dtype=float)
        if float(np.linalg.norm(end)) > 1e-6:
            out(
                f'{indent}  <geom name="link{i + 1}_geom" type="capsule" size="{LINK_RADIUS_M}" '
                f'fromto="0 0 0 {_vec(end)}"/>'
            )
        else:
            out(f'{indent}  <geom name="link{i + 1}_geom" type="sphere" size="0.015"/>')
        if i == len(arm.joints) - 1:
            tool = _vec(arm.tool)
            out(f'{indent}  <site name="tool" pos="{tool}" size="0.006"/>')
            out(
                f'{indent}  <geom name="tool_geom" type="sphere" size="{_f(tool_radius)}" pos="{tool}" '
                f'contype="1" conaffinity="1" condim="{condim}" solref="{sr}" solimp="{si}" rgba="0.9 0.2 0.2 1"/>'
            )
            for k, payload in enumerate(payloads):
                pos = np.asarray(arm.tool, dtype=float) + np.asarray(payload.com, dtype=float)
                mass = float(payload.mass)
                inertia = np.asarray(payload.inertia, dtype=float).reshape(3)
                if not (
                    mass > 0.0
                    and math.isfinite(mass)
                    and np.all(np.isfinite(pos))
                    and np.all(np.isfinite(inertia))
                    and np.all(inertia >= 0.0)
                ):
                    raise MjcfError(f"payloads[{k}]: need mass > 0, a finite com and inertia >= 0")
                out(f'{indent}  <body name="payload{k + 1}" pos="{_vec(pos)}">')
                out(f'{indent}    <inertial pos="0 0 0" mass="{_f(mass)}" diaginertia="{_vec(inertia)}"/>')
                out(f'{indent}    <geom name="payload{k + 1}_geom" type="sphere" size="0.012" rgba="0.2 0.6 0.9 1"/>')
                out(f"{indent}  </body>")
        R_parent, p_parent = R, p
        indent += "  "
    for _ in range(len(arm.joints)):
        indent = indent[:-2]
        out(f"{indent}</body>")
    out("    </body>")
    out("  </worldbody>")
    out("  <actuator>")
    t_max = float(servos.max_torque)
    for i in range(len(arm.joints)):
        out(
            f'    <motor name="servo{i + 1}" joint="joint{i + 1}" gear="1" ctrllimited="true" '
            f'ctrlrange="{_f(-t_max)} {_f(t_max)}"/>'
        )
    for i, rotor in enumerate(vp.rotors):
        out(
            f'    <motor name="thrust{i + 1}" site="rotor{i + 1}" gear="0 0 -1 0 0 {_f(rotor.spin * k_m)}" '
            f'ctrllimited="false"/>'
        )
    out("  </actuator>")
    out("</mujoco>")
    return "\n".join(lines) + "\n"
