"""uam_fc.model.arm: forward kinematics, Jacobian, analytic inverse kinematics (branches,
workspace and joint-limit rejection) and the sign of the arm's static wrench on the vehicle.

The comparison of the full moving-base RNEA against Pinocchio is in test_rnea_pinocchio.py.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from tolerances import ulps

from uam_fc.model.arm import Arm, Unreachable

TWO_PI = 2.0 * math.pi


@pytest.fixture(scope="module")
def fk_atol(arm):
    """Forward kinematics is three DH transforms of libm sin/cos: a handful of roundings per
    component, each of at most the arm's reach (0.41 m from the CoM). A component expected to
    be 0 (or two routes to the same point) agrees to a few ulp of that reach."""
    return ulps(16, arm.reach_bound)


# Rotation matrices are products of three rotations with sin/cos entries: a few ulp of 1.
ROT_ATOL = ulps(16)


@pytest.fixture(scope="module")
def arm(vehicle):
    return Arm(vehicle.arm)


def random_q(arm, rng, margin=0.0):
    return rng.uniform(arm.q_min + margin, arm.q_max - margin)


def angle_diff(a, b):
    """Elementwise a - b wrapped into [-pi, pi)."""
    return (np.asarray(a) - np.asarray(b) + math.pi) % TWO_PI - math.pi


def shoulder(vehicle):
    """Joint 2/3 plane origin (shoulder): mount + d1 along the mount's z axis, FRD."""
    arm = vehicle.arm
    return np.asarray(arm.mount_position) + np.asarray(arm.R_frd_0) @ np.array([0.0, 0.0, arm.joints[0].d])


def reach(vehicle):
    return vehicle.arm.joints[2].a + float(np.linalg.norm(vehicle.arm.tool))


def other_elbow(arm, q):
    """The elbow-flipped solution with the same joint 1 (planar 2R geometry of joints 2-3)."""
    a2 = arm.params.joints[2].a
    tx, ty, _ = arm.params.tool
    l3, delta = math.hypot(tx, ty), math.atan2(ty, tx)
    t3p = q[2] + arm.params.joints[2].theta_offset + delta
    q2 = q[1] + 2.0 * math.atan2(l3 * math.sin(t3p), a2 + l3 * math.cos(t3p))
    q3 = -t3p - delta - arm.params.joints[2].theta_offset
    return np.array([q[0], angle_diff(q2, 0.0), angle_diff(q3, 0.0)])


# ---------------------------------------------------------------------------------------
# Forward kinematics and Jacobian
# ---------------------------------------------------------------------------------------
def test_fk_zero_hangs_straight_down(arm, vehicle, fk_atol):
    expected = np.asarray(vehicle.arm.mount_position) + np.array([0.0, 0.0, 0.03 + 0.3])
    np.testing.assert_allclose(arm.forward_kinematics([0.0, 0.0, 0.0]), expected, atol=fk_atol)
    np.testing.assert_allclose(expected, [0.0, 0.0, 0.41], atol=fk_atol)


def test_fk_directions(arm, vehicle, fk_atol):
    s, L = shoulder(vehicle), reach(vehicle)
    # q2 < 0 swings the arm forward (+x FRD), q2 > 0 backward
    np.testing.assert_allclose(arm.forward_kinematics([0.0, -math.pi / 2, 0.0]), s + [L, 0.0, 0.0], atol=fk_atol)
    np.testing.assert_allclose(
        arm.forward_kinematics([0.0, math.pi / 2 - 0.6, 0.0]),
        s + L * np.array([-math.sin(math.pi / 2 - 0.6), 0.0, math.cos(math.pi / 2 - 0.6)]),
        atol=fk_atol,
    )
    # q1 = +pi/2 (positive yaw about +z down) turns the forward-reaching arm to the right (+y)
    np.testing.assert_allclose(
        arm.forward_kinematics([math.pi / 2, -math.pi / 2, 0.0]), s + [0.0, L, 0.0], atol=fk_atol
    )
    # elbow: q2 = 0, q3 = -pi/2 puts the forearm forward from the elbow 0.15 below the shoulder
    a2, l3 = vehicle.arm.joints[2].a, vehicle.arm.tool[0]
    np.testing.assert_allclose(arm.forward_kinematics([0.0, 0.0, -math.pi / 2]), s + [l3, 0.0, a2], atol=fk_atol)


