"""uam_fc.geometry: quaternion algebra, rotations, Euler angles, Eq. 6 error, integration, sat.

Property tests (hypothesis) draw unit quaternions as normalised gaussian 4-vectors (uniform
on SO(3)), rejecting near-zero draws; fixed cases pin the conventions (Hamilton, scalar
first, body->NED, Z-Y-X Euler) against independently written formulas.
"""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from tolerances import ulps

from uam_fc.geometry import (
    quat_conj,
    quat_error,
    quat_from_axis_angle,
    quat_from_euler,
    quat_integrate,
    quat_inv,
    quat_mul,
    quat_normalize,
    quat_rotate,
    quat_rotate_inv,
    quat_to_euler,
    quat_to_rotmat,
    rotmat_to_quat,
    rpy_to_rotmat,
    sat,
    skew,
)

PROP = settings(max_examples=200, deadline=None)
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])

# Unit quaternions and rotation matrices have entries of magnitude <= 1. One operation on them
# (a product, an inverse, a normalisation, a rotation) is a handful of roundings; comparing two
# routes of two or three operations allows twice that. Vectors are rotated with errors relative
# to their length (>= 1 here so hypothesis' subnormal draws get an absolute floor).
ONE_OP = ulps(16)
TWO_ROUTES = ulps(32)


def vec_atol(v, n=32):
    return ulps(n, max(float(np.linalg.norm(v)), 1.0))


_normal = NormalDist()
# A standard normal variate as the inverse CDF of a uniform draw (hypothesis can shrink it).
gaussian = st.floats(min_value=1e-9, max_value=1.0 - 1e-9).map(_normal.inv_cdf)


@st.composite
def unit_quats(draw):
    g = np.array([draw(gaussian) for _ in range(4)])
    n = float(np.linalg.norm(g))
    assume(n > 1e-3)
    return g / n


vectors = st.lists(st.floats(min_value=-10.0, max_value=10.0), min_size=3, max_size=3).map(np.array)
angles = st.floats(min_value=-math.pi, max_value=math.pi)


def same_rotation(q1, q2, atol=1e-12):
    """q and -q are the same rotation."""
    q1, q2 = np.asarray(q1), np.asarray(q2)
    return min(np.max(np.abs(q1 - q2)), np.max(np.abs(q1 + q2))) <= atol


def Rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def Ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def Rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


# ---------------------------------------------------------------------------------------
# Conventions pinned by hand
# ---------------------------------------------------------------------------------------
def test_hamilton_product_units():
    # products and sums of 0 and +-1 only: exact
    i, j, k = np.eye(4)[1], np.eye(4)[2], np.eye(4)[3]
    np.testing.assert_array_equal(quat_mul(i, j), k)  # Hamilton: ij = k (JPL would give -k)
    np.testing.assert_array_equal(quat_mul(j, k), i)
    np.testing.assert_array_equal(quat_mul(k, i), j)
    np.testing.assert_array_equal(quat_mul(i, i), -IDENTITY)
    np.testing.assert_array_equal(quat_mul(IDENTITY, j), j)


def test_rotation_is_right_handed():
    q = quat_from_axis_angle([0.0, 0.0, 1.0], math.pi / 2)  # +90 deg about z (down): yaw right
    # cos(pi/4)^2 is not 1/2 in floats: the zero components are a few roundings of 1
    np.testing.assert_allclose(quat_rotate(q, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], atol=ONE_OP)
    np.testing.assert_allclose(quat_rotate_inv(q, [0.0, 1.0, 0.0]), [1.0, 0.0, 0.0], atol=ONE_OP)
    np.testing.assert_allclose(quat_to_rotmat(q), Rz(math.pi / 2), atol=ONE_OP)


def test_euler_matches_zyx_rotation_matrices():
    for roll, pitch, yaw in [(0.3, 0.0, 0.0), (0.0, -0.4, 0.0), (0.0, 0.0, 2.0), (0.3, -0.7, 2.5), (-2.9, 1.2, -1.0)]:
        R = Rz(yaw) @ Ry(pitch) @ Rx(roll)
        # Euler -> quaternion -> matrix against a product of three matrices: two routes
        np.testing.assert_allclose(quat_to_rotmat(quat_from_euler(roll, pitch, yaw)), R, atol=TWO_ROUTES)
        np.testing.assert_allclose(rpy_to_rotmat([roll, pitch, yaw]), R, atol=TWO_ROUTES)


