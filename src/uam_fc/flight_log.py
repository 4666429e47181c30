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
    Reference it tracked, ``motors`` the commands it sent."""
    st = fc.status()
    feats = fc.params.features
    # What the controller believes the environment does beyond its arm model: the KF and
    # I&I estimates plus the wrist-force part of the feedforward.
    tau_est = st.tau_hat_frd.copy()
    f_est = st.d_hat_ned.copy()
    if feats.arm_feedforward and feats.contact_feedforward and fc.arm_state is not None:
        r = fc.arm_model.forward_kinematics(fc.arm_state.q)
        f = np.asarray(fc.f_tip_frd_f, dtype=float)
        tau_est += (r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0])
        f_est += quat_to_rotmat(st.nav_q_wxyz) @ f
    contact = ref.contact
    return {
        "t": t_s,
        "step_index": ref.step_index,
        "step_kind": {"takeoff": 1, "land": 2}.get(ref.step_type, 0),
        "airborne": st.airborne,
        "q_sp": st.q_sp,
        "p_ref_ned": st.p_ref_ned,
        "ee_ref_ned": np.asarray(ref.ee.p_ned, dtype=float) if ref.ee is not None else np.array(_NAN3),
        "ee_est_ned": st.ee_est_ned,
        "ee_tracking": bool(ref.ee_tracking),
        "contact_step": ref.step_type == "ee_path",
        "contact_normal_ned": np.asarray(contact.normal_ned, dtype=float) if contact is not None else np.array(_DOWN_UP),
        "pressing": ref.phase in PRESSING_PHASES and contact is not None,
        "contact_force_cmd_n": float(contact.force_n) if contact is not None else 0.0,
        "contact_force_meas_n": st.contact_force_n,
        "tau_est_frd": tau_est,
        "tau_hat_frd": st.tau_hat_frd,
        "tau_ff_frd": st.tau_ff_frd,
        "f_est_ned": f_est,
        "d_hat_ned": st.d_hat_ned,
        "f_ff_ned": st.f_ff_ned,
        "thrust_n": st.thrust_n,
        "motors": np.asarray(motors, dtype=float),
        "mixer_saturated": st.mixer_saturated,
        "ik_limited": st.ik_limited,
        "nav_p_ned": st.nav_p_ned,
    }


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
