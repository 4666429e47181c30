"""Mission metrics from a time-series log (see :mod:`uam_sitl.runlog` for the columns).

Definitions (all from the plant's truth, not the controller's estimates):

* ``pos_rms_error_m``, ``pos_max_error_m``: |p - p_ref| of the vehicle CoM over the samples
  of airborne steps other than takeoff and land (the vehicle reference of that tick, also
  when the controller derives it from an end-effector target).
* ``ee_rms_error_m``, ``ee_max_error_m``: |tool - tool_ref| over the samples of steps that
  command the end effector (NED target). On contact steps the reference is the point on
  the surface and the in-plane error counts; the normal offset the force controller
  chooses (the penetration, < 1 mm) is removed.
* ``hold_max_deviation_m``: max |p - p_ref| once the first scheduled disturbance starts,
  until the mission ends (null without disturbances).
* ``contact_force_rms_error_n``: RMS of true normal force minus the commanded force over
  the samples of pressing phases after the first touchdown; ``contact_loss_fraction``: the
  share of those samples with no contact (null without contact steps).
* ``torque_estimate_rmse_nm``: RMS norm of (estimated - true) disturbance torque on the
  vehicle, FRD, over airborne samples, where the estimate is what the controller uses
  beyond its arm model (Kalman-filter torque plus the tool-force part of the feedforward)
  and the truth is the torque the environment's wrench at the tool exerts about the
  vehicle CoM; null when the estimator is off.
* ``torque_step_error_0p5s_nm``: that error 0.5 s after the first disturbance starts.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["compute_metrics"]


def _rms(x: np.ndarray) -> float | None:
    return None if x.size == 0 else float(np.sqrt(np.mean(x * x)))


def _max(x: np.ndarray) -> float | None:
    return None if x.size == 0 else float(np.max(x))


def compute_metrics(log: dict[str, np.ndarray], *, disturbance_starts: list[float], estimator: bool) -> dict:
    t = log["t"]
    airborne = log["airborne"].astype(bool)
    step_kind = log["step_kind"]  # 0 other, 1 takeoff, 2 land
    flying = airborne & (step_kind == 0)
    pos_err = np.linalg.norm(log["p_ned"] - log["p_ref_ned"], axis=1)
    out: dict = {
        "pos_rms_error_m": _rms(pos_err[flying]),
        "pos_max_error_m": _max(pos_err[flying]),
    }
    ee_mask = log["ee_tracking"].astype(bool)
    ee_err_vec = log["ee_ned"] - log["ee_ref_ned"]
    contact = log["contact_step"].astype(bool)
    n = log["contact_normal_ned"]
    # On contact steps remove the normal component (the force controller owns it).
    normal_part = np.sum(ee_err_vec * n, axis=1, keepdims=True) * n
    ee_err_vec = np.where(contact[:, None], ee_err_vec - normal_part, ee_err_vec)
    ee_err = np.linalg.norm(ee_err_vec, axis=1)
    ee_ok = ee_mask & np.all(np.isfinite(log["ee_ref_ned"]), axis=1)
    out["ee_rms_error_m"] = _rms(ee_err[ee_ok])
    out["ee_max_error_m"] = _max(ee_err[ee_ok])
    if disturbance_starts:
        t0 = min(disturbance_starts)
        m = t >= t0
        out["hold_max_deviation_m"] = _max(pos_err[m])
    else:
        out["hold_max_deviation_m"] = None
    pressing = log["pressing"].astype(bool)
    touched = np.maximum.accumulate(log["in_contact"].astype(bool) & pressing) if pressing.any() else pressing
    pm = pressing & touched
    if pm.any():
        ferr = log["contact_force_n"][pm] - log["contact_force_cmd_n"][pm]
        out["contact_force_rms_error_n"] = _rms(ferr)
        out["contact_loss_fraction"] = float(np.mean(~log["in_contact"][pm].astype(bool)))
    else:
        out["contact_force_rms_error_n"] = None
        out["contact_loss_fraction"] = None
    if estimator:
        terr = np.linalg.norm(log["tau_est_frd"] - log["tau_true_frd"], axis=1)
        out["torque_estimate_rmse_nm"] = _rms(terr[airborne])
        if disturbance_starts:
            ts = min(disturbance_starts) + 0.5
            k = int(np.searchsorted(t, ts))
            out["torque_step_error_0p5s_nm"] = float(terr[k]) if k < t.size else None
        else:
            out["torque_step_error_0p5s_nm"] = None
    else:
        out["torque_estimate_rmse_nm"] = None
        out["torque_step_error_0p5s_nm"] = None
    return {k: (None if (isinstance(v, float) and not math.isfinite(v)) else v) for k, v in out.items()}
