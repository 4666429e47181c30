"""uam_fc.model.quadrotor: Eqs. 1-2 — hover equilibrium, torque and thrust directions, the
arm wrench inputs, and RK4 conservation of energy and angular momentum in free rotation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from tolerances import ulps

from uam_fc.geometry import quat_from_euler, quat_to_rotmat
from uam_fc.model.quadrotor import QuadrotorModel


@pytest.fixture(scope="module")
def model(vehicle):
    return QuadrotorModel(vehicle)


def state(p=(0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0), q=(1.0, 0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0)):
    return np.concatenate([p, v, q, omega]).astype(float)


def test_hover_equilibrium(model, vehicle):
    x = state(p=(1.0, -2.0, -3.0), q=quat_from_euler(0.0, 0.0, 1.2))  # any position and yaw
    xdot = model.derivatives(x, vehicle.mass * vehicle.gravity, np.zeros(3))
    # g - (m g) / m: three roundings of g (the yaw-only R is exact in z)
    np.testing.assert_allclose(xdot, 0.0, atol=ulps(8, vehicle.gravity))


def test_hover_with_hanging_arm(model, vehicle):
    # The arm's pull (+z FRD, m_arm g) is carried by the extra thrust.
    x = state()
    f_arm = np.array([0.0, 0.0, vehicle.arm.mass * vehicle.gravity])
    xdot = model.derivatives(x, vehicle.total_mass * vehicle.gravity, np.zeros(3), f_arm, np.zeros(3))
    # thrust and arm pull (each rounded), their sum, / m, + g: a handful of roundings of T / m
    np.testing.assert_allclose(xdot, 0.0, atol=ulps(8, vehicle.total_mass * vehicle.gravity / vehicle.mass))


def test_free_fall(model, vehicle):
    xdot = model.derivatives(state(v=(1.0, 2.0, 3.0)), 0.0, np.zeros(3))
    np.testing.assert_allclose(xdot[0:3], [1.0, 2.0, 3.0])
    np.testing.assert_allclose(xdot[3:6], [0.0, 0.0, vehicle.gravity])  # NED: falls along +z


def test_yaw_torque_spins_up_yaw_rate(model, vehicle):
    tau = 0.01
    xdot = model.derivatives(state(), vehicle.mass * vehicle.gravity, [0.0, 0.0, tau])
    assert xdot[12] > 0.0
    # J_inv is LAPACK's inverse of J (cond 1.9): a few ulp per entry, which may leak a few ulp
    # of the torque's acceleration scale tau / min(J_ii) into the other axes
    assert xdot[12] == pytest.approx(tau / vehicle.inertia[2, 2], rel=ulps(16))
    np.testing.assert_allclose(xdot[10:12], 0.0, atol=ulps(16, tau / np.min(np.diag(vehicle.inertia))))
    # the quaternion derivative of a positive yaw rate turns the heading right (+z)
    x = state(omega=(0.0, 0.0, 0.5))
    assert model.derivatives(x, 0.0, np.zeros(3))[9] == pytest.approx(0.25)


def test_arm_torque_adds_to_rotor_torque(model, vehicle):
    xdot = model.derivatives(state(), 0.0, [0.02, 0.0, 0.0], np.zeros(3), [0.0, -0.03, 0.0])
    # LAPACK's J_inv, as above: a few ulp per axis, and at most a few ulp of 0.03 / J_min leaking into z
    np.testing.assert_allclose(
        xdot[10:13],
        [0.02 / vehicle.inertia[0, 0], -0.03 / vehicle.inertia[1, 1], 0.0],
        rtol=ulps(16),
        atol=ulps(16, 0.03 / np.min(np.diag(vehicle.inertia))),
    )


@pytest.mark.parametrize("angle", [0.1, 0.3, -0.25])
def test_tilted_thrust_direction(model, vehicle, angle):
    m, g = vehicle.mass, vehicle.gravity
    T = m * g / math.cos(angle)  # vertical component balances gravity
    # R (from the quaternion's half angles) against math.cos / math.tan: the components cancel
    # T / m against g, so a few ulp of T / m
    atol = ulps(16, T / m)
    # roll +angle (right wing down): thrust tips toward +y, the vehicle accelerates east
    a = model.derivatives(state(q=quat_from_euler(angle, 0.0, 0.0)), T, np.zeros(3))[3:6]
    np.testing.assert_allclose(a, [0.0, g * math.tan(angle), 0.0], atol=atol)
    # pitch +angle (nose up): thrust tips backward, the vehicle accelerates south (-x NED)
    a = model.derivatives(state(q=quat_from_euler(0.0, angle, 0.0)), T, np.zeros(3))[3:6]
    np.testing.assert_allclose(a, [-g * math.tan(angle), 0.0, 0.0], atol=atol)
    # nose down while facing east (yaw +90 deg): accelerates east
    a = model.derivatives(state(q=quat_from_euler(0.0, -angle, math.pi / 2)), T, np.zeros(3))[3:6]
    np.testing.assert_allclose(a, [0.0, g * math.tan(angle), 0.0], atol=atol)


def test_gyroscopic_term(model, vehicle):
    # J omega_dot = -omega x J omega: a symmetric body spinning about z and rolling gets no
    # z coupling; an asymmetric one does, with the sign of Euler's equations.
    J = np.array([[0.02, 0.0, 0.0], [0.0, 0.03, 0.0], [0.0, 0.0, 0.05]])
    mdl = QuadrotorModel(dataclasses.replace(vehicle, inertia=J))
    w = np.array([1.0, 2.0, 3.0])
    wd = mdl.derivatives(state(omega=w), 0.0, np.zeros(3))[10:13]
    expected = [
        (J[1, 1] - J[2, 2]) * w[1] * w[2] / J[0, 0],
        (J[2, 2] - J[0, 0]) * w[2] * w[0] / J[1, 1],
        (J[0, 0] - J[1, 1]) * w[0] * w[1] / J[2, 2],
    ]
    # omega x J omega cancels terms up to 5x its size (so does J_ii - J_jj), a few roundings
    # each side, and LAPACK's J_inv: 64 ulp
    np.testing.assert_allclose(wd, expected, rtol=ulps(64))


@pytest.mark.parametrize(
    "inertia",
    [
        None,  # the default vehicle (axisymmetric)
        [[0.02, 0.001, -0.002], [0.001, 0.035, 0.0015], [-0.002, 0.0015, 0.05]],  # full, asymmetric
    ],
    ids=["default", "asymmetric"],
)
def test_rk4_torque_free_rotation_conserves_energy_and_momentum(vehicle, inertia):
    vp = vehicle if inertia is None else dataclasses.replace(vehicle, inertia=np.array(inertia))
    mdl = QuadrotorModel(vp)
    J = np.asarray(vp.inertia)
    x = state(q=quat_from_euler(0.3, -0.2, 1.0), omega=(2.0, -1.5, 3.0))
    thrust = 0.0
    torque = np.zeros(3)

    def invariants(x):
        w = x[10:13]
        h_frd = J @ w
        return 0.5 * float(w @ h_frd), quat_to_rotmat(x[6:10]) @ h_frd

    E0, H0 = invariants(x)
    dt, t_end = 1e-3, 2.0
    for _ in range(round(t_end / dt)):
        x = mdl.rk4_step(x, dt, thrust, torque)
    E, H = invariants(x)
    assert abs(E - E0) <= 1e-9 * E0
    assert abs(np.linalg.norm(H) - np.linalg.norm(H0)) <= 1e-9 * np.linalg.norm(H0)
    # the momentum vector is fixed in NED, too (this also checks the attitude integration)
    np.testing.assert_allclose(H, H0, rtol=0.0, atol=1e-8 * np.linalg.norm(H0))
    assert np.linalg.norm(x[6:10]) == pytest.approx(1.0, abs=ulps(16))  # renormalised each step: a few roundings of 1
    # the body rates really evolved (not a trivially constant state)
    assert np.linalg.norm(x[10:13] - (2.0, -1.5, 3.0)) > 0.1
    print(
        f"RK4 free rotation ({'default' if inertia is None else 'asymmetric'}): "
        f"|dE|/E = {abs(E - E0) / E0:.1e}, |d|H||/|H| = "
        f"{abs(np.linalg.norm(H) - np.linalg.norm(H0)) / np.linalg.norm(H0):.1e}, "
        f"|dH|/|H| = {np.linalg.norm(H - H0) / np.linalg.norm(H0):.1e}"
    )
