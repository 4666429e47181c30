"""Time-series logging of the plant's truth (see :mod:`uam_fc.flight_log` for the other half)."""

from __future__ import annotations

__all__ = ["plant_log_row"]


def plant_log_row(plant) -> dict:
    """Truth at the plant's current time: vehicle state, joints, tool, contact, the
    environment's wrench and its torque about the vehicle CoM (FRD), and what acted on the
    vehicle body besides its rotors over the step that led here.

    ``p_ned``, ``v_ned``: the airframe point the controller believes is the CoM, which its
    position reference refers to and odometry measures (:meth:`Plant.airframe_state_tuple`);
    ``p_com_ned``: the true body CoM. They differ only with ``vehicle_errors.com_offset_frd``.

    ``tau_true_frd`` (N m, FRD) and ``f_true_ned`` (N): the environment's wrench at the tool
    (its moment about the CoM). ``tau_nonrotor_true_frd`` (N m, FRD, about the plant's true
    body CoM) and ``f_nonrotor_true_ned`` (N): everything but the rotors - arm reaction,
    environment through the arm, payload, body wrenches (:meth:`Plant.true_nonrotor_wrench_tuple`;
    NaN on the row before the first step). ``payload_held``: a payload was attached over
    that step.

    The row also carries the extremes of the physics steps since the previous row
    (:meth:`Plant.take_extremes`, :mod:`uam_sitl.extremes`): calling this starts a new
    interval, so one logger calls it once per row.

    Built from the plant's float read-outs (``state_tuple`` and friends): vectors go in as
    tuples, which ``ColumnLog.arrays`` stacks into the same float arrays as numpy rows would,
    without a dozen small arrays per row."""
    x = plant.airframe_state_tuple()
    _, f_tip, _, t_frd, _, _, fn, in_contact, _, _ = plant.true_disturbance_tuple()
    tau_nonrotor, f_nonrotor = plant.true_nonrotor_wrench_tuple()
    row = {
        "t": plant.t_s,
        "p_ned": x[0:3],  # the airframe point the controller's reference refers to
        "p_com_ned": plant.state_tuple()[0:3],  # the true body CoM (differs by com_offset_frd)
        "v_ned": x[3:6],
        "q_wxyz": x[6:10],
        "omega_frd": x[10:13],
        "q_arm": x[13:16],
        "ee_ned": plant.tool_position_ned_tuple(),
        "in_contact": in_contact,
        "contact_force_n": fn,
        "tau_true_frd": t_frd,
        "f_true_ned": f_tip,
        "tau_nonrotor_true_frd": tau_nonrotor,
        "f_nonrotor_true_ned": f_nonrotor,
        "payload_held": plant.payload_held,
    }
    row.update(plant.take_extremes())
    return row