def test_frames_and_link_coms_at_zero(arm, vehicle, fk_atol):
    Rs, os_ = arm.frames([0.0, 0.0, 0.0])
    s = shoulder(vehicle)
    for o in os_[:2]:
        np.testing.assert_allclose(o, s, atol=fk_atol)
    np.testing.assert_allclose(os_[2], s + [0.0, 0.0, vehicle.arm.joints[2].a], atol=fk_atol)
    for R in Rs:
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=ROT_ATOL)
    np.testing.assert_allclose(Rs[0], np.eye(3), atol=ROT_ATOL)  # joint 1 about the body's down axis
    for R in Rs[1:]:
        np.testing.assert_allclose(R[:, 0], [0.0, 0.0, 1.0], atol=ROT_ATOL)  # links 2, 3 point down
        np.testing.assert_allclose(R[:, 2], [0.0, -1.0, 0.0], atol=ROT_ATOL)  # pitch axes along -y
    coms = arm.link_com_frd([0.0, 0.0, 0.0])
    np.testing.assert_allclose(coms[1], s + [0.0, 0.0, vehicle.arm.links[1].com[0]], atol=fk_atol)
    np.testing.assert_allclose(
        coms[2], s + [0.0, 0.0, vehicle.arm.joints[2].a + vehicle.arm.links[2].com[0]], atol=fk_atol
    )


def test_jacobian_matches_central_differences(arm):
    rng = np.random.default_rng(1)
    h = 1e-5
    for _ in range(150):
        q = random_q(arm, rng)
        J = arm.jacobian(q)
        J_fd = np.empty((3, 3))
        for i in range(3):
            dq = np.zeros(3)
            dq[i] = h
            J_fd[:, i] = (arm.forward_kinematics(q + dq) - arm.forward_kinematics(q - dq)) / (2.0 * h)
        np.testing.assert_allclose(J, J_fd, rtol=0.0, atol=1e-8)


# ---------------------------------------------------------------------------------------
# Inverse kinematics
# ---------------------------------------------------------------------------------------
def test_ik_round_trip(arm):
    rng = np.random.default_rng(2)
    n = 600
    worst = 0.0
    for k in range(n):
        q = random_q(arm, rng)
        p = arm.forward_kinematics(q)
        seed = None if k % 2 == 0 else random_q(arm, rng)
        q_ik = arm.inverse_kinematics(p, seed)
        assert q_ik.shape == (3,)
        assert np.all(q_ik >= arm.q_min) and np.all(q_ik <= arm.q_max), (q, q_ik)
        err = float(np.linalg.norm(arm.forward_kinematics(q_ik) - p))
        worst = max(worst, err)
        assert err <= 1e-9, (q, seed, q_ik, err)
    print(f"IK round trip: {n} targets, worst tool error {worst:.2e} m")


def test_ik_with_own_seed_returns_the_same_solution(arm):
    rng = np.random.default_rng(3)
    count = 0
    while count < 300:
        q = random_q(arm, rng, margin=0.05)
        if abs(q[2]) < 0.2:  # straight arm: the two elbow branches merge
            continue
        p = arm.forward_kinematics(q)
        if math.hypot(p[0], p[1]) < 0.02:  # near joint 1's axis joint 1 is ill-defined
            continue
        q_ik = arm.inverse_kinematics(p, q_seed=q)
        np.testing.assert_allclose(angle_diff(q_ik, q), 0.0, atol=1e-9)
        count += 1


def test_other_elbow_branch_construction(arm, fk_atol):
    q = np.array([0.4, -0.9, 1.1])
    q_b = other_elbow(arm, q)
    np.testing.assert_allclose(arm.forward_kinematics(q_b), arm.forward_kinematics(q), atol=fk_atol)
    assert q_b[2] == pytest.approx(-q[2])


def test_ik_seed_near_other_elbow_branch_picks_it(arm):
    rng = np.random.default_rng(4)
    count = 0
    while count < 200:
        q = random_q(arm, rng, margin=0.05)
        if abs(q[2]) < 0.3:
            continue
        q_b = other_elbow(arm, q)
        if np.any(q_b < arm.q_min + 0.05) or np.any(q_b > arm.q_max - 0.05):
            continue
        p = arm.forward_kinematics(q)
        if math.hypot(p[0], p[1]) < 0.02:
            continue
        seed = q_b + rng.uniform(-0.1, 0.1, 3)
        q_ik = arm.inverse_kinematics(p, q_seed=seed)
        np.testing.assert_allclose(angle_diff(q_ik, q_b), 0.0, atol=1e-9)
        # and a seed near the original branch still returns the original
        q_ik = arm.inverse_kinematics(p, q_seed=q + rng.uniform(-0.1, 0.1, 3))
        np.testing.assert_allclose(angle_diff(q_ik, q), 0.0, atol=1e-9)
        count += 1


