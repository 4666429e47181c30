"""The vehicle the plant flies, from the mission's vehicle and the world.

The controller flies its belief (the mission's vehicle file); the plant flies the truth:
``world.vehicle`` (another vehicle file) or the mission's vehicle, with
``world.vehicle_errors`` applied (:func:`plant_vehicle`), and link 3 combined with the
payloads it holds at the time (:func:`with_payloads`). Pure functions on frozen
:class:`~uam_fc.config.VehicleParams`: no I/O, no clock.

Conventions: body FRD at the plant's true body CoM, arm link ``i`` quantities in its DH
frame ``i`` (:mod:`uam_fc.config`), SI units.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from uam_fc.config import LinkParams, RotorParams, VehicleParams

from .world import Payload, VehicleErrors, World, WorldError

__all__ = ["plant_vehicle", "apply_errors", "combine_link_with_payloads", "with_payloads"]


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def plant_vehicle(vp: VehicleParams, world: World) -> VehicleParams:
    """The vehicle the plant flies: ``world.vehicle`` if the world names one, else ``vp``
    (the mission's), with ``world.vehicle_errors`` applied (:func:`apply_errors`). Payloads
    are not included (they come and go: :func:`with_payloads`). ``vp`` itself when the world
    changes nothing, so a nominal plant is the controller's vehicle bit for bit."""
    base = vp if world.vehicle is None else world.vehicle
    return apply_errors(base, world.vehicle_errors)


def apply_errors(vp: VehicleParams, errors: VehicleErrors) -> VehicleParams:
    """``vp`` with ``errors`` applied (see :class:`~uam_sitl.world.VehicleErrors`):

    - body mass times ``mass_scale``; body inertia ``S I S``, ``S = diag(sqrt(inertia_scale))``
      (diagonal entries exactly ``s_a I_aa``, off-diagonal ``sqrt(s_a s_b) I_ab``);
    - ``com_offset_frd`` ``c``: the body frame moves to the true CoM, so every rotor position
      and the arm mount become ``r - c`` (the body inertia is taken about the true CoM as
      given: ``inertia_scale`` is the knob for inertia errors);
    - every link mass times ``arm_mass_scale``, link ``i``'s CoM plus ``arm_com_offset[i]``
      (frame ``i``);
    - the motor time constant replaced by ``motor_time_constant``, the servo ``kp`` times
      ``servo_kp_scale``.

    ``thrust_scale`` has no field in :class:`~uam_fc.config.VehicleParams` (one motor model
    for all rotors): the plant hands it to its motors. ``vp`` itself if nothing changes.
    Raises :class:`~uam_sitl.world.WorldError` if the scaled inertia is not one a rigid body
    can have (``inertia_scale`` far from uniform breaks the triangle inequality).
    """
    if errors.nominal:
        return vp
    e = errors
    s = e.inertia_scale
    I = np.asarray(vp.inertia, dtype=float)
    inertia = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            inertia[a, b] = s[a] * I[a, a] if a == b else math.sqrt(s[a] * s[b]) * I[a, b]
    eig = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
    if not (eig[0] > 0.0 and eig[0] + eig[1] >= eig[2] * (1.0 - 1e-9)):
        raise WorldError(
            f"world.vehicle_errors.inertia_scale {list(s)}: the scaled body inertia has principal "
            f"moments {eig.tolist()}, which no rigid body has (triangle inequality)"
        )
    c = np.asarray(e.com_offset_frd, dtype=float)
    rotors = tuple(RotorParams(_frozen(np.asarray(r.position_frd, dtype=float) - c), r.spin) for r in vp.rotors)
    links = tuple(
        LinkParams(
            float(lk.mass) * e.arm_mass_scale, _frozen(np.asarray(lk.com, dtype=float) + np.asarray(off)), lk.inertia
        )
        for lk, off in zip(vp.arm.links, e.arm_com_offset)
    )
    arm = dataclasses.replace(
        vp.arm, mount_position=_frozen(np.asarray(vp.arm.mount_position, dtype=float) - c), links=links
    )
    motor = (
        vp.motor
        if e.motor_time_constant is None
        else dataclasses.replace(vp.motor, time_constant=e.motor_time_constant)
    )
    servos = dataclasses.replace(vp.servos, kp=float(vp.servos.kp) * e.servo_kp_scale)
    return dataclasses.replace(
        vp,
        mass=float(vp.mass) * e.mass_scale,
        inertia=_frozen(inertia),
        rotors=rotors,
        motor=motor,
        arm=arm,
        servos=servos,
    )


def _point_inertia(m: float, d) -> np.ndarray:
    """Inertia (3, 3) of a point mass ``m`` at ``d`` about the origin: ``m (|d|^2 E - d d^T)``."""
    d = np.asarray(d, dtype=float)
    return m * (float(d @ d) * np.eye(3) - np.outer(d, d))


def combine_link_with_payloads(link: LinkParams, tool, payloads: Sequence[Payload]) -> LinkParams:
    """Link 3 (``link``, frame 3) with ``payloads`` rigidly attached, as one rigid body.

    ``tool`` (3, m, frame 3): the tool point the payloads' ``com`` are relative to. Result:
    mass ``M = m + sum m_p``; CoM ``c = (m c_link + sum m_p (tool + com_p)) / M``; inertia
    about ``c`` by the parallel-axis theorem, ``I_link + m (|d|^2 E - d d^T)`` with
    ``d = c_link - c``, plus ``diag(I_p) + m_p (|d_p|^2 E - d_p d_p^T)`` per payload
    (``d_p = tool + com_p - c``), all along frame 3's axes. ``link`` itself if there are none.
    """
    if not payloads:
        return link
    m = float(link.mass)
    c_link = np.asarray(link.com, dtype=float)
    tool = np.asarray(tool, dtype=float)
    parts = [(m, c_link, np.asarray(link.inertia, dtype=float))]
    parts += [
        (float(p.mass), tool + np.asarray(p.com, dtype=float), np.diag(np.asarray(p.inertia, dtype=float)))
        for p in payloads
    ]
    M = sum(pm for pm, _, _ in parts)
    c = sum(pm * pc for pm, pc, _ in parts) / M
    inertia = sum(pI + _point_inertia(pm, pc - c) for pm, pc, pI in parts)
    inertia = 0.5 * (inertia + inertia.T)
    return LinkParams(M, _frozen(c), _frozen(inertia))


def with_payloads(vp: VehicleParams, payloads: Sequence[Payload]) -> VehicleParams:
    """``vp`` with link 3 combined with the held ``payloads`` (:func:`combine_link_with_payloads`);
    ``vp`` itself if there are none."""
    if not payloads:
        return vp
    links = vp.arm.links
    link3 = combine_link_with_payloads(links[2], vp.arm.tool, payloads)
    return dataclasses.replace(vp, arm=dataclasses.replace(vp.arm, links=(links[0], links[1], link3)))
