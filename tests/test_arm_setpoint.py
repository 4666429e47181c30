"""The arm setpoint law on its own: IK with workspace edges, rate and acceleration limits,
velocity feedforward and the joint trim, checked against Pinocchio's kinematics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uam_fc.control.arm_setpoint import ArmSetpoint
from uam_fc.control.params import load_controller
from uam_fc.model.arm import Arm
from uam_fc.vectors import same_floats

from refmodels import pinocchio_model

pin = pytest.importorskip("pinocchio")

EYE9 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


@pytest.fixture(scope="module")
def arm(vehicle):
    return Arm(vehicle.arm)


@pytest.fixture(scope="module")
def pin_tool(vehicle):
    """The tool point (FRD, from the CoM) of joint angles, by Pinocchio."""
    model, tool = pinocchio_model(vehicle, floating=False)
    data = model.createData()

    def fk(q):
        pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
        return data.oMf[tool].translation.copy()

    return fk


def _law(arm, **arm_params):
    import dataclasses

    cp = load_controller()
    return ArmSetpoint(arm, dataclasses.replace(cp.arm, **arm_params))


def _fly(law, target, v=(0.0, 0.0, 0.0), q0=(0.0, -0.8, 1.2), n=300, dt=0.01):
    out = None
    for k in range(n):
        out = law.update(target, v, np.array(q0), k * dt, EYE9, None, dt)
    return out


def test_a_reachable_target_is_reached_as_pinocchio_places_the_tool(arm, pin_tool):
    law = _law(arm, joint_trim_rate=0.0)
    target = (0.18, 0.03, 0.27)
    q_cmd, qdot = _fly(law, target)
    assert not law.ik_limited
    np.testing.assert_allclose(pin_tool(q_cmd), target, atol=1e-9)
    assert qdot == [0.0, 0.0, 0.0]  # at rest on the goal: the feedforward of a still target


def test_steps_respect_the_joint_speed_and_the_reference_acceleration(arm):
    law = _law(arm, joint_trim_rate=0.0)
    p = law.params
    dt = 0.01
    prev = None
    for k in range(60):
        q_cmd, qdot = law.update((0.1, -0.1, 0.3), (0.0, 0.0, 0.0), np.array((0.0, -0.8, 1.2)), k * dt, EYE9, None, dt)
        if prev is not None:
            assert max(abs(a - b) for a, b in zip(q_cmd, prev)) <= p.max_joint_speed * dt * (1 + 1e-12)
        assert max(abs(v) for v in qdot) <= p.max_joint_speed * (1 + 1e-12)
        assert max(abs(a) for a in law.qddot_ref) <= p.max_joint_accel
        prev = q_cmd


def test_a_target_out_of_reach_is_pulled_towards_the_shoulder(arm, pin_tool):
    law = _law(arm, joint_trim_rate=0.0)
    target = np.array((1.2, 0.4, 0.5))
    q_cmd, _ = _fly(law, tuple(target))
    assert law.ik_limited
    s = np.asarray(law.shoulder_frd)
    tool = pin_tool(q_cmd)
    # on the ray from the shoulder to the target, within the reach less the margin
    u = (target - s) / np.linalg.norm(target - s)
    off_ray = (tool - s) - ((tool - s) @ u) * u
    assert np.linalg.norm(off_ray) < 1e-6
    assert np.linalg.norm(tool - s) <= law.reach * (1 - law.params.workspace_margin) + 1e-9


def test_a_moving_target_gets_the_joint_rates_that_move_the_tool(arm, pin_tool):
    """Once on the goal, the joint rates are J^-1 v: checked by differencing Pinocchio's tool
    position along them."""
    law = _law(arm, joint_trim_rate=0.0)
    target, v = (0.18, 0.0, 0.27), (0.02, 0.01, -0.015)
    q_cmd, qdot = _fly(law, target, v)
    h = 1e-6
    tool_rate = (
        pin_tool(np.asarray(q_cmd) + h * np.asarray(qdot)) - pin_tool(np.asarray(q_cmd) - h * np.asarray(qdot))
    ) / (2 * h)
    np.testing.assert_allclose(tool_rate, v, atol=1e-7)


def test_the_trim_integrates_the_servo_miss_once_per_sample(arm):
    law = _law(arm, joint_trim_rate=2.0, joint_trim_max=0.15)
    target = (0.18, 0.0, 0.27)
    q_meas = np.array((0.0, -0.8, 1.2))
    for k in range(200):  # perfect servos: each sample is the last command, nothing missed
        q_cmd, _ = law.update(target, (0.0, 0.0, 0.0), q_meas, k * 0.01, EYE9, None, 0.01)
        q_meas = np.array(q_cmd)
    assert law.trim.trim == [0.0, 0.0, 0.0]
    q_goal = list(law.q_sp)
    sag = np.array(q_goal) - np.array((0.0, 0.01, 0.0))  # joint 2 sags 0.01 rad
    for k in range(100):
        law.update(target, (0.0, 0.0, 0.0), sag, 10.0 + k * 0.01, EYE9, None, 0.01)
    once = list(law.trim.trim)
    assert once[1] == pytest.approx(100 * 2.0 * 0.01 * 0.01, rel=1e-9) and once[0] == once[2] == 0.0
    for _ in range(20):  # the same (stale) sample again: nothing new to integrate
        law.update(target, (0.0, 0.0, 0.0), sag, 10.99, EYE9, None, 0.01)
    assert law.trim.trim == once


def test_servo_miss_leaves_out_the_plane_normal_while_pressing(arm):
    law = _law(arm)
    q_meas = np.array((0.1, -0.6, 0.9))
    law.q_sp = [0.11, -0.59, 0.915]
    n = np.array((0.0, 0.6, -0.8))
    free = law.servo_miss(q_meas, EYE9, None)
    pressing = law.servo_miss(q_meas, EYE9, n)
    np.testing.assert_array_equal(free, np.array(law.q_sp) - q_meas)
    J = np.array(arm.jacobian_tuple(q_meas)).reshape(3, 3)
    dp_free, dp_press = J @ np.array(free), J @ np.array(pressing)
    assert abs(dp_press @ n) < 1e-12  # nothing along the normal
    np.testing.assert_allclose(dp_press, dp_free - (dp_free @ n) * n, rtol=0, atol=1e-12)


def test_ik_memo_reuses_only_identical_inputs(arm):
    law = _law(arm)
    assert same_floats((0.1, 0.0), (0.1, 0.0)) and not same_floats((0.1, 0.0), (0.1, -0.0))
    assert not same_floats((math.nan,), (math.nan,)) and not same_floats((0.1,), (math.nextafter(0.1, 1.0),))
    seed = (0.0, -0.8, 1.2)
    targets = [
        (0.2, 0.0, 0.25),
        (0.2, 0.0, 0.25),
        (0.2, -0.0, 0.25),
        (-0.2, -0.0, 0.25),
        (-0.2, 0.0, 0.25),
        (0.9, 0.0, 0.3),
        (0.9, 0.0, 0.3),
        (0.2, 0.0, 0.25),
    ]
    for target in targets:
        got = law.solve_ik(target, list(seed))
        assert got == _law(arm).solve_ik(tuple(target), seed)  # a fresh law: no memo
    assert law.solve_ik((0.9, 0.0, 0.3), seed)[1] is True  # pulled into the workspace
