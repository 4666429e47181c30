"""The optimised model code paths against their definitions.

``CoupledModel`` computes the mass matrix with a specialised, acceleration-only RNEA (unit
inputs, FRD, symmetric fill) and ``Arm`` skips exact structural zeros (null joint offsets
``P``, CoMs on the joint origin, diagonal link inertias, a mount aligned with FRD). These tests pin both to what they
stand for:

- ``M`` is symmetric positive definite and each of its columns is the full RNEA-based
  inverse dynamics for a unit acceleration, ``ID(x, e_k) - ID(x, 0)``, built from
  ``Arm.inverse_dynamics`` plus the vehicle body's own Newton-Euler terms;
- the accelerations of ``CoupledModel.derivatives`` put back into that ``ID`` give the applied
  generalized forces (rotor wrench, joint torques minus damping, tip wrench);
- on a vehicle without any structural zero (mount rotated, DH offsets, off-axis CoMs, full
  inertias), the RNEA matches Pinocchio's ``rnea`` and the coupled model Pinocchio's ``aba``,
  so both branches of every zero-skipping shortcut are checked against a reference.

All comparisons are at 1e-12 relative: the optimisations only reorder floating-point work.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from uam_fc.config import load_yaml, vehicle_from_dict
from uam_fc.geometry import quat_to_rotmat
from uam_fc.model.arm import Arm
from uam_fc.model.coupled import STATE_SIZE, CoupledModel

N_STATES = 50
REL = 1e-12


@pytest.fixture(scope="module")
def generic_vehicle(vehicle_path):
    """The default vehicle with every structural zero of the arm removed."""
    raw = copy.deepcopy(load_yaml(vehicle_path))
    raw["vehicle"]["inertia"] = [[0.029, 0.001, -0.002], [0.001, 0.031, 0.0015], [-0.002, 0.0015, 0.055]]
    a = raw["arm"]
    a["mount_position"] = [0.01, -0.02, 0.08]
    a["mount_rpy"] = [0.1, -0.2, 0.3]
    a["joints"][0].update(alpha=0.2, a=0.01, d=0.03, theta_offset=0.1)
    a["joints"][1].update(alpha=-np.pi / 2, a=0.02, d=0.01, theta_offset=1.4)
    a["joints"][2].update(alpha=0.0, a=0.15, d=0.015, theta_offset=-0.3)
    a["links"][0].update(com=[0.005, -0.004, 0.01], inertia=[4e-5, 4.5e-5, 3e-5, 1e-6, -2e-6, 1.5e-6])
    a["links"][1].update(com=[0.075, 0.006, -0.004], inertia=[1.5e-5, 2.6e-4, 2.6e-4, 2e-6, 1e-6, -3e-6])
    a["links"][2].update(com=[0.08, -0.003, 0.005], inertia=[1.0e-5, 2.1e-4, 2.1e-4, -1e-6, 2e-6, 1e-6])
    a["tool"] = [0.15, 0.01, -0.02]
    raw["gravity"] = 9.80665
    return vehicle_from_dict(raw, "generic test vehicle")


@pytest.fixture(params=["default", "generic"])
def vp(request, vehicle, generic_vehicle):
    return vehicle if request.param == "default" else generic_vehicle


def random_case(rng):
    """A state (19,) with a unit quaternion, and random inputs."""
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    x = np.concatenate(
        [
            rng.normal(0, 3, 3),
            rng.normal(0, 2, 3),
            quat,
            rng.normal(0, 1.5, 3),
            rng.uniform(-2, 2, 3),
            rng.normal(0, 2, 3),
        ]
    )
    return dict(
        x=x,
        thrusts=rng.uniform(0.0, 8.0, 4),
        joint_torques=rng.normal(0.0, 0.5, 3),
        f_tip_ned=rng.normal(0.0, 2.0, 3),
        torque_tip_ned=rng.normal(0.0, 0.3, 3),
    )


def inverse_dynamics(cm, x, u, f_tip_frd=None, torque_tip_frd=None):
    """Generalized forces (9,) that produce ``u = [s_frd, omegadot_frd, qddot]`` at state ``x``:
    the vehicle body's Newton-Euler equations (Eqs. 1-2) with the arm's wrench from the full
    RNEA (``Arm.inverse_dynamics``, Eqs. 3-4), and the joint torques plus the servo rotors'."""
    q, qdot, omega = x[13:16], x[16:19], x[10:13]
    s, omegadot, qddot = u[0:3], u[3:6], u[6:9]
    arm = cm.arm.inverse_dynamics(q, qdot, qddot, omega, omegadot, s, f_tip_frd, torque_tip_frd)
    J = cm.J
    force = cm.mass * s - arm.force_frd
    torque = J @ omegadot + np.cross(omega, J @ omega) - arm.torque_frd
    return np.concatenate([force, torque, arm.tau + cm.armature * qddot])


