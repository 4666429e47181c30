"""Time-series logging of the onboard side: references, estimates, commands.

One row per logged controller tick (SI, frames in names). Each row carries ``t`` (the
controller's clock) and ``t_plant``: the plant time of the newest sample the controller
computed that tick from (equal to ``t`` in process and in lockstep; in real time the stamp
of the newest vehicle sample received). The plant logs its truth on its own time grid
(``uam_sitl.plant_log``); :func:`merge_logs` joins each controller row to the plant row at
its ``t_plant``, so every transport, real time included, gives the same columns and the
same metrics.

Columns are floats, bools, ints, 3-tuples and one string column, ``phase`` (the sequencer
phase, stored as a numpy unicode array: ``np.load`` reads it without pickle).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .geometry import quat_to_rotmat

__all__ = ["ColumnLog", "fc_log_row", "merge_logs", "PRESSING_PHASES"]

# Sequencer phases in which the tool is meant to touch the surface: from contact detection
# (the stop of ``contact``) to the end of the force ramp-down (``release``).
PRESSING_PHASES = ("contact", "press", "dwell", "path", "release")
_NAN3 = (float("nan"),) * 3
_DOWN_UP = (0.0, 0.0, -1.0)
_ZERO3 = (0.0, 0.0, 0.0)
_STEP_KIND = {"takeoff": 1, "land": 2}


class ColumnLog:
    """Column store appended once per row; ``arrays()`` gives one numpy array per column."""

    def __init__(self) -> None:
        self.cols: dict[str, list] = {}

    def add(self, row: dict) -> None:
        cols = self.cols
        for k, v in row.items():
            col = cols.get(k)
            if col is None:
                cols[k] = col = []
            col.append(v)

    def __len__(self) -> int:
        return len(next(iter(self.cols.values()))) if self.cols else 0

    def arrays(self) -> dict[str, np.ndarray]:
        """One array per column; a column of strings becomes a numpy unicode array (``<U..``),
        which ``np.savez``/``np.load`` store without pickle."""
        return {k: np.asarray(v) for k, v in self.cols.items()}

    def save(self, path: str | Path) -> None:
        np.savez_compressed(path, **self.arrays())


def fc_log_row(fc, fb, ref, t_s: float, motors, t_plant_s: float | None = None) -> dict:
    """The controller's view at ``t_s``: ``fc`` a FlightController, ``fb`` the
    :class:`~uam_fc.controller_io.ControllerFeedback` of the tick, ``ref`` the mission
    Reference it tracked, ``motors`` the commands it sent; ``t_plant_s`` the plant time of
    the newest sample it computed from (default ``t_s``: in process and in lockstep the two
    clocks are one).

    ``tau_est_total_frd`` (N m, FRD, about the vehicle CoM) is the controller's whole
    estimate of the non-rotor torque on the vehicle: the Kalman-filter torque ``tau_hat_frd``
    (zero when the filter is off or on the ground) plus the RNEA feedforward ``tau_ff_frd``
    (zero when ``arm_feedforward`` is off; it contains the wrist-force term when
    ``contact_feedforward`` is on). ``tau_est_frd`` is the part beyond the arm model (the
    filter plus that wrist-force term), as before.

    The contact, guard and mixer columns come from the feedback; the estimator states from
    the controller's read-only attributes (``tau_hat_frd``, ``d_hat_ned``, ``nav``, ...)
    rather than ``fc.status()``, a 23-field object and a dozen arrays per row (~3x the cost
    of the row). Vectors go in as tuples of floats, which ``ColumnLog.arrays`` stacks into
    the same float arrays.
    """
    feats = fc.params.features
    nav_q = fc.nav.q_wxyz
    tau_est = tau_hat = tuple(fc.tau_hat_frd)
    d_hat = fc.d_hat_ned
    f_est = d_hat
    if feats.arm_feedforward and feats.contact_feedforward and fc.arm_state is not None:
        # What the controller believes the environment does beyond its arm model: the KF and
        # I&I estimates plus the wrist-force part of the feedforward.
        rx, ry, rz = fc.arm_model.forward_kinematics_tuple(fc.arm_state.q)
        f = np.asarray(fc.f_tip_frd_filt, dtype=float)
        fx, fy, fz = f.tolist()
        tau_est = (tau_hat[0] + (ry * fz - rz * fy), tau_hat[1] + (rz * fx - rx * fz), tau_hat[2] + (rx * fy - ry * fx))
        f_est = np.asarray(d_hat, dtype=float) + quat_to_rotmat(nav_q) @ f  # numpy's sums, as before
    contact = ref.contact
    q_sp = fc.q_sp
    tau_ff = fc.tau_ff_frd
    phase = ref.phase
    return {
        "t": t_s,
        "t_plant": t_s if t_plant_s is None else t_plant_s,
        "step_index": ref.step_index,
        "step_kind": _STEP_KIND.get(ref.step_type, 0),
        "phase": phase,
        "airborne": fb.airborne,
        "q_sp": _ZERO3 if q_sp is None else _floats3(q_sp),
        "p_ref_ned": _floats3(fc.p_ref_ned),
        "ee_ref_ned": np.asarray(ref.ee.p_ned, dtype=float) if ref.ee is not None else _NAN3,
        "ee_est_ned": _floats3(fb.ee_est_ned),
        "ee_tracking": bool(ref.ee_tracking),
        # the body-fixed tool target (FRD from the vehicle CoM) when the arm has one, else NaN
        "arm_ref_frd": _floats3(ref.arm_frd.p_frd) if ref.arm_frd is not None else _NAN3,
        "contact_step": ref.step_type == "ee_path",
        "contact_normal_ned": np.asarray(contact.normal_ned, dtype=float) if contact is not None else _DOWN_UP,
        "pressing": phase in PRESSING_PHASES and contact is not None,
        "contact_force_cmd_n": float(contact.force_n) if contact is not None else 0.0,
        "contact_force_meas_n": fb.contact_force_n,
        "tau_est_frd": tau_est,
        "tau_hat_frd": tau_hat,
        "tau_ff_frd": _floats3(tau_ff),
        "tau_est_total_frd": (
            float(tau_hat[0] + tau_ff[0]),
            float(tau_hat[1] + tau_ff[1]),
            float(tau_hat[2] + tau_ff[2]),
        ),
        "f_est_ned": _floats3(f_est),
        "d_hat_ned": _floats3(d_hat),
        "f_ff_ned": _floats3(fc.f_ff_ned),
        "thrust_n": fc.thrust_n,
        "motors": np.asarray(motors, dtype=float),
        "mixer_saturated": fb.mixer_saturated,
        "yaw_headroom": fb.yaw_headroom,
        "yaw_limited": fb.yaw_limited,
        "yaw_given_up": fb.yaw_given_up,
        "guard_reason": fb.guard_reason,  # 0 when disarmed
        "guard_max_force_n": fb.guard_limit_n,
        "path_rate": fb.path_rate if phase == "path" else 1.0,
        "contact_gain_scale": fb.chatter_scale,
        # the friction measured while sliding (NaN before), its predicted yaw moment, the force scale
        "friction_mu": fb.friction_mu,
        "friction_yaw_nm": fb.friction_yaw_nm,
        "friction_force_scale": fb.friction_force_scale,
        "ik_limited": fb.ik_limited,
        "nav_p_ned": _floats3(fc.nav.p_ned),
        # on the samples' clock (the controller's is another one in real time); inf before odometry
        "odometry_age_s": fc.nav.odometry_age_s(fc.nav.t_s),
        "nav_lost": fb.airborne and fc.nav.lost(fc.nav.t_s),  # in flight, past the dead-reckoning horizon
    }


def _floats3(v) -> tuple:
    """A 3-vector (array, list or tuple) as a tuple of Python floats: a snapshot for the
    log, which later changes of the controller's attributes cannot touch."""
    if type(v) is np.ndarray:
        a, b, c = v.tolist()
        return (float(a), float(b), float(c))
    a, b, c = v
    return (float(a), float(b), float(c))


