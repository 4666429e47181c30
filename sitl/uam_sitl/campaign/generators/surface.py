"""``surface``: move the work surface to a drawn orientation, and the approach with it
(:class:`SurfaceGen`; its rules in its docstring and in ``docs/campaign-generators.md``)."""

from __future__ import annotations

import math

import numpy as np

from uam_fc.mission import plane_axes

from .base import Generator, _list, _num, _vec
from .geometry import _TOL, _leg_touches, _normal_of, _Patch, _rotation_between, _rz, _wrap
from .params import _Infeasible, _Spec
from .step_states import NotFollowable, reference_states

__all__ = ["SurfaceGen", "FACE_MIN_TILT_DEG", "APPROACH_CLEARANCE_M", "GROUND_CLEARANCE_M"]

#: A surface tilted less than this (deg) counts as flat: the vehicle keeps the base heading.
FACE_MIN_TILT_DEG = 1.0
#: m: the tool keeps this far from a moved surface's patch when the approach flies round it
#: (above its highest point on the way in, in front of it otherwise).
APPROACH_CLEARANCE_M = 0.10
#: m: moved surfaces and the vehicle stay at least this far above the ground (NED z 0).
GROUND_CLEARANCE_M = 0.10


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
            if any(
                np.allclose(cpt, bp, rtol=0.0, atol=_TOL) and np.allclose(cn, bn, rtol=0.0, atol=_TOL)
                for bp, bn, _ in base_planes
            ):
                moved.append((k, cu))
        if not moved:
            self.fail(
                "no world.contact_planes entry coincides with the ee_path plane (same point and normal): "
                "the surface to move is missing"
            )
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
            patches.append(
                _Patch(
                    _vec(cp["point"]),
                    n_,
                    u_,
                    v_,
                    None if size is None else tuple(size),
                    float(cp.get("thickness", 0.1)),
                )
            )
        for pt in patches:
            if pt.bottom_z() > -GROUND_CLEARANCE_M:
                raise _Infeasible(
                    f"the moved surface reaches down to NED z {pt.bottom_z():.3f} m, "
                    f"within {GROUND_CLEARANCE_M} m of the ground"
                )

        horizontal = math.hypot(n1[0], n1[1])
        face = math.atan2(-n1[1], -n1[0]) if tilt >= FACE_MIN_TILT_DEG and horizontal > 1e-9 else None
        via_any, yaw_first = self._move_vehicle(
            steps, world, ctx, move_point, face, math.radians(heading_offset), patches
        )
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
                self.fail(
                    f"mission.steps[{first_ee}] (ee_path): the base mission needs a goto between the last "
                    "takeoff/arm_move and the ee_path (the approach), so the vehicle can turn to the moved "
                    "surface"
                )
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
                    raise _Infeasible(
                        f"mission.steps[{i}] (goto) would go to {_list(p_new)} (NED), within "
                        f"{GROUND_CLEARANCE_M} m of the ground"
                    )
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
            if _leg_touches(prev_veh, prev_yaw, via, yaw1, tool_frd, patches) or _leg_touches(
                via, yaw1, p1, yaw1, tool_frd, patches
            ):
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
        """The reference state before each step (:func:`~.step_states.reference_states`);
        a mission the generator cannot follow fails naming the campaign file."""
        try:
            return reference_states(steps, world, ctx.vehicle)
        except NotFollowable as exc:
            self.fail(str(exc))