def test_test_vehicles_cover_both_branches_of_each_zero_shortcut(vehicle, generic_vehicle):
    flags = {}
    for name, v in (("default", vehicle), ("generic", generic_vehicle)):
        arm = Arm(v.arm)
        dyn = arm._dyn
        # links 2 and 3 use P (link 1's sits in the fixed placement A_1, o_1)
        flags[name] = ({d[4] for d in dyn[1:]}, {d[9] for d in dyn}, {d[13] for d in dyn}, {arm._A1_is_identity})
    for k in range(4):
        assert flags["default"][k] | flags["generic"][k] == {True, False}


def test_mass_matrix_is_symmetric_positive_definite(vp):
    cm = CoupledModel(vp)
    rng = np.random.default_rng(1)
    for _ in range(N_STATES):
        M = cm.mass_matrix(rng.uniform(-3.0, 3.0, 3))
        assert M.shape == (9, 9)
        d = np.sqrt(np.diag(M))
        assert np.all(np.abs(M - M.T) <= REL * np.outer(d, d))
        assert np.min(np.linalg.eigvalsh(M)) > 0.0
        np.linalg.cholesky(M)


def test_mass_matrix_columns_are_unit_acceleration_inverse_dynamics(vp):
    """M[:, k] = ID(x, e_k) - ID(x, 0) with the full RNEA, velocities included."""
    cm = CoupledModel(vp)
    rng = np.random.default_rng(2)
    for _ in range(N_STATES):
        x = random_case(rng)["x"]
        M = cm.mass_matrix(x[13:16])
        b = inverse_dynamics(cm, x, np.zeros(9))
        d = np.sqrt(np.diag(M))
        for k in range(9):
            u = np.zeros(9)
            u[k] = 1.0
            column = inverse_dynamics(cm, x, u) - b
            scale = np.maximum(d * d[k], np.abs(b))
            err = np.abs(M[:, k] - column)
            assert np.all(err <= REL * scale), f"column {k}: error {err} scale {scale}"


def test_bias_is_inverse_dynamics_at_zero_acceleration(vp):
    cm = CoupledModel(vp)
    rng = np.random.default_rng(3)
    for _ in range(N_STATES):
        case = random_case(rng)
        x = case["x"]
        R = quat_to_rotmat(x[6:10])
        f_tip, torque_tip = R.T @ case["f_tip_ned"], R.T @ case["torque_tip_ned"]
        ref = inverse_dynamics(cm, x, np.zeros(9), f_tip, torque_tip)
        got = cm.bias(x, f_tip, torque_tip)
        assert np.max(np.abs(got - ref)) <= REL * np.max(np.abs(ref))