def merge_logs(
    fc_log: dict[str, np.ndarray],
    plant_log: dict[str, np.ndarray],
    plant_period_s: float | None = None,
    *,
    extremes: dict[str, str] | None = None,
    per_plant_row: bool = False,
    report: dict | None = None,
) -> dict[str, np.ndarray]:
    """Join each controller row to the plant's truth at the same plant time.

    Each row of ``fc_log`` is joined to the plant row nearest its ``t_plant`` (its ``t``
    when the log has no ``t_plant`` column), if that row lies within half the plant log
    period ``plant_period_s`` (default: the median spacing of ``plant_log["t"]``); rows
    without such a plant row are dropped and counted. The result has every plant column, so
    ``t`` is the plant row's time (the truth's clock, on which disturbances and the world are
    scheduled), every other controller column, and ``t_fc``: the controller's own ``t``. In
    lockstep ``t == t_fc == t_plant``; in real time several controller rows may join one
    plant row (the controller saw no newer sample), and each counts as a sample.

    ``extremes``: plant columns that hold an extreme over the physics steps since the plant's
    previous row, with how they combine (``"max"``, ``"min"``, ``"sum"``, ``"any"``, or
    ``"argmax:COL"`` / ``"argmin:COL"``: the value on the row where ``COL`` is extreme). A
    joined row carries them combined over every plant row since the previous joined one, so a
    peak on a plant row that no controller row joined is not lost.

    ``per_plant_row``: one row per plant row instead (a plant logged faster than the
    controller), each with the controller columns of the last controller row at or before it.

    ``report`` (a dict, filled in): ``fc_rows``, ``plant_rows``, ``dropped_fc_rows`` (no plant
    row near their time), ``unjoined_plant_rows`` (no controller row joined them; their
    extremes are folded into the next joined row), ``repeated_plant_rows`` (joined rows whose
    plant row the previous joined row had already).
    """
    tb = np.asarray(plant_log["t"], dtype=float)
    ta = np.asarray(fc_log["t_plant"] if "t_plant" in fc_log else fc_log["t"], dtype=float)
    if per_plant_row:
        ok = np.isfinite(ta)
        ia_all = np.nonzero(ok)[0]
        k = np.searchsorted(ta[ia_all], tb + 1e-9, side="right") - 1
        keep = k >= 0
        ib = np.nonzero(keep)[0]
        ia = ia_all[k[keep]]
        out = _joined(fc_log, plant_log, ia, ib)
        if report is not None:
            report.update(
                fc_rows=int(ta.size),
                plant_rows=int(tb.size),
                dropped_fc_rows=0,
                unjoined_plant_rows=int(tb.size - ib.size),
                repeated_plant_rows=0,
            )
        return out
    if tb.size == 0 or ta.size == 0:
        ia = ib = np.zeros(0, dtype=int)
    else:
        if plant_period_s is None:
            plant_period_s = float(np.median(np.diff(tb))) if tb.size > 1 else 0.0
        half = 0.5 * plant_period_s + 1e-9  # 1 ns: stamps are integer microseconds on the links
        k = np.clip(np.searchsorted(tb, ta), 1, max(tb.size - 1, 1))
        lo = np.clip(k - 1, 0, tb.size - 1)
        hi = np.clip(k, 0, tb.size - 1)
        idx = np.where(np.abs(tb[lo] - ta) <= np.abs(tb[hi] - ta), lo, hi)
        ok = np.isfinite(ta) & (np.abs(tb[idx] - ta) <= half)
        ia = np.nonzero(ok)[0]
        ib = idx[ok]
    out = _joined(fc_log, plant_log, ia, ib)
    if extremes and ib.size:
        _fold_extremes(out, plant_log, ib, extremes)
    if report is not None:
        report.update(
            fc_rows=int(ta.size),
            plant_rows=int(tb.size),
            dropped_fc_rows=int(ta.size - ia.size),
            unjoined_plant_rows=int(tb.size - np.unique(ib).size),
            repeated_plant_rows=int(np.count_nonzero(np.diff(ib) == 0)) if ib.size > 1 else 0,
        )
    return out


