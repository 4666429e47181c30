"""Time-series logging of the plant's truth (see :mod:`uam_fc.flight_log` for the other half)."""

from __future__ import annotations

import numpy as np

__all__ = ["plant_log_row"]


def plant_log_row(plant) -> dict:
    """Truth at the plant's current time: vehicle state, joints, tool, contact, the
    environment's wrench and its torque about the vehicle CoM (FRD)."""
    x = plant.state
    td = plant.true_disturbance()
    return {
        "t": plant.t_s,
        "p_ned": x[0:3],
        "v_ned": x[3:6],
        "q_wxyz": x[6:10],
        "omega_frd": x[10:13],
        "q_arm": x[13:16],
        "ee_ned": plant.tool_position_ned(),
        "in_contact": bool(td.in_contact),
        "contact_force_n": float(td.contact_normal_force),
        "tau_true_frd": np.asarray(td.torque_com_frd, dtype=float),
        "f_true_ned": np.asarray(td.f_tip_ned, dtype=float),
    }