def test_ik_on_joint1_axis_keeps_joint1_seed(arm, vehicle):
    p = shoulder(vehicle) + np.array([0.0, 0.0, 0.2])  # straight below the shoulder, elbow bent
    for q1_seed in (0.7, -2.0, 0.0):
        q = arm.inverse_kinematics(p, q_seed=[q1_seed, 0.3, 0.5])
        assert q[0] == q1_seed  # on the axis joint 1 is free: the seed is returned as given
        np.testing.assert_allclose(arm.forward_kinematics(q), p, atol=1e-12)


def test_unreachable_is_value_error():
    assert issubclass(Unreachable, ValueError)


def test_ik_beyond_reach(arm, vehicle):
    rng = np.random.default_rng(5)
    s, L = shoulder(vehicle), reach(vehicle)
    assert L == pytest.approx(0.3)
    for _ in range(100):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        with pytest.raises(Unreachable):
            arm.inverse_kinematics(s + (L + rng.uniform(1e-4, 1.0)) * u)
    with pytest.raises(Unreachable):
        arm.inverse_kinematics(s + [L + 1e-6, 0.0, 0.0])


@pytest.mark.parametrize("p", [[math.nan, 0.0, 0.3], [0.0, math.inf, 0.3], [0.1, 0.0], [[0.1, 0.0, 0.3]]])
def test_ik_invalid_input(arm, p):
    with pytest.raises(Unreachable):
        arm.inverse_kinematics(p)


def test_ik_rejects_points_reachable_only_outside_limits(arm, vehicle):
    """Above the shoulder at nearly full reach: the arm would have to point up, |q2| ~ pi,
    but q2 is limited to [-2.6, 1.2] (and joint 1 flipping by pi only mirrors q2)."""
    s = shoulder(vehicle)
    wide = Arm(
        dataclasses.replace(
            vehicle.arm,
            joints=tuple(dataclasses.replace(j, limits=(-math.pi, math.pi)) for j in vehicle.arm.joints),
        )
    )
    targets = [
        s + [0.0, 0.0, -0.2999],  # straight up, on joint 1's axis
        s + [0.02, 0.0, -0.29],  # up and slightly forward
        s + [-0.03, 0.01, -0.28],  # up and slightly back/right
    ]
    for p in targets:
        assert np.linalg.norm(p - s) < reach(vehicle)
        q_wide = wide.inverse_kinematics(p)  # in the workspace once the limits are lifted ...
        np.testing.assert_allclose(wide.forward_kinematics(q_wide), p, atol=1e-12)
        assert not (arm.q_min[1] <= q_wide[1] <= arm.q_max[1])
        with pytest.raises(Unreachable):  # ... but not within the real limits
            arm.inverse_kinematics(p)
        with pytest.raises(Unreachable):
            arm.inverse_kinematics(p, q_seed=[math.pi / 2, -2.5, 0.1])


# ---------------------------------------------------------------------------------------
# Static wrench signs (no Pinocchio)
# ---------------------------------------------------------------------------------------
HOVER = dict(omega_frd=np.zeros(3), omegadot_frd=np.zeros(3))


@pytest.fixture(scope="module")
def weight_atol(arm, vehicle):
    """(force, torque) bounds of the static RNEA: each link's weight is rotated into its frame
    and back and summed over three links, a few dozen roundings of at most the arm's weight
    (3.4 N), and of that weight times the reach for the moments."""
    w = vehicle.arm.mass * vehicle.gravity
    return ulps(32, w), ulps(32, w * arm.reach_bound)


def test_hanging_arm_pulls_vehicle_down(arm, vehicle, weight_atol):
    g = vehicle.gravity
    f_atol, t_atol = weight_atol
    res = arm.inverse_dynamics(np.zeros(3), np.zeros(3), np.zeros(3), specific_force_frd=[0.0, 0.0, -g], **HOVER)
    np.testing.assert_allclose(res.force_frd, [0.0, 0.0, vehicle.arm.mass * g], atol=f_atol)
    np.testing.assert_allclose(res.torque_frd, 0.0, atol=t_atol)
    np.testing.assert_allclose(res.tau, 0.0, atol=t_atol)  # hanging straight: no holding torque


