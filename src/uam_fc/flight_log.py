"""Time-series logging of the onboard side: references, estimates, commands.

One row per logged controller tick (SI, frames in names). The plant logs its truth with
the same timestamps (``uam_sitl.plant_log``); ``merge_logs`` joins the two on time so
in-process and multi-process runs produce the same columns and the same metrics.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .geometry import quat_to_rotmat

__all__ = ["ColumnLog", "fc_log_row", "merge_logs", "PRESSING_PHASES"]

# Sequencer phases in which the tool is meant to press on the surface.
PRESSING_PHASES = ("press", "dwell", "path")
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
        return {k: np.asarray(v) for k, v in self.cols.items()}

    def save(self, path: str | Path) -> None:
        np.savez_compressed(path, **self.arrays())


def fc_log_row(fc, ref, t_s: float, motors) -> dict:
    """The controller's view at ``t_s``: ``fc`` a FlightController, ``ref`` the mission
    Reference it tracked, ``motors`` the commands it sent.

    Reads the controller's attributes directly instead of building ``fc.status()`` (a
    23-field object and a dozen arrays per row, ~3x the cost of the row); vectors go in
    as tuples of floats, which ``ColumnLog.arrays`` stacks into the same float arrays.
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
    return {
        "t": t_s,
        "step_index": ref.step_index,
        "step_kind": _STEP_KIND.get(ref.step_type, 0),
        "airborne": fc.airborne,
        "q_sp": _ZERO3 if q_sp is None else _floats3(q_sp),
        "p_ref_ned": _floats3(fc.p_ref_ned),
        "ee_ref_ned": np.asarray(ref.ee.p_ned, dtype=float) if ref.ee is not None else _NAN3,
        "ee_est_ned": _floats3(fc.ee_est_ned),
        "ee_tracking": bool(ref.ee_tracking),
        "contact_step": ref.step_type == "ee_path",
        "contact_normal_ned": np.asarray(contact.normal_ned, dtype=float) if contact is not None else _DOWN_UP,
        "pressing": ref.phase in PRESSING_PHASES and contact is not None,
        "contact_force_cmd_n": float(contact.force_n) if contact is not None else 0.0,
        "contact_force_meas_n": fc.contact_force_meas_n,
        "tau_est_frd": tau_est,
        "tau_hat_frd": tau_hat,
        "tau_ff_frd": _floats3(fc.tau_ff_frd),
        "f_est_ned": _floats3(f_est),
        "d_hat_ned": _floats3(d_hat),
        "f_ff_ned": _floats3(fc.f_ff_ned),
        "thrust_n": fc.thrust_n,
        "motors": np.asarray(motors, dtype=float),
        "mixer_saturated": fc.mixer_saturated,
        "ik_limited": fc.ik_limited,
        "nav_p_ned": _floats3(fc.nav.p_ned),
    }


def _floats3(v) -> tuple:
    """A 3-vector (array, list or tuple) as a tuple of Python floats: a snapshot for the
    log, which later changes of the controller's attributes cannot touch."""
    if type(v) is np.ndarray:
        a, b, c = v.tolist()
        return (float(a), float(b), float(c))
    a, b, c = v
    return (float(a), float(b), float(c))


def merge_logs(fc_log: dict[str, np.ndarray], plant_log: dict[str, np.ndarray], tol_s: float = 1e-6) -> dict[str, np.ndarray]:
    """Join the onboard and plant logs on their ``t`` column (rows whose times match within
    ``tol_s``; rows present in only one log are dropped)."""
    ta, tb = np.asarray(fc_log["t"], dtype=float), np.asarray(plant_log["t"], dtype=float)
    idx = np.searchsorted(tb, ta)
    idx = np.clip(idx, 0, max(tb.size - 1, 0))
    ok = (tb.size > 0) & (np.abs(tb[idx] - ta) <= tol_s)
    ia = np.nonzero(ok)[0]
    ib = idx[ok]
    out = {k: np.asarray(v)[ia] for k, v in fc_log.items()}
    for k, v in plant_log.items():
        if k != "t":
            out[k] = np.asarray(v)[ib]
    return out
