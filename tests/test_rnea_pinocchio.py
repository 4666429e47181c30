"""Arm.inverse_dynamics (Eqs. 3-4, moving-base RNEA) against Pinocchio's RNEA.

Pinocchio's model (tests/refmodels.py) is built from the raw DH rows and link inertias with
Pinocchio's own kinematics. Joint torques and the wrench the arm exerts on the vehicle (force
FRD, torque about the vehicle CoM) must agree to 1e-9 relative to the reference's largest entry.
"""

from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from tolerances import ulps  # noqa: E402

from uam_fc.model.arm import Arm  # noqa: E402

from refmodels import pinocchio_model  # noqa: E402

N_STATES = 250
REL = 1e-9
ABS_FLOOR = 1e-13


@pytest.fixture(scope="module")
def arm(vehicle):
    return Arm(vehicle.arm)


def assert_close(got, ref, what):
    got, ref = np.asarray(got, dtype=float), np.asarray(ref, dtype=float)
    tol = REL * float(np.max(np.abs(ref))) + ABS_FLOOR
    err = float(np.max(np.abs(got - ref)))
    assert err <= tol, f"{what}: max error {err:.3e} > {tol:.3e}\n got {got}\n ref {ref}"
    return err / max(float(np.max(np.abs(ref))), ABS_FLOOR)


def random_joint_state(arm, rng):
    q = rng.uniform(arm.q_min, arm.q_max)
    qdot = rng.uniform(-5.0, 5.0, 3)
    qddot = rng.uniform(-30.0, 30.0, 3)
    return q, qdot, qddot


def random_tip_wrench(rng):
    return rng.uniform(-5.0, 5.0, 3), rng.uniform(-0.5, 0.5, 3)


def test_fixed_base_matches_pinocchio(arm, vehicle):
    """Base at identity (FRD = NED), not moving: omega = omegadot = 0, specific force (0, 0, -g)."""
    model, tool = pinocchio_model(vehicle, floating=False)
    data = model.createData()
    assert model.nq == 3 and model.njoints == 4
    p_tool = model.frames[tool].placement.translation
    rng = np.random.default_rng(10)
    worst = 0.0
    for k in range(N_STATES):
        q, qdot, qddot = random_joint_state(arm, rng)
        f_tip, torque_tip = random_tip_wrench(rng) if k % 4 else (np.zeros(3), np.zeros(3))
        pin.forwardKinematics(model, data, q)
        R3 = data.oMi[3].rotation
        f_loc, torque_loc = R3.T @ f_tip, R3.T @ torque_tip
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        fext[3] = pin.Force(f_loc, torque_loc + np.cross(p_tool, f_loc))
        tau = pin.rnea(model, data, q, qdot, qddot, fext)
        # data.f[1]: wrench the base applies to the arm (joint-1 frame); the arm's wrench on the
        # vehicle is its negative, here expressed in the world = FRD about the origin = CoM.
        f_base = data.oMi[1].act(data.f[1])
        res = arm.inverse_dynamics(
            q, qdot, qddot, np.zeros(3), np.zeros(3), np.array([0.0, 0.0, -vehicle.gravity]), f_tip, torque_tip
        )
        worst = max(worst, assert_close(res.tau, tau, "tau"))
        worst = max(worst, assert_close(res.force_frd, -f_base.linear, "force_frd"))
        worst = max(worst, assert_close(res.torque_frd, -f_base.angular, "torque_frd"))
        # the tool frame of the reference is where the arm model puts the tool
        pin.updateFramePlacements(model, data)
        # two implementations of three transforms: a few roundings of the arm's reach
        fk_atol = ulps(16, arm.reach_bound)
        np.testing.assert_allclose(data.oMf[tool].translation, arm.forward_kinematics(q), atol=fk_atol)
    print(f"fixed base: {N_STATES} states, worst relative error {worst:.2e}")


def random_unit_quat(rng):
    g = rng.normal(size=4)
    while np.linalg.norm(g) < 1e-3:
        g = rng.normal(size=4)
    return g / np.linalg.norm(g)


