"""Tests of the Eq. 5-6 attitude law (uam_fc.control.attitude)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tolerances import ulps

from uam_fc.config import ConfigError, Reader
from uam_fc.control.attitude import AttitudeController, AttitudeParams, AttitudeResult
from uam_fc.geometry import quat_error, quat_from_axis_angle, quat_from_euler, quat_integrate, quat_mul

J_DEFAULT = np.diag([0.029, 0.029, 0.055])
AXES = np.eye(3)

# The error quaternion is a Hamilton product of normalised unit quaternions: 4-term sums, so
# each component is a few ulp of 1 off (a component that should vanish is rounding left over
# from terms that cancel in a different order). The law multiplies it by lambda rho, at most
# 15 N m in the defaults, so a torque component is good to a few ulp of that.
QE_ATOL = ulps(16)
TORQUE_ATOL = ulps(16, max(lam * rho for lam, rho in zip(AttitudeParams().lam, AttitudeParams().rho)))


def _ctrl(**kw) -> AttitudeController:
    return AttitudeController(AttitudeParams(**kw))


# -- zero case, signs, magnitudes ---------------------------------------------------------
def test_zero_error_gives_zero_torque():
    q_d = quat_from_euler(0.2, -0.1, 1.3)
    res = AttitudeController().update(q_d, np.zeros(3), q_d, np.zeros(3))
    assert isinstance(res, AttitudeResult)
    np.testing.assert_allclose(res.torque_frd, 0.0, atol=TORQUE_ATOL)
    np.testing.assert_allclose(res.q_e_wxyz, (1.0, 0.0, 0.0, 0.0), atol=QE_ATOL)
    assert res.saturated_inner == (False, False, False)
    assert res.saturated_outer == (False, False, False)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_positive_attitude_error_gives_opposing_torque(axis):
    p = AttitudeParams()
    q_d = quat_from_euler(0.1, 0.2, -0.7)
    angle = 0.05
    q = quat_mul(q_d, quat_from_axis_angle(AXES[axis], angle))  # rotated +axis relative to q_d
    res = AttitudeController(p).update(q, np.zeros(3), q_d, np.zeros(3))
    expected = -p.lam[axis] * p.rho[axis] * math.sin(0.5 * angle)
    assert res.torque_frd[axis] < 0.0
    assert res.torque_frd[axis] == pytest.approx(expected, rel=1e-12)
    others = [i for i in range(3) if i != axis]
    np.testing.assert_allclose(res.torque_frd[others], 0.0, atol=TORQUE_ATOL)
    np.testing.assert_allclose(res.q_e_wxyz, quat_error(q_d, q), atol=QE_ATOL)  # two implementations


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_positive_rate_gives_opposing_torque(axis):
    p = AttitudeParams()
    q = quat_from_euler(-0.3, 0.1, 2.0)
    omega = 0.2 * AXES[axis]
    res = AttitudeController(p).update(q, omega, q, np.zeros(3))
    assert res.torque_frd[axis] == pytest.approx(-p.lam[axis] * 0.2, rel=1e-12)
    others = [i for i in range(3) if i != axis]
    np.testing.assert_allclose(res.torque_frd[others], 0.0, atol=TORQUE_ATOL)


def test_rate_reference_is_subtracted():
    q = quat_from_euler(0.1, 0.0, 0.0)
    omega = np.array([0.3, -0.2, 0.5])
    c = AttitudeController()
    np.testing.assert_allclose(c.update(q, omega, q, np.zeros(3), omega_d_frd=omega).torque_frd, 0.0, atol=TORQUE_ATOL)
    default = c.update(q, omega, q, np.zeros(3)).torque_frd
    explicit_zero = c.update(q, omega, q, np.zeros(3), omega_d_frd=np.zeros(3)).torque_frd
    np.testing.assert_array_equal(default, explicit_zero)  # omega - 0.0 is omega: bit-identical


def test_general_value_matches_equation_5():
    p = AttitudeParams()
    q_d = quat_from_euler(0.05, -0.02, 0.4)
    q = quat_from_euler(0.09, 0.03, 0.35)
    omega = np.array([0.4, -0.3, 0.1])
    tau_hat = np.array([0.2, -0.1, 0.05])
    res = AttitudeController(p).update(q, omega, q_d, tau_hat)
    q_e = quat_error(q_d, q)
    lam, rho, m1, m2 = (np.array(v) for v in (p.lam, p.rho, p.m1, p.m2))
    expected = -np.clip(tau_hat + np.clip(lam * (omega + rho * q_e[1:]), -m1, m1), -m2, m2)
    np.testing.assert_allclose(res.torque_frd, expected, rtol=1e-12, atol=TORQUE_ATOL)


# -- saturation ---------------------------------------------------------------------------
def test_inner_saturation_limits_feedback_and_sets_flags():
    p = AttitudeParams(m1=(0.5, 0.6, 0.1), m2=(3.0, 3.0, 0.3))
    q_d = np.array([1.0, 0.0, 0.0, 0.0])
    q = quat_from_axis_angle((0.6, -0.5, 0.0), 0.8)  # large roll and pitch error, none in yaw
    omega = np.array([0.0, 0.0, 0.01])
    res = AttitudeController(p).update(q, omega, q_d, np.zeros(3))
    assert res.saturated_inner == (True, True, False)
    assert res.saturated_outer == (False, False, False)
    assert res.torque_frd[0] == pytest.approx(-0.5)
    assert res.torque_frd[1] == pytest.approx(+0.6)
    assert abs(res.torque_frd[2]) < 0.1


def test_outer_saturation_limits_total_torque():
    p = AttitudeParams()
    q = quat_from_euler(0.0, 0.0, 0.0)
    tau_hat = np.array([5.0, -1.5, -0.5])  # x and z beyond M2, y inside
    res = AttitudeController(p).update(q, np.zeros(3), q, tau_hat)
    assert res.saturated_outer == (True, False, True)
    assert res.saturated_inner == (False, False, False)
    np.testing.assert_allclose(res.torque_frd, (-p.m2[0], 1.5, p.m2[2]))
    # feedback saturated at M1 and an estimate pushing the same way: clipped at M2 exactly
    q_err = quat_from_euler(1.0, 0.0, 0.0)
    res = AttitudeController(p).update(q_err, np.zeros(3), q, np.array([2.0, 0.0, 0.0]))
    assert res.saturated_inner[0] and res.saturated_outer[0]
    assert res.torque_frd[0] == -p.m2[0]  # clamped: copysign returns M2 itself, exact


def test_default_limits_fit_the_rotors(vehicle):
    """M2 per axis is not above what the rotors of config/vehicle.yaml can produce."""
    p = AttitudeParams()
    f_max = vehicle.motor.max_thrust
    k_m = vehicle.motor.torque_coefficient
    cap = np.zeros(3)
    for r in vehicle.rotors:
        x, y, _ = r.position_frd
        column = (-y, x, r.spin * k_m)  # torque per newton of rotor thrust
        cap += np.maximum(column, 0.0) * f_max
    assert np.all(np.array(p.m2) <= cap), (p.m2, cap)
    assert np.all(np.array(p.m1) < np.array(p.m2))
    assert cap[0] == pytest.approx(2 * 0.159 * f_max)


# -- short way, estimate cancellation ---------------------------------------------------------
def test_short_way_q_and_minus_q_give_the_same_torque():
    c = AttitudeController()
    q_d = quat_from_euler(0.1, 0.2, 3.0)
    q = quat_from_euler(-0.4, 0.3, -3.0)  # yaw error across +-pi
    omega = np.array([0.1, 0.2, -0.3])
    tau_hat = np.array([0.1, 0.0, -0.05])
    ref = c.update(q, omega, q_d, tau_hat)
    assert ref.q_e_wxyz[0] >= 0.0
    for q_flip, q_d_flip in ((-q, q_d), (q, -q_d), (-q, -q_d)):
        res = c.update(q_flip, omega, q_d_flip, tau_hat)
        # A sign flip rounds nothing: every product and sum of q_e only changes sign, which the
        # short-way flip (w >= 0) undoes, so the result is bit-identical.
        np.testing.assert_array_equal(res.torque_frd, ref.torque_frd)
        np.testing.assert_array_equal(res.q_e_wxyz, ref.q_e_wxyz)


def test_short_way_takes_the_smaller_rotation():
    # 200 deg about +x relative to q_d is -160 deg: the law must push +x (the short way)
    q_d = np.array([1.0, 0.0, 0.0, 0.0])
    q = quat_from_axis_angle((1.0, 0.0, 0.0), math.radians(200.0))
    res = AttitudeController().update(q, np.zeros(3), q_d, np.zeros(3))
    assert res.q_e_wxyz[1] < 0.0
    assert res.torque_frd[0] > 0.0


def test_unnormalised_quaternions_are_normalised():
    c = AttitudeController()
    q_d = quat_from_euler(0.1, 0.0, 0.2)
    q = quat_from_euler(0.15, -0.05, 0.1)
    a = c.update(q, np.zeros(3), q_d, np.zeros(3))
    b = c.update(3.0 * q, np.zeros(3), 0.5 * q_d, np.zeros(3))
    np.testing.assert_allclose(a.torque_frd, b.torque_frd, atol=TORQUE_ATOL)  # 3 q rounds, then normalised


def test_estimated_torque_is_cancelled():
    c = AttitudeController()
    q = quat_from_euler(0.3, -0.2, 0.5)
    tau_hat = np.array([0.8, -0.4, 0.12])
    res = c.update(q, np.zeros(3), q, tau_hat)
    np.testing.assert_allclose(res.torque_frd, -tau_hat, atol=TORQUE_ATOL)  # q_e = 1 up to rounding


# -- invalid input -----------------------------------------------------------------------
@pytest.mark.parametrize(
    "args",
    [
        ((np.nan, 0, 0, 1), (0, 0, 0), (1, 0, 0, 0), (0, 0, 0)),
        ((1, 0, 0, 0), (0, np.inf, 0), (1, 0, 0, 0), (0, 0, 0)),
        ((1, 0, 0, 0), (0, 0, 0), (1, 0, np.nan, 0), (0, 0, 0)),
        ((1, 0, 0, 0), (0, 0, 0), (1, 0, 0, 0), (0, 0, -np.inf)),
        ((0, 0, 0, 0), (0, 0, 0), (1, 0, 0, 0), (0, 0, 0)),
        ((1, 0, 0, 0), (0, 0, 0), (0, 0, 0, 0), (0, 0, 0)),
        ((1, 0, 0), (0, 0, 0), (1, 0, 0, 0), (0, 0, 0)),
        ((1, 0, 0, 0), np.zeros((3, 1)), (1, 0, 0, 0), (0, 0, 0)),
    ],
)
def test_invalid_input_raises(args):
    with pytest.raises(ValueError):
        AttitudeController().update(*(np.array(a, dtype=float) for a in args))


def test_nan_rate_reference_raises_with_its_name():
    q = np.array([1.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="omega_d_frd"):
        AttitudeController().update(q, np.zeros(3), q, np.zeros(3), omega_d_frd=np.array([0.0, np.nan, 0.0]))


@pytest.mark.parametrize(
    "kw",
    [
        dict(lam=(0.0, 1.0, 1.0)),
        dict(rho=(1.0, -1.0, 1.0)),
        dict(m1=(4.0, 2.0, 0.2)),
        dict(m2=(3.0, 3.0)),
        dict(lam=(np.nan, 1.0, 1.0)),
    ],
)
def test_invalid_params_raise(kw):
    with pytest.raises(ValueError):
        AttitudeParams(**kw)


# -- status / reset ----------------------------------------------------------------------
def test_status_and_reset():
    c = AttitudeController()
    assert c.status().last is None and c.status().updates == 0
    q = quat_from_euler(0.1, 0.0, 0.0)
    res = c.update(q, np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(3))
    st = c.status()
    assert st.last is res and st.updates == 1
    c.reset()
    assert c.status().last is None and c.status().updates == 0


# -- config ------------------------------------------------------------------------------
def test_from_reader_reads_values_and_defaults():
    r = Reader({"lam": [0.5, 0.6, 0.4], "m2": [2.5, 2.5, 0.25]}, "ctrl.yaml", "attitude")
    p = AttitudeParams.from_reader(r)
    assert p.lam == (0.5, 0.6, 0.4)
    assert p.m2 == (2.5, 2.5, 0.25)
    assert p.rho == AttitudeParams().rho and p.m1 == AttitudeParams().m1
    assert AttitudeParams.from_reader(Reader({}, "ctrl.yaml", "attitude")) == AttitudeParams()


@pytest.mark.parametrize(
    "data, match",
    [
        ({"lamda": [1, 1, 1]}, r"ctrl.yaml: attitude: unknown key\(s\): lamda"),
        ({"rho": [1, 0, 1]}, r"attitude.rho\[1\]: must be > 0"),
        ({"m1": [1, 1]}, r"attitude.m1: must be a list of 3"),
        ({"m1": [4.0, 2.0, 0.2]}, r"attitude.m1: must be <= m2"),
        ({"lam": [1, "x", 1]}, r"attitude.lam\[1\]: must be a number"),
    ],
)
def test_from_reader_rejects_bad_keys_with_path(data, match):
    with pytest.raises(ConfigError, match=match):
        AttitudeParams.from_reader(Reader(data, "ctrl.yaml", "attitude"))


# -- closed loop on a rigid body ---------------------------------------------------------
def _cross(a, b):
    return np.array((a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]))


def _rigid_body_rhs(J, Jinv, omega, torque):
    return Jinv @ (torque - _cross(omega, J @ omega))


def test_closed_loop_converges_from_60_deg_with_disturbance_cancelled():
    """J wdot = -w x Jw + T + d with constant d and tau_hat = d: q -> q_d from 60 deg."""
    J = J_DEFAULT
    Jinv = np.linalg.inv(J)
    d = np.array([0.6, -0.4, 0.08])
    c = AttitudeController()
    q_d = quat_from_euler(0.1, -0.05, 0.8)
    axis = np.array([1.0, -2.0, 0.7])
    q = quat_mul(q_d, quat_from_axis_angle(axis, math.radians(60.0)))
    omega = np.zeros(3)
    dt, sub = 0.002, 4
    h = dt / sub
    saw_saturation = False
    angles = []
    for _ in range(int(6.0 / dt)):
        res = c.update(q, omega, q_d, d)
        saw_saturation |= any(res.saturated_inner)
        torque = res.torque_frd + d
        for _ in range(sub):  # RK2 (midpoint) on omega, exact exponential map on q
            k1 = _rigid_body_rhs(J, Jinv, omega, torque)
            k2 = _rigid_body_rhs(J, Jinv, omega + 0.5 * h * k1, torque)
            q = quat_integrate(q, omega + 0.5 * h * k1, h)
            omega = omega + h * k2
        q_e = quat_error(q_d, q)
        angles.append(2.0 * math.atan2(np.linalg.norm(q_e[1:]), q_e[0]))
    assert saw_saturation  # a 60 deg error saturates the feedback term
    assert angles[0] > math.radians(55.0)
    assert angles[-1] < math.radians(0.01)
    assert np.linalg.norm(omega) < 1e-4
    # and it stays close once there (no limit cycle)
    assert max(angles[-500:]) < math.radians(0.05)


def _closed_loop_jacobian(J, params, d, q_d):
    """Numerical Jacobian of (delta_theta, omega) -> (delta_theta_dot, omega_dot) at q = q_d."""
    c = AttitudeController(params)
    Jinv = np.linalg.inv(J)

    def f(x):
        q = quat_mul(q_d, quat_from_axis_angle(x[:3], np.linalg.norm(x[:3])))
        omega = x[3:]
        torque = c.update(q, omega, q_d, d).torque_frd + d
        return np.concatenate((omega, _rigid_body_rhs(J, Jinv, omega, torque)))

    eps = 1e-7
    A = np.zeros((6, 6))
    for i in range(6):
        dx = np.zeros(6)
        dx[i] = eps
        A[:, i] = (f(dx) - f(-dx)) / (2 * eps)
    return A


def test_linearised_closed_loop_is_stable_with_documented_tuning():
    p = AttitudeParams()
    d = np.array([0.5, -0.3, 0.05])
    A = _closed_loop_jacobian(J_DEFAULT, p, d, quat_from_euler(0.2, 0.1, -1.0))
    eig = np.linalg.eigvals(A)
    assert np.all(eig.real < 0.0), eig
    # per axis J s^2 + lam s + lam rho / 2 = 0
    expected = []
    for i in range(3):
        expected.extend(np.roots([J_DEFAULT[i, i], p.lam[i], 0.5 * p.lam[i] * p.rho[i]]))
    remaining = list(eig)
    for e in expected:  # match each expected root to the nearest computed one
        k = int(np.argmin([abs(e - x) for x in remaining]))
        assert abs(remaining.pop(k) - e) < 1e-5 * abs(e), (e, eig)
    # documented tuning: roll/pitch 15-20 rad/s well damped, yaw slower
    wn = [math.sqrt(0.5 * p.lam[i] * p.rho[i] / J_DEFAULT[i, i]) for i in range(3)]
    zeta = [p.lam[i] / (2.0 * J_DEFAULT[i, i] * wn[i]) for i in range(3)]
    assert 15.0 <= wn[0] <= 20.0 and 15.0 <= wn[1] <= 20.0
    assert wn[2] < wn[0]
    assert min(zeta) >= 0.7


def test_linearised_closed_loop_stable_with_arm_inertia_and_full_tensor():
    # the arm adds ~0.014 kg m^2 to roll/pitch and some products of inertia
    J = np.array([[0.043, 0.0, 0.002], [0.0, 0.044, 0.0], [0.002, 0.0, 0.056]])
    A = _closed_loop_jacobian(J, AttitudeParams(), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
    assert np.all(np.linalg.eigvals(A).real < 0.0)