def test_positive_pitch_raises_the_nose():
    # FRD body, NED world: the body x axis (nose) of a +0.2 rad pitch points up (-z NED).
    nose_ned = quat_rotate(quat_from_euler(0.0, 0.2, 0.0), [1.0, 0.0, 0.0])
    # -2 sin(0.1) cos(0.1) against sin(0.2): a handful of roundings of 0.2-sized terms
    assert nose_ned[2] == pytest.approx(-math.sin(0.2), abs=ulps(16, math.sin(0.2)))


@PROP
@given(axis=vectors, angle=angles)
def test_axis_angle_matches_rodrigues(axis, angle):
    n = np.linalg.norm(axis)
    assume(n > 1e-3)
    u = axis / n
    K = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    R = np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * K @ K
    q = quat_from_axis_angle(axis, angle)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=ONE_OP)
    np.testing.assert_allclose(quat_to_rotmat(q), R, atol=TWO_ROUTES)  # against Rodrigues' formula


def test_axis_angle_zero_axis_is_identity():
    np.testing.assert_array_equal(quat_from_axis_angle([0.0, 0.0, 0.0], 1.0), IDENTITY)


@PROP
@given(v=vectors, u=vectors)
def test_skew_is_cross_product(v, u):
    np.testing.assert_allclose(skew(v) @ u, np.cross(v, u), atol=1e-12)


# ---------------------------------------------------------------------------------------
# Algebraic properties
# ---------------------------------------------------------------------------------------
@PROP
@given(q=unit_quats(), scale=st.floats(min_value=0.1, max_value=10.0))
def test_inverse(q, scale):
    np.testing.assert_allclose(quat_mul(q, quat_inv(q)), IDENTITY, atol=ONE_OP)
    np.testing.assert_allclose(quat_mul(quat_inv(q), q), IDENTITY, atol=ONE_OP)
    np.testing.assert_allclose(quat_conj(q), quat_inv(q), atol=ONE_OP)  # |q|^2 is 1 to a couple of ulp
    p = scale * q  # not unit: the inverse is conj / |q|^2
    np.testing.assert_allclose(quat_mul(p, quat_inv(p)), IDENTITY, atol=TWO_ROUTES)  # scale, invert, multiply


@PROP
@given(a=unit_quats(), b=unit_quats(), c=unit_quats())
def test_associativity(a, b, c):
    np.testing.assert_allclose(quat_mul(quat_mul(a, b), c), quat_mul(a, quat_mul(b, c)), atol=TWO_ROUTES)


@PROP
@given(q1=unit_quats(), q2=unit_quats(), v=vectors)
def test_rotation_composition(q1, q2, v):
    np.testing.assert_allclose(quat_rotate(quat_mul(q1, q2), v), quat_rotate(q1, quat_rotate(q2, v)), atol=vec_atol(v))


@PROP
@given(q=unit_quats())
def test_rotmat_is_proper_orthonormal(q):
    R = quat_to_rotmat(q)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=TWO_ROUTES)  # entries a few ulp off, then 3-term sums
    assert np.linalg.det(R) == pytest.approx(1.0, abs=ulps(64))  # LAPACK's LU of a cond-1 matrix


@PROP
@given(q=unit_quats())
def test_rotmat_to_quat_round_trip(q):
    back = rotmat_to_quat(quat_to_rotmat(q))
    assert back[0] >= 0.0
    assert np.linalg.norm(back) == pytest.approx(1.0, abs=ONE_OP)  # normalised
    assert same_rotation(back, q, atol=TWO_ROUTES)  # to a matrix, Shepperd, normalise


def test_rotmat_to_quat_all_shepperd_branches():
    # trace > 0 and each of the three largest-diagonal branches (rotations near pi about x, y, z)
    for axis in ([0.3, -0.2, 0.9], [1.0, 0.1, 0.05], [0.1, 1.0, -0.05], [0.05, -0.1, 1.0]):
        for angle in (0.4, 3.1, math.pi):
            q = quat_from_axis_angle(axis, angle)
            assert same_rotation(rotmat_to_quat(quat_to_rotmat(q)), q, atol=TWO_ROUTES)


