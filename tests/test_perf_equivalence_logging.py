"""The logging and plant fast paths agree with the formulations they replaced.

``fc_log_row`` and ``plant_log_row`` read plain-float attributes and tuples instead of
building ``FlightController.status()``, ``Plant.state`` and ``Plant.true_disturbance()``;
the MuJoCo engine switches off MuJoCo's (empty) contact and constraint stages; the torque
filter keeps its per-axis constants as Python floats. Each test pins one of these to the
straightforward formulation, bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest

from uam_fc.control.params import load_controller
from uam_fc.control.torque_kf import TorqueKalmanFilter, TorqueKFParams
from uam_fc.flight_controller import FlightController, Setpoints
from uam_fc.flight_log import ColumnLog, fc_log_row
from uam_fc.geometry import quat_to_rotmat
from uam_fc.messages import ActuatorCommand, ArmCommand, PositionSetpoint

pytest.importorskip("mujoco")

from uam_sitl.plant import Plant  # noqa: E402
from uam_sitl.plant_log import plant_log_row  # noqa: E402
from uam_sitl.runner import _diverged  # noqa: E402
from uam_sitl.world import ContactPlane, World  # noqa: E402


def _status_row(fc, ref, t_s, motors) -> dict:
    """``fc_log_row`` as it was written on ``fc.status()`` (numpy)."""
    st = fc.status()
    feats = fc.params.features
    tau_est = st.tau_hat_frd.copy()
    f_est = st.d_hat_ned.copy()
    if feats.arm_feedforward and feats.contact_feedforward and fc.arm_state is not None:
        r = fc.arm_model.forward_kinematics(fc.arm_state.q)
        f = np.asarray(fc.f_tip_frd_filt, dtype=float)
        tau_est += (r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0])
        f_est += quat_to_rotmat(st.nav_q_wxyz) @ f
    return {
        "q_sp": st.q_sp,
        "p_ref_ned": st.p_ref_ned,
        "ee_est_ned": st.ee_est_ned,
        "airborne": st.airborne,
        "contact_force_meas_n": st.contact_force_meas_n,
        "tau_est_frd": tau_est,
        "tau_hat_frd": st.tau_hat_frd,
        "tau_ff_frd": st.tau_ff_frd,
        "f_est_ned": f_est,
        "d_hat_ned": st.d_hat_ned,
        "f_ff_ned": st.f_ff_ned,
        "thrust_n": st.thrust_n,
        "mixer_saturated": st.mixer_saturated,
        "ik_limited": st.ik_limited,
        "nav_p_ned": st.nav_p_ned,
    }


def _plant_row_numpy(plant) -> dict:
    """``plant_log_row`` as it was written on the array read-outs."""
    x = plant.state
    td = plant.true_disturbance()
    nr = plant.true_nonrotor_wrench()
    return {
        "t": plant.t_s,
        "p_ned": x[0:3],
        "p_com_ned": x[0:3],
        "v_ned": x[3:6],
        "q_wxyz": x[6:10],
        "omega_frd": x[10:13],
        "q_arm": x[13:16],
        "ee_ned": plant.tool_position_ned(),
        "in_contact": bool(td.in_contact),
        "contact_force_n": float(td.contact_normal_force),
        "tau_true_frd": np.asarray(td.torque_com_frd, dtype=float),
        "f_true_ned": np.asarray(td.f_tip_ned, dtype=float),
        "tau_nonrotor_true_frd": nr.torque_frd,
        "f_nonrotor_true_ned": nr.force_ned,
        "payload_held": plant.payload_held,
    }


class _Ref:
    """The parts of a sequencer Reference the log reads."""

    step_index, step_type, phase, ee, contact, ee_tracking, arm_frd = 0, "hold", "hold", None, None, False, None


def _contact_world():
    return World(
        ground=None,
        initial_p_ned=(0.0, 0.0, -1.0),
        initial_q_arm=(0.0, -1.0, 1.2),
        # the tool (about 0.66 m below the origin) starts 8 mm into the plane
        contact_planes=(ContactPlane(point_ned=(0.1, 0.0, -0.67), normal_ned=(0.0, 0.0, -1.0)),),
    )


def test_log_rows_equal_the_status_based_rows(vehicle):
    plant = Plant(vehicle, _contact_world(), seed=3)
    fc = FlightController(vehicle, load_controller(None))
    sp = Setpoints(vehicle=PositionSetpoint(np.array((0.0, 0.0, -1.05))), arm_frd=np.array((0.1, 0.0, 0.3)))
    meas = plant.sensors_due()
    odo, imu, arm = meas.odometry, meas.imu, meas.arm
    fc_log, np_log, rows = ColumnLog(), ColumnLog(), 0
    for k in range(1500):
        if k % 2 == 0:
            out = fc.update(plant.t_s, sp, odo, imu, arm)
            odo = imu = arm = None
            if k % 10 == 0:
                row = fc_log_row(fc, out.feedback, _Ref, plant.t_s, out.actuators.motors)
                ref_row = _status_row(fc, _Ref, plant.t_s, out.actuators.motors)
                prow, ref_prow = plant_log_row(plant), _plant_row_numpy(plant)
                # the plant row's physics-rate extremes have no status-based twin (tests/test_physics_rate.py)
                fc_log.add({**{k2: row[k2] for k2 in ref_row}, **{k2: prow[k2] for k2 in ref_prow}})
                np_log.add({**ref_row, **ref_prow})
                rows += 1
            meas = plant.step(out.actuators, out.arm)
        else:
            meas = plant.step()
        odo, imu, arm = meas.odometry or odo, meas.imu or imu, meas.arm or arm
    a, b = fc_log.arrays(), np_log.arrays()
    assert rows == 150 and a.keys() == b.keys()
    for key in b:
        assert a[key].dtype == b[key].dtype and a[key].shape == b[key].shape, key
        assert np.array_equal(a[key], b[key], equal_nan=b[key].dtype.kind == "f"), (
            key
        )  # the non-rotor wrench is NaN at t = 0
    assert a["in_contact"].any() and a["tau_est_frd"].any()  # contact and the estimators were exercised


def test_mujoco_without_its_empty_contact_stages_is_bit_identical(vehicle):
    import mujoco

    fast, full = Plant(vehicle, _contact_world(), seed=3), Plant(vehicle, _contact_world(), seed=3)
    assert fast.mujoco_model_data[0].opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    full.mujoco_model_data[0].opt.disableflags = 0  # MuJoCo's full pipeline
    rng = np.random.default_rng(1)
    touched = 0
    for k in range(400):
        act = ActuatorCommand(0.0, np.clip(0.45 + rng.normal(0.0, 0.05, 4), 0.0, 1.0), True)
        arm = ArmCommand(0.0, np.array((0.0, -1.0, 1.2)) + rng.normal(0.0, 0.2, 3), np.zeros(3))
        fast.step(act, arm)
        full.step(act, arm)
        assert np.array_equal(fast.state, full.state), k
        touched += fast.true_disturbance_tuple()[7]
    assert touched > 10


def test_plant_tuple_readouts_equal_the_array_readouts(vehicle):
    plant = Plant(vehicle, _contact_world(), seed=3)
    for _ in range(50):
        plant.step(ActuatorCommand(0.0, np.full(4, 0.4), True))
    assert np.array_equal(np.array(plant.state_tuple()), plant.state)
    assert np.array_equal(np.array(plant.tool_position_ned_tuple()), plant.tool_position_ned())
    td, tt = plant.true_disturbance(), plant.true_disturbance_tuple()
    assert tt[7] and td.in_contact
    for name, v in zip(td.__dataclass_fields__, tt):
        assert np.array_equal(np.asarray(getattr(td, name)), np.asarray(v)), name


def test_divergence_check_matches_the_numpy_form():
    rng = np.random.default_rng(0)
    for _ in range(2000):
        x = rng.normal(0.0, 1.5, 3)
        if rng.random() < 0.05:
            x[rng.integers(3)] = rng.choice((np.inf, -np.inf, np.nan))
        ref = rng.normal(0.0, 1.5, 3)
        expected = not np.all(np.isfinite(x)) or float(np.linalg.norm(x - ref)) > 2.0
        assert _diverged(tuple(x.tolist()), ref) == expected


def test_per_axis_torque_filter_runs_on_python_floats(vehicle):
    kf = TorqueKalmanFilter(TorqueKFParams(backend="numpy"), np.asarray(vehicle.inertia))
    assert kf.per_axis
    rng = np.random.default_rng(3)
    for _ in range(20):
        tau = kf.update_floats(rng.normal(0.0, 0.1, 3).tolist(), rng.normal(0.0, 0.1, 3).tolist(), 0.002)
    assert all(type(v) is float for v in tau)
    assert all(type(v) is float for row in kf._Pax for v in row)
    assert all(type(v) is float for row in kf._Fax for v in row)