def test_derivatives_satisfy_the_inverse_dynamics(vp):
    """Put the accelerations of ``derivatives`` back into ID: the applied forces come out."""
    cm = CoupledModel(vp)
    rng = np.random.default_rng(4)
    for _ in range(N_STATES):
        case = random_case(rng)
        x = case["x"]
        xdot = cm.derivatives(x, case["thrusts"], case["joint_torques"], case["f_tip_ned"], case["torque_tip_ned"])
        assert xdot.shape == (STATE_SIZE,)
        R = quat_to_rotmat(x[6:10])
        u = np.concatenate([R.T @ (xdot[3:6] - cm.g_ned), xdot[10:13], xdot[16:19]])
        force, torque = cm.mixer.wrench(case["thrusts"])
        applied = np.concatenate([force, torque, case["joint_torques"] - cm.damping * x[16:19]])
        got = inverse_dynamics(cm, x, u, R.T @ case["f_tip_ned"], R.T @ case["torque_tip_ned"])
        assert np.max(np.abs(got - applied)) <= REL * np.max(np.abs(applied))
        # Kinematic rows.
        w, qx, qy, qz = x[6:10]
        ox, oy, oz = x[10:13]
        quat_dot = 0.5 * np.array(
            (
                -qx * ox - qy * oy - qz * oz,
                w * ox + qy * oz - qz * oy,
                w * oy - qx * oz + qz * ox,
                w * oz + qx * oy - qy * ox,
            )
        )
        np.testing.assert_array_equal(xdot[0:3], x[3:6])
        np.testing.assert_array_equal(xdot[6:10], quat_dot)  # the model's own expression, same order: bit-identical
        np.testing.assert_array_equal(xdot[13:16], x[16:19])
        # accelerations() is the same solve.
        u2 = cm.accelerations(x, case["thrusts"], case["joint_torques"], case["f_tip_ned"], case["torque_tip_ned"])
        np.testing.assert_allclose(u2, u, rtol=0, atol=REL * max(1.0, np.max(np.abs(u))))


def test_inverse_dynamics_entry_points_agree(vp):
    arm = Arm(vp.arm)
    rng = np.random.default_rng(5)
    for tip in ((None, None), ("f", None), (None, "n"), ("f", "n")):
        q, qdot, qddot, w, wd, s = (rng.normal(size=3) for _ in range(6))
        f_tip = rng.normal(size=3) if tip[0] else None
        torque_tip = rng.normal(size=3) if tip[1] else None
        res = arm.inverse_dynamics(q, qdot, qddot, w, wd, s, f_tip, torque_tip)
        for a in (res.tau, res.force_frd, res.torque_frd):
            assert isinstance(a, np.ndarray) and a.shape == (3,) and a.dtype == float
        flat = arm.inverse_dynamics_tuple(q, qdot, qddot, w, wd, s, f_tip, torque_tip)
        assert len(flat) == 9 and all(type(v) is float for v in flat)
        np.testing.assert_array_equal(np.concatenate([res.tau, res.force_frd, res.torque_frd]), flat)
        tau, force, torque = arm._rnea(q, qdot, qddot, w, wd, s, f_tip, torque_tip)
        assert (tau, force, torque) == (flat[0:3], flat[3:6], flat[6:9])
        # lists and tuples of floats give the same result as arrays
        as_lists = [None if v is None else v.tolist() for v in (q, qdot, qddot, w, wd, s, f_tip, torque_tip)]
        assert arm.inverse_dynamics_tuple(*as_lists) == flat


def test_inverse_dynamics_rejects_wrong_lengths(vehicle):
    arm = Arm(vehicle.arm)
    z = np.zeros(3)
    with pytest.raises(ValueError):
        arm.inverse_dynamics(np.zeros(2), z, z, z, z, z)
    with pytest.raises(ValueError):
        arm.inverse_dynamics(z, z, z, np.zeros(4), z, z)
    with pytest.raises(ValueError):
        arm.inverse_dynamics(z, z, z, z, z, z, np.zeros(2))


def test_derivatives_reject_wrong_sizes(vehicle):
    cm = CoupledModel(vehicle)
    x = np.zeros(STATE_SIZE)
    x[6] = 1.0
    with pytest.raises(ValueError):
        cm.derivatives(x[:18], np.zeros(4), np.zeros(3))
    with pytest.raises(ValueError):
        cm.derivatives(x, np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError):
        cm.derivatives(x, np.zeros(4), np.zeros(2))