@PROP
@given(q=unit_quats(), v=vectors)
def test_rotate_matches_matrix(q, v):
    R = quat_to_rotmat(q)
    np.testing.assert_allclose(quat_rotate(q, v), R @ v, atol=vec_atol(v))
    np.testing.assert_allclose(quat_rotate_inv(q, v), R.T @ v, atol=vec_atol(v))


@PROP
@given(
    roll=angles,
    pitch=st.floats(min_value=-math.pi / 2 + 0.01, max_value=math.pi / 2 - 0.01),
    yaw=angles,
)
def test_euler_round_trip_away_from_gimbal_lock(roll, pitch, yaw):
    r, p, y = quat_to_euler(quat_from_euler(roll, pitch, yaw))
    assert abs(wrap(r - roll)) < 1e-12
    assert abs(p - pitch) < 1e-12
    assert abs(wrap(y - yaw)) < 1e-12


@PROP
@given(q=unit_quats())
def test_quat_to_euler_to_quat(q):
    r, p, y = quat_to_euler(q)
    assume(abs(p) < math.pi / 2 - 0.01)
    assert -math.pi <= r <= math.pi and -math.pi <= y <= math.pi
    assert same_rotation(quat_from_euler(r, p, y), q, atol=1e-12)


@pytest.mark.parametrize("pitch", [math.pi / 2, -math.pi / 2])
def test_euler_at_gimbal_lock_gives_the_right_rotation(pitch):
    q = quat_from_euler(0.3, pitch, -0.5)
    r, p, y = quat_to_euler(q)
    assert p == pytest.approx(pitch, abs=1e-7)
    # pitch is only known to ~sqrt(eps) there, hence 1e-7 on the matrix
    np.testing.assert_allclose(quat_to_rotmat(quat_from_euler(r, p, y)), quat_to_rotmat(q), atol=1e-7)


# ---------------------------------------------------------------------------------------
# Eq. 6 attitude error
# ---------------------------------------------------------------------------------------
@PROP
@given(q=unit_quats())
def test_quat_error_of_equal_attitudes_is_identity(q):
    # conj(q) q: the vector part cancels in an order that may leave a rounding of 1
    np.testing.assert_allclose(quat_error(q, q), IDENTITY, atol=ONE_OP)
    np.testing.assert_allclose(quat_error(q, -q), IDENTITY, atol=ONE_OP)  # same attitude, other sign


@PROP
@given(q_d=unit_quats(), q=unit_quats())
def test_quat_error_short_way_and_composition(q_d, q):
    q_e = quat_error(q_d, q)
    assert q_e[0] >= 0.0
    assert np.linalg.norm(q_e) == pytest.approx(1.0, abs=ONE_OP)
    assert same_rotation(quat_mul(q_d, q_e), q, atol=TWO_ROUTES)  # q_d (q_d^-1 q): two products


def test_quat_error_direction():
    # Actual attitude rolled +0.1 rad from desired: the error's vector part points along +x.
    q_d = quat_from_euler(0.0, 0.2, 1.0)
    q = quat_mul(q_d, quat_from_axis_angle([1.0, 0.0, 0.0], 0.1))
    # q_d^-1 (q_d dq) against dq: two products
    np.testing.assert_allclose(quat_error(q_d, q), [math.cos(0.05), math.sin(0.05), 0.0, 0.0], atol=TWO_ROUTES)
    # and the short way: a 350 deg "error" is -10 deg
    q = quat_mul(q_d, quat_from_axis_angle([0.0, 0.0, 1.0], math.radians(350)))
    e = quat_error(q_d, q)
    np.testing.assert_allclose(e, [math.cos(math.radians(5)), 0.0, 0.0, -math.sin(math.radians(5))], atol=TWO_ROUTES)


# ---------------------------------------------------------------------------------------
# Integration
# ---------------------------------------------------------------------------------------
@PROP
@given(
    q0=unit_quats(),
    omega=st.lists(st.floats(min_value=-6.0, max_value=6.0), min_size=3, max_size=3).map(np.array),
    n=st.integers(min_value=1, max_value=50),
    dt=st.floats(min_value=1e-4, max_value=0.02),
)
def test_quat_integrate_constant_rate(q0, omega, n, dt):
    q = q0
    for _ in range(n):
        q = quat_integrate(q, omega, dt)
    rate = float(np.linalg.norm(omega))
    # body rate constant: q(t) = q0 * exp(omega t / 2)
    expected = quat_mul(q0, quat_from_axis_angle(omega, rate * dt * n))
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=ONE_OP)  # renormalised every step
    assert q[0] >= 0.0
    # exact on the manifold for a constant rate, so only rounding: a product and a
    # renormalisation per step (a few ulp), adding up over the n steps, and the reference's own
    assert same_rotation(q, expected, atol=ulps(8 * (n + 1)))


