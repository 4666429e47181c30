"""The sample sets of one merged log and the metrics over them (their definitions:
:mod:`uam_sitl.metrics`): :class:`_Samples` computes the sets once (mission, flying, EE, in
contact, pressing, the contact and impact windows, the holds and settlings) and gives each
group of metrics from them; :mod:`uam_sitl.failures` judges the failures on the same sets.
"""

from __future__ import annotations

import math

import numpy as np

from uam_fc.geometry import quat_rotate_inv
from uam_fc.mission import EePathStep, MissionPlan

from .metric_definitions import (
    _IMPACT_PHASES,
    CONTACT_FORCE_MIN_N,
    GUARD_MAX_FORCE,
    GUARD_REASON,
    HOLD_MIN_S,
    HOLD_STILL_M,
    TORQUE_ESTIMATE,
    TORQUE_STEP_DELAY_S,
    TORQUE_TRUTH,
    YAW_GIVEN_UP,
    YAW_HEADROOM,
    YAW_LIMITED,
)
from .world import World


def _rms(x: np.ndarray) -> float | None:
    return None if x.size == 0 else float(np.sqrt(np.mean(x * x)))


def _max(x: np.ndarray) -> float | None:
    return None if x.size == 0 else float(np.max(x))


def _min(x: np.ndarray) -> float | None:
    return None if x.size == 0 else float(np.min(x))


def _column(log: dict, name: str, fallback: np.ndarray) -> np.ndarray:
    return np.asarray(log[name], dtype=float) if name in log else fallback