# ------------------------------------------------------------------------------------
# The vehicle without structural zeros against Pinocchio
# ------------------------------------------------------------------------------------
def test_generic_vehicle_rnea_matches_pinocchio(generic_vehicle):
    pin = pytest.importorskip("pinocchio")
    from refmodels import pinocchio_model

    vp = generic_vehicle
    arm = Arm(vp.arm)
    model, tool = pinocchio_model(vp, floating=True)
    data = model.createData()
    p_tool = model.frames[tool].placement.translation
    rng = np.random.default_rng(6)
    for _ in range(N_STATES):
        case = random_case(rng)
        x = case["x"]
        q, qdot, omega = x[13:16], x[16:19], x[10:13]
        qddot, omegadot, a_lin = rng.normal(0, 5, 3), rng.normal(0, 5, 3), rng.normal(0, 5, 3)
        v_lin = rng.normal(0, 2, 3)
        quat = x[6:10]
        qpin = np.concatenate([x[0:3], [quat[1], quat[2], quat[3], quat[0]], q])
        for f_tip, torque_tip in ((None, None), (rng.normal(0, 2, 3), rng.normal(0, 0.3, 3))):
            pin.forwardKinematics(model, data, qpin)
            Rb, R3 = data.oMi[1].rotation, data.oMi[4].rotation
            fext = [pin.Force.Zero() for _ in range(model.njoints)]
            if f_tip is not None:
                f_loc, torque_loc = R3.T @ Rb @ f_tip, R3.T @ Rb @ torque_tip
                fext[4] = pin.Force(f_loc, torque_loc + np.cross(p_tool, f_loc))
            v, a = np.concatenate([v_lin, omega, qdot]), np.concatenate([a_lin, omegadot, qddot])
            tau = pin.rnea(model, data, qpin, v, a, fext)
            s = a_lin + np.cross(omega, v_lin) - Rb.T @ np.array([0.0, 0.0, vp.gravity])
            res = arm.inverse_dynamics(q, qdot, qddot, omega, omegadot, s, f_tip, torque_tip)
            ref = np.concatenate([tau[6:], -tau[:3], -tau[3:6]])
            got = np.concatenate([res.tau, res.force_frd, res.torque_frd])
            assert np.max(np.abs(got - ref)) <= REL * np.max(np.abs(ref))


def test_generic_vehicle_coupled_matches_pinocchio_aba(generic_vehicle):
    pin = pytest.importorskip("pinocchio")
    from refmodels import pinocchio_model

    vp = generic_vehicle
    cm = CoupledModel(vp, joint_armature=0.0, joint_damping=0.0)
    model, tool = pinocchio_model(vp, floating=True, vehicle_inertia=True)
    data = model.createData()
    p_tool = model.frames[tool].placement.translation
    rng = np.random.default_rng(7)
    for _ in range(N_STATES):
        case = random_case(rng)
        x = case["x"]
        quat = x[6:10]
        R = quat_to_rotmat(quat)
        qpin = np.concatenate([x[0:3], [quat[1], quat[2], quat[3], quat[0]], x[13:16]])
        v_body, omega = R.T @ x[3:6], x[10:13]
        pin.forwardKinematics(model, data, qpin)
        Rb, R3 = data.oMi[1].rotation, data.oMi[4].rotation
        force, torque = cm.mixer.wrench(case["thrusts"])
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        fext[1] = pin.Force(force, torque)
        f_loc = R3.T @ Rb @ (R.T @ case["f_tip_ned"])
        torque_loc = R3.T @ Rb @ (R.T @ case["torque_tip_ned"])
        fext[4] = pin.Force(f_loc, torque_loc + np.cross(p_tool, f_loc))
        v = np.concatenate([v_body, omega, x[16:19]])
        a = pin.aba(model, data, qpin, v, np.concatenate([np.zeros(6), case["joint_torques"]]), fext)
        ref = np.concatenate([R @ (a[:3] + np.cross(omega, v_body)), a[3:6], a[6:9]])
        xdot = cm.derivatives(x, case["thrusts"], case["joint_torques"], case["f_tip_ned"], case["torque_tip_ned"])
        got = np.concatenate([xdot[3:6], xdot[10:13], xdot[16:19]])
        assert np.max(np.abs(got - ref)) <= REL * np.max(np.abs(ref))