def _joined(fc_log: dict, plant_log: dict, ia: np.ndarray, ib: np.ndarray) -> dict:
    """Controller rows ``ia`` beside plant rows ``ib``: every plant column (``t`` the plant's),
    every other controller column, and ``t_fc`` the controller's own ``t``."""
    out = {key: np.asarray(v)[ia] for key, v in fc_log.items() if key != "t"}
    out["t_fc"] = np.asarray(fc_log["t"], dtype=float)[ia]
    for key, v in plant_log.items():
        out[key] = np.asarray(v)[ib]
    return out


# how: (reducing ufunc, its identity) for the extremes that combine values
_FOLD = {"max": (np.maximum, -np.inf), "min": (np.minimum, np.inf), "sum": (np.add, 0.0), "any": (np.logical_or, False)}


def _fold_extremes(out: dict, plant_log: dict, ib: np.ndarray, extremes: dict[str, str]) -> None:
    """Combine the extreme columns over the plant rows between joined rows (see merge_logs):
    plant rows ``(u[j-1], u[j]]`` fold into the joined row ``u[j]``, those before the first
    into the first, those after the last into the last. A plant row joined twice carries its
    interval once, on the first of its joined rows."""
    n = np.asarray(plant_log["t"]).size
    u, first = np.unique(ib, return_index=True)
    starts = np.concatenate(([0], u[:-1] + 1))
    ends = np.concatenate((u[:-1] + 1, [n]))  # the last joined row takes everything after it
    seg = np.repeat(np.arange(u.size), ends - starts)  # each plant row's joined row
    at = np.searchsorted(u, ib)  # each output row's segment
    for col, how in extremes.items():
        kind, _, ref = how.partition(":")
        if col not in plant_log or (ref and ref not in plant_log):
            continue
        v = np.asarray(plant_log[col])
        if ref:  # the value on the plant row where ``ref`` is extreme within the segment
            key = np.asarray(plant_log[ref], dtype=float)
            order = np.lexsort((key if kind == "argmin" else -key, seg))
            out[col] = v[order[np.searchsorted(seg[order], np.arange(u.size))]][at]
            continue
        if kind not in _FOLD:
            raise ValueError(f"unknown extreme {how!r} for {col}")
        ufunc, identity = _FOLD[kind]
        if kind == "any":
            r = np.zeros(u.size, dtype=bool)
            ufunc.at(r, seg, v.astype(bool))
        else:
            r = np.full(u.size, identity)
            ufunc.at(r, seg, v.astype(float))
        val = r[at]
        if kind == "sum":  # a repeated join: the interval's sum is not counted twice
            once = np.zeros(ib.size, dtype=bool)
            once[first] = True
            val = np.where(once, val, 0.0)
        out[col] = val if v.dtype == bool else val.astype(v.dtype)