class _Samples:
    """The sample sets of one log (:mod:`uam_sitl.metrics`), computed once."""

    def __init__(self, log: dict, mission: MissionPlan):
        self.log, self.mission = log, mission
        t = self.t = np.asarray(log["t"], dtype=float)
        n = t.size
        steps = mission.steps
        self.step = np.asarray(log["step_index"], dtype=int)
        self.mission_rows = self.step >= 0
        self.phase = np.asarray(log["phase"]).astype(str)
        self.airborne = np.asarray(log["airborne"], dtype=bool) & self.mission_rows
        step_kind = np.asarray(log["step_kind"])
        self.step_kind = step_kind
        self.flying = self.airborne & (step_kind == 0)
        self.pos_err = np.linalg.norm(log["p_ned"] - log["p_ref_ned"], axis=1)
        self.force = np.asarray(log["contact_force_n"], dtype=float)
        # the physics-rate extremes of each row's interval (the row's own value without them)
        self.force_peak = _column(log, "force_peak_n", self.force)
        self.force_peak_t = _column(log, "force_peak_t", t)
        self.force_peak_t = np.where(np.isfinite(self.force_peak_t), self.force_peak_t, t)
        steps_n = _column(log, "physics_steps", np.zeros(n))
        fsum = _column(log, "force_sum_n", self.force)
        self.force_mean = np.where(steps_n > 0, fsum / np.maximum(steps_n, 1.0), self.force)
        self.force_cmd = np.asarray(log["contact_force_cmd_n"], dtype=float)
        self.touching = self.force > CONTACT_FORCE_MIN_N
        self.touched = self.force_peak > CONTACT_FORCE_MIN_N
        self.pressing = np.asarray(log["pressing"], dtype=bool) & self.mission_rows
        # EE error: 3-D, the normal part removed only where pressing and in contact.
        ee_ref = np.asarray(log["ee_ref_ned"], dtype=float)
        tracking = np.asarray(log["ee_tracking"], dtype=bool)
        self.ee_ok = tracking & np.all(np.isfinite(ee_ref), axis=1) & self.mission_rows
        e = log["ee_ned"] - ee_ref
        nrm = np.asarray(log["contact_normal_ned"], dtype=float)
        e_n = np.sum(e * nrm, axis=1)
        self.normal_removed = self.pressing & self.touching & self.ee_ok
        e = np.where(self.normal_removed[:, None], e - e_n[:, None] * nrm, e)
        self.ee_err = np.linalg.norm(e, axis=1)
        self.e_n = e_n
        self.tool_err, self.tool_cmd = self._tool_target_error()
        # Contact window and impact window, per ee_path step (touchdown of each).
        self.window = np.zeros(n, dtype=bool)
        self.impact = np.zeros(n, dtype=bool)
        self.impact_by_step: list[tuple[int, np.ndarray]] = []
        self.untouched_steps: list[tuple[int, int]] = []  # (step, first row) of ee_path steps that never touch
        for i, s in enumerate(steps):
            if not isinstance(s, EePathStep):
                continue
            rows = self.step == i
            if not rows.any():
                continue
            first = np.nonzero(rows & self.touched)[0]
            if first.size == 0:
                self.untouched_steps.append((i, int(np.nonzero(rows)[0][0])))
                first = np.nonzero(rows & self.pressing)[0]
            if first.size == 0:
                continue
            after = rows & (t >= t[first[0]])
            self.window |= after & self.pressing
            impact = after & np.isin(self.phase, _IMPACT_PHASES)
            self.impact |= impact
            self.impact_by_step.append((i, impact))
        self.has_window = bool(self.window.any())
        ref = np.asarray(log["p_ref_ned"], dtype=float)
        self.still_age = _stationary_age(t, ref)
        self.settle_rows, self.hold_rows = _settle_and_hold(self.still_age, self.airborne & (step_kind == 0))

    def _tool_target_error(self) -> tuple[np.ndarray, np.ndarray]:
        """``(error m, commanded)`` of the plant's true tool against the commanded tool target
        on every row: the world-fixed reference (the EE error above) or the body-fixed one
        (``arm_ref_frd``, against the true tool in the true body frame from the airframe point
        the controller steers)."""
        log = self.log
        err = np.where(self.ee_ok, self.ee_err, np.nan)
        if "arm_ref_frd" in log:
            a = np.asarray(log["arm_ref_frd"], dtype=float)
            ok = np.all(np.isfinite(a), axis=1) & self.mission_rows & ~self.ee_ok
            if ok.any():
                q = np.asarray(log["q_wxyz"], dtype=float)[ok]
                d = np.asarray(log["ee_ned"], dtype=float)[ok] - np.asarray(log["p_ned"], dtype=float)[ok]
                tool_frd = np.array([quat_rotate_inv(qk, dk) for qk, dk in zip(q, d)]).reshape(-1, 3)
                err[ok] = np.linalg.norm(tool_frd - a[ok], axis=1)
        cmd = np.isfinite(err)
        return np.where(cmd, err, 0.0), cmd

    # -- metrics -------------------------------------------------------------------------
    def position(self) -> dict:
        return {"pos_rms_error_m": _rms(self.pos_err[self.flying]), "pos_max_error_m": _max(self.pos_err[self.flying])}

    def end_effector(self) -> dict:
        ok = self.ee_ok
        return {
            "ee_rms_error_m": _rms(self.ee_err[ok]),
            "ee_max_error_m": _max(self.ee_err[ok]),
            "ee_normal_offset_max_m": _max(np.abs(self.e_n[self.normal_removed])),
        }

    def holds(self, world: World) -> dict:
        starts = [d.t_start for d in world.disturbances]
        dist = None
        if starts:
            dist = _max(self.pos_err[self.mission_rows & (self.t >= min(starts))])
        return {
            "hold_max_deviation_m": _max(self.pos_err[self.hold_rows]),
            "settle_max_deviation_m": _max(self.pos_err[self.settle_rows]),
            "disturbance_max_deviation_m": dist,
        }

    def contact(self) -> dict:
        w = self.window
        peak = self.force_peak
        if not self.has_window:
            return {
                "contact_force_rms_error_n": None,
                "contact_impact_peak_n": None,
                "contact_force_max_n": _max(peak[self.mission_rows]),
                "contact_loss_fraction": None,
                "contact_impact_ratio": None,
            }
        lossy = w & (self.phase != "release")
        ratios = [
            float(np.max(peak[rows])) / self.mission.steps[i].force
            for i, rows in self.impact_by_step
            if rows.any() and self.mission.steps[i].force > 0.0
        ]
        return {
            "contact_force_rms_error_n": _rms(self.force_mean[w] - self.force_cmd[w]),
            "contact_impact_peak_n": _max(peak[self.impact]),
            "contact_force_max_n": _max(peak[self.mission_rows]),
            "contact_loss_fraction": float(np.mean(~self.touching[lossy])) if lossy.any() else None,
            "contact_impact_ratio": max(ratios) if ratios else None,
        }

    def truth_checks(self, world: World) -> dict:
        """Clearances (over the rows the strikes are judged on) and the tool's worst error
        against its commanded target."""

        def least(column: str, present: bool, rows: np.ndarray) -> float | None:
            if not present or column not in self.log:
                return None
            return _min(np.asarray(self.log[column], dtype=float)[rows])

        planes = bool(world.contact_planes)
        return {
            "ground_clearance_min_m": least("ground_clearance_m", world.ground is not None, self.strike_rows()),
            "surface_clearance_min_m": least("surface_clearance_m", planes, self.mission_rows),
            "forearm_clearance_min_m": least("forearm_clearance_m", planes, self.mission_rows),
            "tool_target_error_max_m": _max(self.tool_err[self.tool_cmd]),
        }

    def strike_rows(self) -> np.ndarray:
        """Mission rows after take-off (from the start for ``mission.start: air``), outside
        takeoff and land steps: where touching the ground is a strike."""
        took_off = np.maximum.accumulate(self.step_kind == 1) | (self.mission.start == "air")
        return self.mission_rows & took_off & (self.step_kind == 0)

    def sensing(self) -> dict:
        log, air = self.log, self.airborne
        nav = None
        if "nav_p_ned" in log and air.any():
            nav = np.linalg.norm(np.asarray(log["nav_p_ned"], dtype=float)[air] - np.asarray(log["p_ned"])[air], axis=1)
        meas = None
        if "contact_force_meas_n" in log and self.has_window:
            meas = _rms(np.asarray(log["contact_force_meas_n"], dtype=float)[self.window] - self.force[self.window])
        return {
            "nav_pos_rms_error_m": None if nav is None else _rms(nav),
            "nav_pos_max_error_m": None if nav is None else _max(nav),
            "contact_force_meas_rms_error_n": meas,
        }

    def torque(self, world: World) -> dict:
        err = np.linalg.norm(
            np.asarray(self.log[TORQUE_ESTIMATE], dtype=float) - np.asarray(self.log[TORQUE_TRUTH], dtype=float), axis=1
        )
        starts = [d.t_start for d in world.disturbances]
        step = None
        if starts:
            k = int(np.searchsorted(self.t, min(starts) + TORQUE_STEP_DELAY_S))
            step = float(err[k]) if k < self.t.size else None
        return {"torque_estimate_rmse_nm": _rms(err[self.airborne]), "torque_step_error_0p5s_nm": step}

    def trips(self) -> np.ndarray | None:
        """Row indices of the guard's trips (``guard_reason`` 0 -> non-zero; a non-finite
        code counts as 0), or None without the column."""
        if GUARD_REASON not in self.log:
            return None
        code = np.asarray(self.log[GUARD_REASON], dtype=float)
        code = np.where(np.isfinite(code), code, 0.0)
        on = code != 0.0
        return np.nonzero(on & ~np.concatenate(([False], on[:-1])))[0]

    def guard(self) -> dict:
        trips = self.trips()
        over = None
        if GUARD_MAX_FORCE in self.log:
            limit = np.asarray(self.log[GUARD_MAX_FORCE], dtype=float)
            rows = self.mission_rows & np.isfinite(limit)
            over = _max(self.force_peak[rows] - limit[rows])
        return {"contact_guard_trips": None if trips is None else int(trips.size), "contact_force_over_guard_n": over}

    def yaw(self) -> dict:
        log, air = self.log, self.airborne
        headroom = limited = given_up = None
        if YAW_HEADROOM in log:
            h = np.asarray(log[YAW_HEADROOM], dtype=float)[air]
            h = h[np.isfinite(h)]
            headroom = float(np.min(h)) if h.size else None
        if YAW_LIMITED in log and air.any():
            limited = float(np.mean(np.asarray(log[YAW_LIMITED], dtype=bool)[air]))
        if YAW_GIVEN_UP in log:
            given_up = bool(np.any(np.asarray(log[YAW_GIVEN_UP], dtype=bool)[self.mission_rows]))
        out = {"yaw_headroom_min": headroom, "yaw_limited_fraction": limited, "yaw_given_up": given_up}
        out.update(self.friction())
        return out

    def friction(self) -> dict:
        """The controller's friction estimate: its last finite value on a mission row, and the
        least force scale it commanded (null without the columns or a sliding sample)."""
        log, mr = self.log, self.mission_rows
        est = scale = None
        if "friction_mu" in log:
            mu = np.asarray(log["friction_mu"], dtype=float)[mr]
            mu = mu[np.isfinite(mu)]
            est = float(mu[-1]) if mu.size else None
        if "friction_force_scale" in log and mr.any():
            scale = _min(np.asarray(log["friction_force_scale"], dtype=float)[mr])
        return {"friction_estimate": est, "friction_force_scale_min": scale}

    def phases(self) -> dict:
        out = {}
        names = self.phase[self.mission_rows]
        _, first = np.unique(names, return_index=True)
        for name in names[np.sort(first)]:
            p = self.mission_rows & (self.phase == name)
            w = self.window & p
            out[str(name)] = {
                "samples": int(p.sum()),
                "ee_rms_error_m": _rms(self.ee_err[self.ee_ok & p]),
                "ee_max_error_m": _max(self.ee_err[self.ee_ok & p]),
                "pos_max_error_m": _max(self.pos_err[self.flying & p]),
                "contact_force_rms_error_n": _rms(self.force_mean[w] - self.force_cmd[w]),
                "contact_force_max_n": _max(self.force_peak[p]),
                "settle_max_deviation_m": _max(self.pos_err[self.settle_rows & p]),
                "hold_max_deviation_m": _max(self.pos_err[self.hold_rows & p]),
            }
        return out

    def step_label(self, k: int) -> str:
        i = int(self.step[k])
        if 0 <= i < len(self.mission.steps):
            return f"steps[{i}] ({self.mission.steps[i].type}, phase {self.phase[k]})"
        return f"phase {self.phase[k]}"