def test_arm_reaching_forward_pitches_nose_down(arm, vehicle, weight_atol):
    g = vehicle.gravity
    f_atol, t_atol = weight_atol
    links, a2 = vehicle.arm.links, vehicle.arm.joints[2].a
    res = arm.inverse_dynamics(
        [0.0, -math.pi / 2, 0.0], np.zeros(3), np.zeros(3), specific_force_frd=[0.0, 0.0, -g], **HOVER
    )
    # Link weights (+z FRD) forward of the CoM at x_i: torque r x F = (0, -x_i m_i g, 0), i.e.
    # negative about +y = nose down. x: link 1 on the axis, link 2 CoM at its com_x, link 3 at a2 + com_x.
    moment_arm = links[1].mass * links[1].com[0] + links[2].mass * (a2 + links[2].com[0])
    assert res.torque_frd[1] < 0.0
    assert res.torque_frd[1] == pytest.approx(-g * moment_arm, rel=1e-12)
    assert abs(res.torque_frd[0]) < t_atol and abs(res.torque_frd[2]) < t_atol
    np.testing.assert_allclose(res.force_frd, [0.0, 0.0, vehicle.arm.mass * g], atol=f_atol)
    # The shoulder servo holds the same moment (about the shoulder: the shoulder is on the CoM's
    # vertical, so the moment arm is the same); elbow holds link 3 only.
    assert abs(res.tau[1]) == pytest.approx(g * moment_arm, rel=1e-12)
    assert abs(res.tau[2]) == pytest.approx(g * links[2].mass * links[2].com[0], rel=1e-12)


def test_arm_reaching_backward_pitches_nose_up(arm, vehicle):
    g = vehicle.gravity
    res = arm.inverse_dynamics([0.0, 1.0, 0.0], np.zeros(3), np.zeros(3), specific_force_frd=[0.0, 0.0, -g], **HOVER)
    assert res.torque_frd[1] > 0.0


def test_arm_reaching_right_rolls_right(arm, vehicle, weight_atol):
    # q1 = +pi/2 turns the forward-reaching arm to +y (right): weight at y > 0 -> torque
    # (y m g, 0, 0) > 0 about +x = right wing down.
    g = vehicle.gravity
    res = arm.inverse_dynamics(
        [math.pi / 2, -math.pi / 2, 0.0], np.zeros(3), np.zeros(3), specific_force_frd=[0.0, 0.0, -g], **HOVER
    )
    assert res.torque_frd[0] > 0.0
    assert abs(res.torque_frd[1]) < weight_atol[1]


def test_free_fall_has_no_static_load(arm):
    res = arm.inverse_dynamics([0.3, -1.0, 0.7], np.zeros(3), np.zeros(3), specific_force_frd=np.zeros(3), **HOVER)
    # no motion, no specific force, no tip wrench: every RNEA term is a product with 0.0: exact
    np.testing.assert_array_equal(res.tau, 0.0)
    np.testing.assert_array_equal(res.force_frd, 0.0)
    np.testing.assert_array_equal(res.torque_frd, 0.0)


def test_tip_force_reaction(arm, vehicle):
    # In free fall, still arm: an environment force f on the tool is passed to the vehicle as f,
    # with the torque p_tool x f about the CoM.
    q = np.array([0.3, -1.0, 0.7])
    f = np.array([1.0, -2.0, 0.5])
    res = arm.inverse_dynamics(q, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), f_tip_frd=f)
    # f is rotated into the link frames and back (RNEA) against FK and Jacobian products:
    # a few dozen roundings of |f| and of |f| times the reach
    f_norm = float(np.linalg.norm(f))
    m_atol = ulps(32, f_norm * arm.reach_bound)
    np.testing.assert_allclose(res.force_frd, f, atol=ulps(32, f_norm))
    np.testing.assert_allclose(res.torque_frd, np.cross(arm.forward_kinematics(q), f), atol=m_atol)
    # joint torques balance the tip force through the Jacobian: tau = -J^T f
    np.testing.assert_allclose(res.tau, -arm.jacobian(q).T @ f, atol=m_atol)
