"""Time-series logging of the plant's truth (see :mod:`uam_fc.flight_log` for the other half)."""

from __future__ import annotations

__all__ = ["plant_log_row"]


def plant_log_row(plant) -> dict:
    """Truth at the plant's current time: vehicle state, joints, tool, contact, the
    environment's wrench and its torque about the vehicle CoM (FRD).

    Built from the plant's float read-outs (``state_tuple`` and friends): vectors go in as
    tuples, which ``ColumnLog.arrays`` stacks into the same float arrays as numpy rows would,
    without a dozen small arrays per row."""
    x = plant.state_tuple()
    _, f_tip, _, t_frd, _, _, fn, in_contact, _, _ = plant.true_disturbance_tuple()
    return {
        "t": plant.t_s,
        "p_ned": x[0:3],
        "v_ned": x[3:6],
        "q_wxyz": x[6:10],
        "omega_frd": x[10:13],
        "q_arm": x[13:16],
        "ee_ned": plant.tool_position_ned_tuple(),
        "in_contact": in_contact,
        "contact_force_n": fn,
        "tau_true_frd": t_frd,
        "f_true_ned": f_tip,
    }