def _stationary_age(t: np.ndarray, p_ref: np.ndarray) -> np.ndarray:
    """Per sample, how long (s) ``p_ref`` has stayed within :data:`HOLD_STILL_M` of its value
    at the start of the current stretch (0 where it moved; NaN where not finite). A plain
    loop: metrics run once per run, on a few thousand rows."""
    n = t.size
    out = np.full(n, np.nan)
    if n == 0:
        return out
    rows = p_ref.tolist()
    times = t.tolist()
    a0, a1, a2 = rows[0]
    t0 = times[0]
    lim2 = HOLD_STILL_M * HOLD_STILL_M
    for k in range(n):
        x0, x1, x2 = rows[k]
        d0, d1, d2 = x0 - a0, x1 - a1, x2 - a2
        if not d0 * d0 + d1 * d1 + d2 * d2 < lim2:  # moved (or not finite): a new stretch starts here
            a0, a1, a2, t0 = x0, x1, x2, times[k]
        if math.isfinite(x0 + x1 + x2):
            out[k] = times[k] - t0
    return out


def _settle_and_hold(age: np.ndarray, eligible: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(settle, hold)`` rows among ``eligible``: a stationary stretch that lasts at least
    :data:`HOLD_MIN_S` is scored for its first :data:`HOLD_MIN_S` as the settling (from the
    hold's start, the goto's arrival) and from then on as the hold."""
    ok = np.isfinite(age)
    a = np.where(ok, age, 0.0)
    hold = ok & (a >= HOLD_MIN_S - 1e-9)  # 1 ns: sample times are sums of float periods
    # a stretch's rows: from its start (age 0) to its last row; it qualifies if any row holds
    starts = np.concatenate(([True], a[1:] <= a[:-1])) | ~ok
    sid = np.cumsum(starts)
    qualifies = np.zeros(int(sid[-1]) + 1 if sid.size else 1, dtype=bool)
    np.logical_or.at(qualifies, sid[hold], True)
    settle = ok & ~hold & qualifies[sid]
    return settle & eligible, hold & eligible
