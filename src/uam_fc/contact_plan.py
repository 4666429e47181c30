"""Planning of a contact task: the heading to press with, and the yaw torque the contact needs.

Pure (no I/O, no clocks, no globals): used at mission load (:mod:`uam_fc.mission_check`) and
when an ``ee_path`` step starts (:mod:`uam_fc.trajectory`). The rule and its reasons are
written up in ``docs/contact-heading.md``.

**Why the heading matters.** A quadrotor's yaw torque comes only from rotor drag
(``torque_coefficient`` x thrust differences): ~0.29 N m at hover for ``config/vehicle.yaml``,
the weakest of its axes. The contact pushes on the tool with ``f = F n + f_fric`` (``n`` the
plane's unit normal out of the surface, ``F`` the normal force, ``f_fric`` Coulomb friction
against the tool's sliding direction). The tool sits at ``r`` from the vehicle CoM; the yaw
moment about the vertical (NED z) is ``M = r_x f_y - r_y f_x``: only the *horizontal* lever
``r_h`` and the horizontal force ``f_h`` count, ``|M| = |r_h| |f_h| |sin(angle between them)|``.
The vehicle keeps the posture ``posture_frd`` during the step, so ``r = R_z(yaw) posture_frd``
and the heading turns the lever.

**Heading rule** (:func:`task_heading`): turn the vehicle so that the tool's horizontal offset
from the CoM points along ``-n_h`` (``n_h`` the horizontal part of the normal): then the normal
force lies in the vertical plane through the CoM and the tool (the arm's plane) and has no yaw
moment at all, whatever ``F``. The vertical part of ``n`` never has one. The other zero, the
tool along ``+n_h``, would put the vehicle over (or into) the surface.

**What no heading can do: friction.** Friction opposes the tool's motion, so its direction
follows the path's tangent ``t`` (in the plane), which turns along a path of arcs and corners
while the heading stays fixed. Its moment is ``mu F |r_h| |t_h| |sin(angle(r_h, t_h))|``: zero
only where the tool moves along the arm's plane (towards or away from the CoM, e.g. straight
down a slope whose normal faces the arm), largest (``mu F |r_h|`` on a table, ``|t_h| = 1``)
where it moves across it. It is bounded by ``mu F |r_h|``; only a lower force, a lower friction
or a shorter horizontal lever (a posture with the tool closer under the CoM) reduce it - a
slower path does not, Coulomb friction does not depend on speed.

The demand (:func:`contact_yaw_demand`) is compared with the mixer's yaw authority at hover
(:func:`yaw_authority_nm`) by :func:`uam_fc.mission_check.check_contact_yaw`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .config import VehicleParams
from .mission import ArcSegment, EePathStep
from .model.mixer import Mixer
from .vectors import wrap_angle

__all__ = [
    "LEVEL_TILT",
    "MIN_LEVER",
    "ARC_STEP",
    "YawDemand",
    "task_heading",
    "worst_heading",
    "yaw_authority_nm",
    "contact_yaw_demand",
    "yaw_fit",
]

LEVEL_TILT = math.radians(3.0)  # rad: a surface tilted less than this counts as level (a table)
MIN_LEVER = 1e-3  # m: a tool horizontally closer than this to the CoM has no lever at any heading
ARC_STEP = math.radians(0.25)  # rad: tangent spacing of the samples on an arc (peak within 1e-5 rel.)
_MOVING = 1e-12  # a sample whose tangent is shorter than this does not move (no friction)


def task_heading(normal_ned, posture_frd, yaw_now: float) -> float:
    """The vehicle yaw (rad, NED, in [-pi, pi]) that zeroes the normal force's yaw moment.

    ``normal_ned`` (3,) the plane normal out of the surface (any non-zero length);
    ``posture_frd`` (3,) the tool position relative to the vehicle CoM (FRD, m) that the vehicle
    keeps during the step; ``yaw_now`` (rad) the yaw the step starts with.

    With ``alpha = atan2(posture_y, posture_x)`` the arm's direction in the body and ``n_h`` the
    horizontal part of the normal, returns ``atan2(-n_y, -n_x) - alpha`` (wrapped): the tool's
    horizontal offset ``R_z(yaw) posture_frd`` then points along ``-n_h``, towards the surface,
    so the normal force lies in the arm's vertical plane through the CoM and has no moment about
    the vertical. Returns ``yaw_now`` unchanged (the same float) where no heading changes that
    moment: a level surface (tilt below :data:`LEVEL_TILT`, 3 deg: ``|n_h| < sin(3 deg) |n|``),
    or a tool less than :data:`MIN_LEVER` horizontally from the CoM. Friction is not considered:
    its direction follows the path, so no fixed heading cancels it (module docstring).
    """
    nx, ny, nz = (float(c) for c in normal_ned)
    norm = math.sqrt(nx * nx + ny * ny + nz * nz)
    if not norm > 0.0:
        raise ValueError(f"normal must be non-zero, got {[nx, ny, nz]}")
    px, py = float(posture_frd[0]), float(posture_frd[1])
    if math.hypot(nx, ny) < math.sin(LEVEL_TILT) * norm or math.hypot(px, py) < MIN_LEVER:
        return yaw_now
    return wrap_angle(math.atan2(-ny, -nx) - math.atan2(py, px))


@dataclass(frozen=True, slots=True)
class YawDemand:
    """Peak yaw moment (about NED z, on the vehicle through the arm) of an ``ee_path``'s contact.

    ``peak_nm`` (N m, >= 0) = ``|normal_nm + friction_nm|`` at the sample where it peaks:
    ``normal_nm`` the moment of the normal force ``F n``, ``friction_nm`` that of the friction
    ``mu F (-t)`` (signed, N m, positive = +yaw, clockwise seen from above). Where:
    ``segment`` (index into ``step.segments``), ``s_m`` (arc length from the path start, m),
    ``uv`` (plane coordinates, m; relative to the path start when the step has no ``start``).
    ``moving`` False: the peak is at rest (pressing before the path starts, or at a corner),
    where the moment is the normal force's alone. The inputs it was computed with: ``heading``
    (rad), ``lever_m`` (the tool's horizontal offset from the CoM, m), ``force_n`` (N),
    ``friction`` (Coulomb coefficient assumed).
    """

    peak_nm: float
    normal_nm: float
    friction_nm: float
    segment: int
    s_m: float
    uv: tuple[float, float]
    moving: bool
    heading: float
    lever_m: float
    force_n: float
    friction: float
    posture_frd: tuple | None = None


def _samples(step: EePathStep):
    """``(segment index, s along the path, (u, v), tangent_ned)`` densely along the path: the
    ends of each line (its tangent is constant) and every :data:`ARC_STEP` of turn on arcs
    (the moment depends on the tangent direction only, so these bound it).

    The same geometry as :class:`uam_fc.trajectory.PlanePath` (which times it: the speed
    ramps there change how fast the tool moves, never the direction it moves in)."""
    P = step.plane
    U, V = tuple(float(c) for c in P.u_ned), tuple(float(c) for c in P.v_ned)
    su, sv = (0.0, 0.0) if step.start_uv is None else (float(step.start_uv[0]), float(step.start_uv[1]))
    s0 = 0.0
    for i, seg in enumerate(step.segments):
        L = seg.length
        if isinstance(seg, ArcSegment):
            n = max(2, math.ceil(abs(seg.angle) / ARC_STEP) + 1)
            cu, cv = float(seg.center_uv[0]) + su, float(seg.center_uv[1]) + sv
            r, th0, sgn = seg.radius, seg.start_angle, (1.0 if seg.angle > 0.0 else -1.0)
            for k in range(n):
                x = k / (n - 1)
                phi = th0 + seg.angle * x
                tu, tv = -sgn * math.sin(phi), sgn * math.cos(phi)
                uv = (cu + r * math.cos(phi), cv + r * math.sin(phi))
                yield i, s0 + L * x, uv, tuple(U[j] * tu + V[j] * tv for j in range(3))
        else:
            (u0, v0), (u1, v1) = seg.start_uv, seg.end_uv
            tu, tv = (float(u1) - float(u0)) / L, (float(v1) - float(v0)) / L
            t_ned = tuple(U[j] * tu + V[j] * tv for j in range(3))
            yield i, s0, (float(u0) + su, float(v0) + sv), t_ned
            yield i, s0 + L, (float(u1) + su, float(v1) + sv), t_ned
        s0 += L


def contact_yaw_demand(step: EePathStep, heading: float, posture_frd, friction: float) -> YawDemand:
    """Peak yaw moment the contact of ``step`` puts on the vehicle, N m (:class:`YawDemand`).

    ``heading`` (rad) the vehicle yaw during the step; ``posture_frd`` (3,) the tool position
    relative to the vehicle CoM (FRD, m) kept during the step (the step's ``posture_frd``, or
    the posture the step starts with); ``friction`` (>= 0) the Coulomb coefficient assumed.

    Along the path (:func:`_samples`) the force on the tool is ``F n + mu F (-t)`` (``t`` the
    unit tangent in NED, friction against the motion), the lever ``r = R_z(heading)
    posture_frd`` and the moment ``r_x f_y - r_y f_x``. At rest (pressing before the path and at
    corners) there is no sliding friction: the moment there is the normal force's, counted too
    (an at-rest peak has ``moving`` False). Quasi-static: the tool's and vehicle's own inertia
    are left out (at 0.25 m/s^2 path acceleration they are ~1e-3 N m).
    """
    mu = float(friction)
    if not (math.isfinite(mu) and mu >= 0.0):
        raise ValueError(f"friction must be finite and >= 0, got {friction!r}")
    F = float(step.force)
    c, s = math.cos(heading), math.sin(heading)
    px, py = float(posture_frd[0]), float(posture_frd[1])
    rx, ry = c * px - s * py, s * px + c * py
    nx, ny = float(step.plane.normal_ned[0]), float(step.plane.normal_ned[1])
    m_normal = F * (rx * ny - ry * nx)
    start_uv = (0.0, 0.0) if step.start_uv is None else (float(step.start_uv[0]), float(step.start_uv[1]))
    best = (abs(m_normal), m_normal, 0.0, 0, 0.0, start_uv, False)
    for i, s_m, uv, (tx, ty, tz) in _samples(step):
        if tx * tx + ty * ty + tz * tz < _MOVING:
            continue
        m_fric = -mu * F * (rx * ty - ry * tx)
        total = abs(m_normal + m_fric)
        if total > best[0]:
            best = (total, m_normal, m_fric, i, s_m, uv, True)
    peak, mn, mf, i, s_m, uv, moving = best
    return YawDemand(
        peak_nm=peak,
        normal_nm=mn,
        friction_nm=mf,
        segment=i,
        s_m=s_m,
        uv=uv,
        moving=moving,
        heading=float(heading),
        lever_m=math.hypot(px, py),
        force_n=F,
        friction=mu,
        posture_frd=(px, py, float(posture_frd[2])),
    )


def yaw_fit(step: EePathStep, demand: YawDemand, authority_nm: float) -> tuple[float, float | None]:
    """What would fit a ``demand`` (of ``step``, :func:`contact_yaw_demand`) into
    ``authority_nm``: ``(force_max_n, friction_max)``, the largest normal force at the assumed
    friction (every moment is proportional to the force) and the largest friction at the
    step's force (None when the normal force's moment alone exceeds the authority: no friction
    fits). The friction's limit is found by bisection (to 1e-4): the peak over the samples of
    ``|M_normal + mu M_t|`` is convex in ``mu``, so the friction that fits is an interval from 0."""
    F = demand.force_n
    force_max = F * authority_nm / demand.peak_nm if demand.peak_nm > 0.0 else math.inf
    posture = demand.posture_frd
    if demand.peak_nm <= authority_nm:
        return force_max, demand.friction
    if posture is None or contact_yaw_demand(step, demand.heading, posture, 0.0).peak_nm > authority_nm:
        return force_max, None
    lo, hi = 0.0, demand.friction
    while hi - lo > 1e-4:
        mid = 0.5 * (lo + hi)
        if contact_yaw_demand(step, demand.heading, posture, mid).peak_nm > authority_nm:
            hi = mid
        else:
            lo = mid
    return force_max, lo


def worst_heading(step: EePathStep, posture_frd, friction: float) -> float:
    """The heading (rad) at which :func:`contact_yaw_demand` of ``step`` is largest.

    For checking a step whose heading is not known at load (a level surface keeps the yaw the
    vehicle arrives with). The moment of a horizontal force ``f_h`` at the lever ``r_h`` is at
    most ``|r_h| |f_h|``, reached with the lever perpendicular to it, so the worst heading puts
    the lever at +90 deg from the largest horizontal force along the path.
    """
    mu, F = float(friction), float(step.force)
    nx, ny = float(step.plane.normal_ned[0]), float(step.plane.normal_ned[1])
    best_f2, fx_b, fy_b = (F * nx) ** 2 + (F * ny) ** 2, F * nx, F * ny  # at rest
    for _, _, _, (tx, ty, tz) in _samples(step):
        if tx * tx + ty * ty + tz * tz < _MOVING:
            continue
        fx, fy = F * nx - mu * F * tx, F * ny - mu * F * ty
        if fx * fx + fy * fy > best_f2:
            best_f2, fx_b, fy_b = fx * fx + fy * fy, fx, fy
    alpha = math.atan2(float(posture_frd[1]), float(posture_frd[0]))
    # lever direction beta - 90 deg gives r_x f_y - r_y f_x = +|r||f|
    return wrap_angle(math.atan2(fy_b, fx_b) - 0.5 * math.pi - alpha)


def yaw_authority_nm(vehicle: VehicleParams) -> float:
    """Largest yaw torque (N m, >= 0) the mixer gives at hover, the smaller of the two signs.

    Hover: collective thrust = total mass (vehicle + arm) x g, zero roll and pitch torque. The
    value is what :meth:`uam_fc.model.mixer.Mixer.mix_floats` achieves for a yaw request beyond
    any rotor's reach (it gives up yaw first, so this is the yaw left once thrust is met). For
    four rotors with drag ``k_m f``: ``4 k_m min(f_hover - f_min, f_max - f_hover)``.
    """
    mixer = Mixer(vehicle)
    thrust = vehicle.total_mass * vehicle.gravity
    # A request that saturates every rotor whatever its lever: n rotors at full thrust, x 10.
    request = 10.0 * mixer.n * mixer.k_m * max(mixer.f_max, 1e-9)
    out = []
    for sign in (1.0, -1.0):
        _, achieved, yaw_limited, _, _, _ = mixer.mix_floats(thrust, 0.0, 0.0, sign * request)
        if not yaw_limited:  # pragma: no cover - no rotor model reaches 10x its full drag torque
            raise ValueError(f"mixer gave the whole yaw request {sign * request} N m: no yaw limit found")
        out.append(abs(float(achieved[3])))
    return min(out)