def test_moving_base_matches_pinocchio(arm, vehicle):
    """Free-flying massless base with random pose, velocity and acceleration, random tip wrench."""
    model, tool = pinocchio_model(vehicle, floating=True)
    data = model.createData()
    assert model.nq == 10 and model.nv == 9 and model.njoints == 5
    p_tool = model.frames[tool].placement.translation
    g_ned = np.array([0.0, 0.0, vehicle.gravity])
    rng = np.random.default_rng(11)
    worst = 0.0
    for k in range(N_STATES):
        q, qdot, qddot = random_joint_state(arm, rng)
        f_tip, torque_tip = random_tip_wrench(rng) if k % 4 else (np.zeros(3), np.zeros(3))
        pos = rng.uniform(-5.0, 5.0, 3)
        q_wxyz = random_unit_quat(rng)
        quat_xyzw = np.array([q_wxyz[1], q_wxyz[2], q_wxyz[3], q_wxyz[0]])
        v_lin_local = rng.uniform(-5.0, 5.0, 3)
        w_local = rng.uniform(-3.0, 3.0, 3)
        a_lin_local = rng.uniform(-10.0, 10.0, 3)
        wd_local = rng.uniform(-20.0, 20.0, 3)
        qpin = np.concatenate([pos, quat_xyzw, q])
        v = np.concatenate([v_lin_local, w_local, qdot])
        a = np.concatenate([a_lin_local, wd_local, qddot])
        pin.forwardKinematics(model, data, qpin)
        pin.framesForwardKinematics(model, data, qpin)
        Rb = data.oMi[1].rotation
        R3 = data.oMi[4].rotation
        f_loc = R3.T @ Rb @ f_tip
        torque_loc = R3.T @ Rb @ torque_tip
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        fext[4] = pin.Force(f_loc, torque_loc + np.cross(p_tool, f_loc))
        tau = pin.rnea(model, data, qpin, v, a, fext)
        spec = a_lin_local + np.cross(w_local, v_lin_local) - Rb.T @ g_ned
        res = arm.inverse_dynamics(q, qdot, qddot, w_local, wd_local, spec, f_tip, torque_tip)
        worst = max(worst, assert_close(res.tau, tau[6:], "tau"))
        worst = max(worst, assert_close(res.force_frd, -tau[:3], "force_frd"))
        worst = max(worst, assert_close(res.torque_frd, -tau[3:6], "torque_frd"))
    print(f"moving base: {N_STATES} states, worst relative error {worst:.2e}")


def test_moving_base_reference_reduces_to_fixed_base(vehicle):
    """Consistency of the two reference set-ups: a free-flyer base at identity with zero
    velocity and acceleration (held, like the fixed base) gives the fixed-base torques."""
    mf, _ = pinocchio_model(vehicle, floating=True)
    m0, _ = pinocchio_model(vehicle, floating=False)
    df, d0 = mf.createData(), m0.createData()
    rng = np.random.default_rng(12)
    for _ in range(20):
        q, qdot, qddot = rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3), rng.uniform(-5, 5, 3)
        qpin = np.concatenate([np.zeros(3), [0.0, 0.0, 0.0, 1.0], q])
        tau_floating = pin.rnea(mf, df, qpin, np.concatenate([np.zeros(6), qdot]), np.concatenate([np.zeros(6), qddot]))
        tau_fixed = pin.rnea(m0, d0, q, qdot, qddot)
        # the same RNEA through a held free-flyer: a torque near zero is a few dozen roundings of
        # the torques' size
        np.testing.assert_allclose(tau_floating[6:], tau_fixed, rtol=1e-12, atol=ulps(64, np.max(np.abs(tau_fixed))))


def test_arm_wrench_result_types(arm):
    res = arm.inverse_dynamics(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), [0.0, 0.0, -9.81])
    for a in (res.tau, res.force_frd, res.torque_frd):
        assert isinstance(a, np.ndarray) and a.shape == (3,) and a.dtype == float
