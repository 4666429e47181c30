"""The ways a run fails, judged on the plant's truth (see :mod:`uam_sitl.metrics`).

:func:`run_failures` lists the first occurrence of each kind (``contact_aborted``: every
one) as ``{kind, t_s, detail}``; the metrics add the sequencer's failures and
``log_incomplete``. Forces and clearances come from the physics-rate extremes of each row's
interval (:mod:`uam_sitl.extremes`), so a peak between two rows is not missed; a log without
those columns (an older plant, a test) falls back to the rows' own values.
"""

from __future__ import annotations

import numpy as np

from uam_fc.mission import EePathStep

from . import metrics as M
from .extremes import GEOMS

__all__ = ["run_failures", "tracking_limits"]


def tracking_limits(mission) -> tuple[float, float]:
    """``(position m, ee m)``: the mission's ``tracking_error_limit`` or the defaults."""
    lim = getattr(mission, "tracking_error_limit", None)
    if lim is None:
        return M.TRACKING_POSITION_M, M.TRACKING_EE_M
    return float(lim.position_m), float(lim.ee_m)


def _geom(code) -> str:
    c = int(code) if np.isfinite(code) else -1
    return GEOMS[c] if 0 <= c < len(GEOMS) else "a geom"


def run_failures(m, world) -> list[dict]:
    """Failures of the sample sets ``m`` (:class:`uam_sitl.metric_samples._Samples`) in ``world``."""
    t, out, log = m.t, [], m.log

    def first(kind: str, mask: np.ndarray, detail, at=None) -> None:
        k = np.nonzero(mask)[0]
        if k.size:
            k0 = int(k[0])
            out.append({"kind": kind, "t_s": float(t[k0] if at is None else at[k0]), "detail": detail(k0)})

    mr = m.mission_rows
    first(
        "diverged", mr & (m.pos_err > M.DIVERGED_M), lambda k: f"|p - p_ref| = {m.pos_err[k]:.3f} m > {M.DIVERGED_M} m"
    )
    pos_lim, ee_lim = tracking_limits(m.mission)
    outside = m.ee_ok & ~m.pressing
    first(
        "tracking_error",
        (m.flying & (m.pos_err > pos_lim)) | (outside & (m.ee_err > ee_lim)),
        lambda k: (
            (
                f"|p - p_ref| = {m.pos_err[k]:.3f} m (limit {pos_lim} m)"
                if m.pos_err[k] > pos_lim and m.flying[k]
                else f"EE error {m.ee_err[k]:.3f} m outside pressing (limit {ee_lim} m)"
            )
            + f" in {m.step_label(k)}"
        ),
    )
    limit = _force_limits(m)
    first(
        "force_limit",
        mr & (m.force_peak > limit),
        lambda k: f"normal force {m.force_peak[k]:.2f} N > limit {limit[k]:.2f} N in {m.step_label(k)}",
        at=m.force_peak_t,
    )
    first(
        "ee_error_limit",
        m.pressing & m.ee_ok & (m.ee_err > M.EE_ERROR_LIMIT_M),
        lambda k: f"EE error {m.ee_err[k]:.3f} m > {M.EE_ERROR_LIMIT_M} m while pressing in {m.step_label(k)}",
    )
    far = m.tool_cmd & (m.tool_err > M.ARM_UNREACHABLE_M) & mr
    k = _first_long_run(t, far, M.ARM_UNREACHABLE_S)
    if k is not None:
        out.append(
            {
                "kind": "arm_unreachable",
                "t_s": float(t[k]),
                "detail": f"the true tool more than {M.ARM_UNREACHABLE_M} m from its commanded target for more "
                f"than {M.ARM_UNREACHABLE_S} s ({m.tool_err[k]:.3f} m) in {m.step_label(k)}",
            }
        )
    if world.ground is not None:
        z0 = world.ground.z_ned
        rows = m.strike_rows()
        if "ground_clearance_m" in log:
            c = np.asarray(log["ground_clearance_m"], dtype=float)
            geom = np.asarray(log["ground_clearance_geom"], dtype=float)
            first(
                "ground_strike",
                rows & (c <= 0.0),
                lambda k: f"{_geom(geom[k])} {-c[k] * 1e3:.1f} mm into the ground (z {z0} m NED) in {m.step_label(k)}",
            )
        else:
            z_com, z_tool = log["p_ned"][:, 2], log["ee_ned"][:, 2]
            first(
                "ground_strike",
                rows & ((z_com >= z0) | (z_tool >= z0)),
                lambda k: (
                    f"CoM z {z_com[k]:.3f} m, tool z {z_tool[k]:.3f} m, ground z {z0} m (NED) in {m.step_label(k)}"
                ),
            )
    if "surface_clearance_m" in log and world.contact_planes:
        c = np.asarray(log["surface_clearance_m"], dtype=float)
        geom = np.asarray(log["surface_clearance_geom"], dtype=float)
        first(
            "surface_strike",
            mr & (c <= 0.0),
            lambda k: f"{_geom(geom[k])} {-c[k] * 1e3:.1f} mm into a contact surface in {m.step_label(k)}",
        )
    bad = np.zeros(t.size, dtype=bool)
    names = []
    for c in M._TRUTH_COLUMNS:
        if c in log:
            a = np.asarray(log[c], dtype=float).reshape(t.size, -1)
            nf = ~np.all(np.isfinite(a), axis=1)
            if nf.any():
                names.append(c)
                bad |= nf
    if "non_finite_step" in log:
        step_bad = np.asarray(log["non_finite_step"], dtype=bool)
        if step_bad.any():
            names.append("state or force on a physics step")
            bad |= step_bad
    first("non_finite", bad, lambda k: "non-finite " + ", ".join(names))
    if "nav_lost" in log:
        age = np.asarray(log["odometry_age_s"], dtype=float)
        first(
            "nav_lost",
            mr & np.asarray(log["nav_lost"], dtype=bool),
            lambda k: f"no odometry for {age[k]:.3f} s in flight (dead reckoning over) in {m.step_label(k)}",
        )
    aborted = set()
    trips = m.trips()
    if trips is not None and trips.size:
        reasons = M.guard_reasons()
        codes = np.asarray(log[M.GUARD_REASON], dtype=float)
        for k in trips.tolist():
            c = int(codes[k])
            reason = reasons[c] if 0 < c < len(reasons) else f"code {c}"
            aborted.add(int(m.step[k]))
            out.append(
                {
                    "kind": "contact_aborted",
                    "t_s": float(t[k]),
                    "reason": reason,
                    "detail": f"guard tripped ({reason}{_friction_figures(log, k, reason)}) at t = {t[k]:.2f} s in "
                    f"{m.step_label(k)}",
                }
            )
    for i, k in m.untouched_steps:
        if i not in aborted:
            out.append(
                {
                    "kind": "contact_not_found",
                    "t_s": float(t[k]),
                    "step": i,
                    "source": "truth",
                    "detail": f"the tool never touched a surface in steps[{i}] (ee_path): no true normal force "
                    f"above {M.CONTACT_FORCE_MIN_N} N",
                }
            )
    return out


