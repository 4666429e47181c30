"""FlightController as a whole: zero case, signs, multi-rate, bad input, ablation switches."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from uam_fc.config import load_vehicle
from uam_fc.control.ablation import apply_ablation
from uam_fc.control.params import ConfigError, controller_from_dict, load_controller
from uam_fc.flight_controller import FlightController, Setpoints
from uam_fc.geometry import quat_from_euler, quat_to_euler
from uam_fc.messages import ArmState, ImuSample, PositionSetpoint, VehicleState

from helpers import VEHICLE_YAML


@pytest.fixture()
def params():
    return load_controller()


def _state(t, p=(0.0, 0.0, -1.0), v=(0.0, 0.0, 0.0), q=(1.0, 0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0)):
    return VehicleState(t, np.array(p, float), np.array(v, float), np.array(q, float), np.array(w, float))


def _imu(t, w=(0.0, 0.0, 0.0), g=9.81):
    return ImuSample(t, np.array(w, float), np.array((0.0, 0.0, -g)))


# The wrist sensor reads the tool's weight (hovering level, the arm still: m_tool g down, FRD,
# whatever the posture), which the controller takes out (wrist_ft.compensate_tool): no contact.
_TOOL_WEIGHT_FRD = np.array((0.0, 0.0, load_vehicle(VEHICLE_YAML).arm.wrist.tool_mass * 9.81))


def _arm(t, q=(0.0, 0.0, 0.0)):
    return ArmState(t, np.array(q, float), np.zeros(3), _TOOL_WEIGHT_FRD.copy())


def _run(fc, sp, n, state_fn=_state, dt=0.002, arm_q=(0.0, 0.0, 0.0)):
    out = None
    for k in range(n):
        t = k * dt
        out = fc.update(t, sp, odometry=state_fn(t), imu=_imu(t), arm=_arm(t, arm_q))
    return out


def test_zero_error_hover_commands_equal_motors_for_the_total_weight(vehicle, params):
    fc = FlightController(vehicle, params)
    sp = Setpoints(vehicle=PositionSetpoint(np.array((0.0, 0.0, -1.0))))
    out = _run(fc, sp, 50)
    st = fc.status()
    # Arm hanging still: the feedforward carries its weight, so thrust = (m_body + m_arm) g.
    assert st.thrust_n == pytest.approx(vehicle.total_mass * vehicle.gravity, rel=1e-3)
    m = out.actuators.motors
    assert out.actuators.armed
    assert np.ptp(m) < 1e-3
    thrust_per_rotor = vehicle.motor.thrust_coefficient * (m[0] * vehicle.motor.max_speed) ** 2
    assert 4 * thrust_per_rotor == pytest.approx(st.thrust_n, rel=1e-3)
    np.testing.assert_allclose(st.q_d_wxyz, [1, 0, 0, 0], atol=1e-9)


def test_position_error_north_tilts_the_vehicle_back_south(vehicle, params):
    fc = FlightController(vehicle, params)
    # Vehicle 0.5 m north of its reference: it must accelerate south, i.e. pitch nose up
    # (positive pitch in FRD/NED tilts the thrust backwards).
    sp = Setpoints(vehicle=PositionSetpoint(np.array((0.0, 0.0, -1.0))))
    _run(fc, sp, 10, state_fn=lambda t: _state(t, p=(0.5, 0.0, -1.0)))
    roll, pitch, yaw = quat_to_euler(fc.status().q_d_wxyz)
    assert pitch > 0.05 and abs(roll) < 1e-6


def test_position_error_east_rolls_the_vehicle_left(vehicle, params):
    fc = FlightController(vehicle, params)
    sp = Setpoints(vehicle=PositionSetpoint(np.array((0.0, 0.0, -1.0))))
    _run(fc, sp, 10, state_fn=lambda t: _state(t, p=(0.0, 0.5, -1.0)))
    roll, pitch, _ = quat_to_euler(fc.status().q_d_wxyz)
    assert roll < -0.05 and abs(pitch) < 1e-6


def test_roll_error_gives_opposing_motor_differential(vehicle, params):
    fc = FlightController(vehicle, params)
    sp = Setpoints(vehicle=PositionSetpoint(np.array((0.0, 0.0, -1.0))))
    q_rolled = quat_from_euler(math.radians(10), 0.0, 0.0)  # right side down
    out = _run(fc, sp, 3, state_fn=lambda t: _state(t, q=q_rolled))
    m = out.actuators.motors
    # Rotors 1 and 4 are on the right (y > 0): they must push harder to roll back left.
    right = m[0] + m[3]
    left = m[1] + m[2]
    assert right > left


def test_outer_loop_runs_at_its_divisor(vehicle, params):
    fc = FlightController(vehicle, params)
    sp = Setpoints(vehicle=PositionSetpoint(np.array((0.0, 0.0, -1.0))))
    div = round(params.rates.inner_hz / params.rates.outer_hz)
    thrusts = []
    for k in range(3 * div):
        t = k * 0.002
        fc.update(t, sp, odometry=_state(t, p=(0.0, 0.0, -1.0 + 0.01 * k)), imu=_imu(t), arm=_arm(t))
        thrusts.append(fc.status().thrust_n)
    changes = [k for k in range(1, len(thrusts)) if thrusts[k] != thrusts[k - 1]]
    assert changes and all(k % div == 0 for k in changes)
    assert fc.setpoints_due() == (len(thrusts) % div == 0)


def test_non_finite_samples_are_dropped_and_counted(vehicle, params):
    fc = FlightController(vehicle, params)
    sp = Setpoints(vehicle=PositionSetpoint(np.array((0.0, 0.0, -1.0))))
    _run(fc, sp, 20)
    before = fc.status()
    bad = VehicleState(1.0, np.array((np.nan, 0.0, -1.0)), np.zeros(3), np.array((1.0, 0, 0, 0)), np.zeros(3))
    out = fc.update(
        1.0,
        sp,
        odometry=bad,
        imu=ImuSample(1.0, np.array((np.inf, 0, 0)), np.zeros(3)),
        arm=ArmState(1.0, np.array((np.nan, 0, 0)), np.zeros(3), np.zeros(3)),
    )
    st = fc.status()
    assert st.rejected_samples == before.rejected_samples + 3
    assert np.all(np.isfinite(out.actuators.motors))
    assert np.all(np.isfinite(st.nav_p_ned))


def test_no_estimator_features_zero_the_estimates(vehicle, params):
    p = apply_ablation(params, "pd")
    fc = FlightController(vehicle, p)
    sp = Setpoints(vehicle=PositionSetpoint(np.array((0.0, 0.0, -1.0))))
    # A constant unexplained rotation rate would make the KF estimate a torque.
    _run(fc, sp, 200, state_fn=lambda t: _state(t, p=(0.0, 0.0, -1.0 - 0.1), w=(0.05, 0.0, 0.0)))
    st = fc.status()
    assert np.all(st.tau_hat_frd == 0.0) and np.all(st.d_hat_ned == 0.0)
    assert np.all(st.tau_ff_frd == 0.0) and np.all(st.f_ff_ned == 0.0)
    # Without the arm model the position law carries the whole vehicle's weight.
    assert fc.position.params.mass == pytest.approx(vehicle.total_mass)


def test_unreachable_end_effector_target_is_pulled_into_the_workspace(vehicle, params):
    fc = FlightController(vehicle, params)
    far = np.array((1.0, 0.0, 0.3))  # 1 m forward: far outside the 0.3 m reach
    sp = Setpoints(vehicle=PositionSetpoint(np.array((0.0, 0.0, -1.0))), arm_frd=far)
    out = None
    for k in range(200):
        t = k * 0.002
        o = fc.update(t, sp, odometry=_state(t), imu=_imu(t), arm=_arm(t))
        out = o.arm or out
    st = fc.status()
    assert st.ik_limited
    assert out is not None and np.all(np.isfinite(out.q_sp))
    tool = fc.arm_model.forward_kinematics(out.q_sp)
    # Stretched towards the target, inside the reach.
    assert tool[0] > 0.2
    assert np.all(out.q_sp >= fc.arm_model.q_min - 1e-9) and np.all(out.q_sp <= fc.arm_model.q_max + 1e-9)


def test_arm_setpoints_are_rate_limited(vehicle, params):
    fc = FlightController(vehicle, params)
    sp = Setpoints(vehicle=PositionSetpoint(np.array((0.0, 0.0, -1.0))), arm_frd=np.array((0.2, 0.0, 0.25)))
    prev = None
    dt_arm = 1.0 / params.rates.arm_hz
    for k in range(100):
        t = k * 0.002
        o = fc.update(t, sp, odometry=_state(t), imu=_imu(t), arm=_arm(t))
        if o.arm is not None:
            q_sp = np.array(fc.q_sp)  # the setpoint the arm loop intends; the command adds the trim
            if prev is not None:
                assert np.max(np.abs(q_sp - prev)) <= params.arm.max_joint_speed * dt_arm * (1 + 1e-9)
            np.testing.assert_array_equal(o.arm.q_sp, np.array(fc.arm_setpoint.trim.apply(fc.q_sp)))
            assert np.max(np.abs(o.arm.q_sp - q_sp)) <= params.arm.joint_trim_max
            prev = q_sp


def test_disarmed_gives_zero_motor_commands(vehicle, params):
    fc = FlightController(vehicle, params)
    sp = Setpoints(vehicle=PositionSetpoint(np.array((0.0, 0.0, -1.0))), armed=False)
    out = _run(fc, sp, 10)
    assert not out.actuators.armed and np.all(out.actuators.motors == 0.0)


def test_controller_config_errors_name_the_key():
    with pytest.raises(ConfigError, match=r"<dict>: rates.outer_hz: must divide inner_hz"):
        controller_from_dict({"rates": {"inner_hz": 500, "outer_hz": 300}})
    with pytest.raises(ConfigError, match=r"<dict>: attitude: unknown key\(s\): lamda"):
        controller_from_dict({"attitude": {"lamda": [1, 1, 1]}})
    with pytest.raises(ConfigError, match=r"<dict>: contact.force_ki: must be >= 0"):
        controller_from_dict({"contact": {"force_ki": -1.0}})
    with pytest.raises(ConfigError, match=r"<dict>: features.torque_estimator: must be true or false"):
        controller_from_dict({"features": {"torque_estimator": "yes"}})
    with pytest.raises(ConfigError, match=r"<dict>: <top>: unknown key\(s\): gains"):
        controller_from_dict({"gains": {}})


# -- joint trim, body-fixed tool velocity, the arm feedforward's force ------------------
def test_joint_trim_integrates_a_sag_holds_in_the_normal_and_ignores_a_large_miss():
    from uam_fc.control.joint_trim import MISS_MAX_RAD, JointTrim

    trim = JointTrim(rate=2.0, max_rad=0.15)
    for _ in range(100):  # 1 s at 100 Hz of a servo sagging 0.01 rad on joint 2
        trim.update([0.0, 0.01, 0.0], 0.01)
    # trim += rate dt miss each tick (the miss held constant here): 100 x 0.02 x 0.01
    assert trim.trim[0] == 0.0 and trim.trim[2] == 0.0 and trim.trim[1] == pytest.approx(0.02, rel=1e-12)
    assert trim.apply([0.1, 0.2, 0.3]) == [0.1, 0.2 + trim.trim[1], 0.3]
    trim.update([0.0, 2 * MISS_MAX_RAD, 0.0], 0.01)  # a servo on its way (or stalled): not a sag
    assert trim.trim[1] == pytest.approx(0.02, rel=1e-12)
    for _ in range(10_000):
        trim.update([0.0, -0.04, 0.0], 0.01)
    assert trim.trim[1] == -0.15  # clamped to max_rad
    off = JointTrim(rate=0.0, max_rad=0.15)
    off.update([0.01, 0.01, 0.01], 0.01)
    assert off.trim == [0.0, 0.0, 0.0]


def test_body_fixed_tool_velocity_reaches_the_joint_rates_and_the_feedforward(vehicle, params):
    """An arm_move gives the tool's velocity with its position: the arm loop sends the joint
    rates that make it (J^-1 v) instead of zero, so the servos do not lag and the RNEA sees
    the arm's motion."""
    cp = dataclasses.replace(params, arm=dataclasses.replace(params.arm, joint_trim_rate=0.0))
    fc = FlightController(vehicle, cp)
    q = np.array((0.0, -0.8, 1.2))
    p_frd = fc.arm_model.forward_kinematics(q)
    v_frd = np.array((0.05, 0.0, -0.03))
    sp = Setpoints(vehicle=PositionSetpoint(np.array((0.0, 0.0, -1.0))), arm_frd=p_frd, arm_v_frd=v_frd)
    out = None
    for k in range(10):
        t = k * 0.002
        o = fc.update(t, sp, odometry=_state(t), imu=_imu(t), arm=_arm(t, q))
        out = o.arm or out
    J = np.array(fc.arm_model.jacobian_tuple(out.q_sp)).reshape(3, 3)
    np.testing.assert_allclose(J @ out.qdot_sp, v_frd, rtol=0, atol=1e-9)
    still = FlightController(vehicle, cp)
    for k in range(10):
        t = k * 0.002
        o = still.update(t, dataclasses.replace(sp, arm_v_frd=None), odometry=_state(t), imu=_imu(t), arm=_arm(t, q))
        out = o.arm or out
    np.testing.assert_array_equal(out.qdot_sp, np.zeros(3))


def test_arm_feedforward_force_leaves_the_rigid_arm_to_the_total_mass(vehicle, params):
    """In a level hover with the arm at rest the RNEA force on the vehicle is the arm's weight,
    which the position law carries through the total mass: the feedforward force is then ~0,
    whatever the posture (only the arm's own motion, rotation terms and the tip force stay)."""
    for q in ((0.0, 0.0, 0.0), (0.0, -0.9, 1.4)):
        fc = FlightController(vehicle, params)
        _run(fc, Setpoints(vehicle=PositionSetpoint(np.array((0.0, 0.0, -1.0)))), 60, arm_q=q)
        assert fc.position.params.mass == vehicle.total_mass
        assert np.linalg.norm(fc.f_ff_ned) < 1e-9  # the IMU says -g exactly here
        assert np.linalg.norm(fc.tau_ff_frd) > 0.0 or q == (0.0, 0.0, 0.0)  # the torque stays