def test_quat_integrate_zero_and_tiny_rate():
    q0 = quat_from_euler(0.1, -0.2, 0.3)
    # q0 * (1, 0, 0, 0) is exact; renormalising the already unit q0 may move it by an ulp or two
    np.testing.assert_allclose(quat_integrate(q0, [0.0, 0.0, 0.0], 0.01), q0, rtol=0, atol=ulps(4))
    # Rates with rate * dt < 1e-12 take the first-order step: exact to O(angle^2), so both
    # sides agree to their rounding (one product, plus the integrator's renormalisation). At
    # 1e-13 rad/s the rotation (4e-16) is below a unit quaternion's resolution; at 1e-10 rad/s
    # it is 4e-13, far above the bound, so the step is seen to rotate.
    for scale in (1e-13, 1e-10):
        w = scale * np.array([1.0, -2.0, 3.0])
        expected = quat_mul(q0, quat_from_axis_angle(w, float(np.linalg.norm(w)) * 0.002))
        assert same_rotation(quat_integrate(q0, w, 0.002), expected, atol=ulps(4))


def test_quat_integrate_does_not_modify_input():
    q0 = np.array(quat_from_euler(0.1, 0.2, 0.3))
    before = q0.copy()
    quat_integrate(q0, [1.0, 2.0, 3.0], 0.01)
    np.testing.assert_array_equal(q0, before)


# ---------------------------------------------------------------------------------------
# Normalisation, invalid input
# ---------------------------------------------------------------------------------------
@PROP
@given(q=unit_quats(), scale=st.floats(min_value=1e-3, max_value=1e3))
def test_normalize(q, scale):
    n = quat_normalize(scale * q)
    assert np.linalg.norm(n) == pytest.approx(1.0, abs=ONE_OP)
    assert n[0] >= 0.0
    assert same_rotation(n, q, atol=ONE_OP)  # q is unit to a couple of ulp; scaling and normalising round


@pytest.mark.parametrize("bad", [[0.0, 0.0, 0.0, 0.0], [math.nan, 0.0, 0.0, 1.0], [math.inf, 0.0, 0.0, 0.0]])
def test_zero_or_non_finite_quaternion_rejected(bad):
    with pytest.raises(ValueError):
        quat_normalize(bad)
    with pytest.raises(ValueError):
        quat_inv(bad)


# ---------------------------------------------------------------------------------------
# sat
# ---------------------------------------------------------------------------------------
def test_sat_scalars():
    assert sat(0.5, 1.0) == 0.5
    assert sat(2.0, 1.0) == 1.0
    assert sat(-3.0, 1.0) == -1.0
    assert sat(-1.0, 1.0) == -1.0
    assert sat(0.3, 0.0) == 0.0
    assert isinstance(sat(2, 1), float)


def test_sat_arrays():
    x = np.array([-3.0, -0.5, 0.0, 0.5, 3.0])
    np.testing.assert_array_equal(sat(x, 1.0), [-1.0, -0.5, 0.0, 0.5, 1.0])
    # per-element limits, as the nested saturations of Eq. 5 use
    np.testing.assert_array_equal(sat([2.0, -2.0, 0.1], [1.0, 0.5, 0.2]), [1.0, -0.5, 0.1])
    out = sat(x, 1.0)
    assert isinstance(out, np.ndarray) and out.shape == (5,)
    np.testing.assert_array_equal(x, [-3.0, -0.5, 0.0, 0.5, 3.0])  # input untouched


@PROP
@given(x=vectors, limit=st.floats(min_value=0.0, max_value=20.0))
def test_sat_properties(x, limit):
    y = sat(x, limit)
    assert np.all(np.abs(y) <= limit)
    inside = np.abs(x) <= limit
    np.testing.assert_array_equal(y[inside], x[inside])
    np.testing.assert_array_equal(y[~inside], np.sign(x[~inside]) * limit)
    for xi, yi in zip(x, y):
        assert sat(float(xi), limit) == yi