def _friction_figures(log, k: int, reason: str) -> str:
    """For a trip on the measured friction: the friction and the yaw moment it predicted at the
    mission's force at row ``k`` (the controller's ``friction_mu``, ``friction_yaw_nm``)."""
    if reason != "friction_exceeds_yaw_authority" or "friction_mu" not in log or "friction_yaw_nm" not in log:
        return ""
    mu, nm = float(log["friction_mu"][k]), float(log["friction_yaw_nm"][k])
    return f": measured friction {mu:.2f}, {nm:.3f} N m of yaw at the mission's force"


def _force_limits(m) -> np.ndarray:
    steps = m.mission.steps
    per_step = np.array(
        [
            max(M.FORCE_LIMIT_FACTOR * s.force, s.force + M.FORCE_LIMIT_MARGIN_N)
            if isinstance(s, EePathStep)
            else M.FORCE_LIMIT_FREE_N
            for s in steps
        ]
        + [M.FORCE_LIMIT_FREE_N]
    )  # the last entry: rows outside the mission (index -1)
    return per_step[np.where(m.step >= 0, np.minimum(m.step, len(steps) - 1), len(steps))]


def _first_long_run(t: np.ndarray, flag: np.ndarray, min_s: float) -> int | None:
    """Index of the first sample at which ``flag`` has been true without a break for longer
    than ``min_s`` (measured from the first sample of the run), or None."""
    if not flag.any():
        return None
    idx = np.nonzero(flag)[0]
    breaks = np.nonzero(np.diff(idx) > 1)[0] + 1
    starts = np.concatenate(([0], breaks))
    lengths = np.diff(np.concatenate((starts, [idx.size])))
    run_start = np.repeat(idx[starts], lengths)
    long = np.nonzero(t[idx] - t[run_start] > min_s)[0]
    return int(idx[long[0]]) if long.size else None
