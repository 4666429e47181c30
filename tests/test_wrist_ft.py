"""Wrist force sensor handling (uam_fc.control.wrist_ft): tool load against an independent
RNEA, the free-air tare in the sensor frame, bias tracking while pressing, the switches, and
bad readings still caught on the raw sensor value."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from tolerances import ulps

from uam_fc.control.params import load_controller
from uam_fc.control.wrist_ft import WristFt, WristFtParams
from uam_fc.flight_controller import FlightController, Setpoints
from uam_fc.geometry import rotmat9
from uam_fc.messages import ArmState, ContactSetpoint, ContactTask, EndEffectorSetpoint, ImuSample, VehicleState
from uam_fc.model.arm import Arm

G = 9.81


def _sensor_R(arm: Arm, q) -> np.ndarray:
    return arm.frames(q)[0][2]  # R_frd_3: the sensor's axes are frame 3's


def _load_body_frame(arm: Arm, c3, m, q, qdot, qddot, omega, omegadot, sf) -> np.ndarray:
    """``m (g - a_c)`` written out in the body frame (the module docstring's formula), from
    the arm's frames only: ``a_c - g = s + omegadot x r + omega x (omega x r) + 2 omega x r' +
    r''`` with ``r'``, ``r''`` the tool CoM's motion from the joints (revolute about z_j at o_j)."""
    Rs, os = arm.frames(q)
    zs = [R[:, 2] for R in Rs]
    r = os[2] + Rs[2] @ c3
    W = [np.zeros(3)]  # W[j]: the body-relative rate of the frame before joint j
    for j in range(3):
        W.append(W[-1] + qdot[j] * zs[j])
    od = [sum((qdot[k] * np.cross(zs[k], os[j] - os[k]) for k in range(j)), np.zeros(3)) for j in range(3)]
    rd = sum(qdot[j] * np.cross(zs[j], r - os[j]) for j in range(3))
    rdd = sum(
        qddot[j] * np.cross(zs[j], r - os[j])
        + qdot[j] * (np.cross(np.cross(W[j], zs[j]), r - os[j]) + np.cross(zs[j], rd - od[j]))
        for j in range(3)
    )
    a = sf + np.cross(omegadot, r) + np.cross(omega, np.cross(omega, r)) + 2.0 * np.cross(omega, rd) + rdd
    return -m * a


def test_tool_load_is_the_body_frame_formula(vehicle):
    arm = Arm(vehicle.arm)
    w = vehicle.arm.wrist
    ft = WristFt(WristFtParams(), w, arm)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-1.0, 1.0, 3)
        qdot, qddot = rng.normal(0.0, 1.5, 3), rng.normal(0.0, 10.0, 3)
        omega, omegadot = rng.normal(0.0, 1.0, 3), rng.normal(0.0, 5.0, 3)
        sf = np.array((0.0, 0.0, -G)) + rng.normal(0.0, 2.0, 3)
        load, R3 = ft.tool_load(q, qdot, qddot, omega, omegadot, sf)
        want = _load_body_frame(arm, np.asarray(w.tool_com), w.tool_mass, q, qdot, qddot, omega, omegadot, sf)
        # two recursions (link frames vs body-frame sums), some hundred flops each on terms up to
        # m (|s| + |omegadot| r + ...) ~ 1 N
        np.testing.assert_allclose(load, want, rtol=0.0, atol=ulps(512, 1.0))
        np.testing.assert_allclose(np.reshape(R3, (3, 3)), _sensor_R(arm, q), rtol=0.0, atol=ulps(8, 1.0))


def test_tool_load_hovering_still_is_the_tool_weight_down(vehicle):
    arm = Arm(vehicle.arm)
    ft = WristFt(WristFtParams(), vehicle.arm.wrist, arm)
    load, _ = ft.tool_load((0.3, -0.4, 0.5), (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, (0.0, 0.0, -G))
    m = vehicle.arm.wrist.tool_mass
    # -m s with s = (0, 0, -g): the products are exact zeros but for m g
    assert load == (pytest.approx(0.0, abs=ulps(4, m * G)), pytest.approx(0.0, abs=ulps(4, m * G)), m * G)


def _feed_free(ft, arm, q, b_sensor, f_env_frd, rng, t0, n, *, step=0, pressing=False, in_contact=False, noise=0.02):
    """``n`` readings at 100 Hz of a still vehicle hovering level, joints at ``q``."""
    out = None
    R3 = _sensor_R(arm, q)
    m = ft.tool_mass
    for k in range(n):
        f = np.array((0.0, 0.0, m * G)) + R3 @ b_sensor + f_env_frd + rng.normal(0.0, noise, 3)
        out = ft.update(
            t0 + 0.01 * k,
            f,
            q,
            (0.0,) * 3,
            (0.0,) * 3,
            (0.0,) * 3,
            (0.0, 0.0, -G),
            force_ok=True,
            step=step,
            pressing=pressing,
            in_contact=in_contact,
            dt=0.01,
        )
    return out


def test_tare_recovers_the_bias_in_the_sensor_frame_and_stays_right_when_the_joints_move(vehicle):
    arm = Arm(vehicle.arm)
    ft = WristFt(WristFtParams(), vehicle.arm.wrist, arm)
    rng = np.random.default_rng(1)
    b = np.array((0.3, -0.25, 0.4))
    q0 = (0.0, 0.3, 0.6)
    _feed_free(ft, arm, q0, b, np.zeros(3), rng, 0.0, 150)  # 1.5 s free air, a contact step armed
    st = ft.status()
    assert st.tared and st.tare_blocks == 5  # 0.5 s window of 0.1 s blocks
    # 0.02 N noise over 50 samples: 3 mN std
    np.testing.assert_allclose(st.bias_sensor, b, atol=0.015)
    # pressing now, joints elsewhere: the bias turns with the sensor, the tare is held
    q1 = (0.4, -0.2, 1.1)
    f_env = np.array((0.1, -0.2, -2.0))
    out = _feed_free(ft, arm, q1, b, f_env, rng, 1.5, 30, pressing=True, in_contact=True, noise=0.0)
    np.testing.assert_allclose(out, f_env, atol=0.015)
    np.testing.assert_allclose(ft.status().bias_sensor, st.bias_sensor, rtol=0.0, atol=0.0)  # held exactly
    # uncompensated the same reading is off by the rotated bias and the weight
    raw_err = np.linalg.norm(_sensor_R(arm, q1) @ b + (0.0, 0.0, vehicle.arm.wrist.tool_mass * G))
    assert raw_err > 0.5


def test_no_tare_without_a_contact_step_nor_while_pressing_nor_from_a_bump(vehicle):
    arm = Arm(vehicle.arm)
    ft = WristFt(WristFtParams(), vehicle.arm.wrist, arm)
    rng = np.random.default_rng(2)
    b = np.array((0.3, 0.0, 0.0))
    _feed_free(ft, arm, (0.0, 0.3, 0.6), b, np.zeros(3), rng, 0.0, 100, step=None)
    assert not ft.status().tared
    _feed_free(ft, arm, (0.0, 0.3, 0.6), b, np.zeros(3), rng, 1.0, 100, pressing=True)
    assert not ft.status().tared
    # a bump of 1 N every 50 ms: every block spans more than tare_max_spread
    q = (0.0, 0.3, 0.6)
    for k in range(100):
        f = np.array((0.0, 0.0, ft.tool_mass * G)) + (1.0 if k % 5 == 0 else 0.0)
        ft.update(
            2.0 + 0.01 * k,
            f,
            q,
            (0.0,) * 3,
            (0.0,) * 3,
            (0.0,) * 3,
            (0.0, 0.0, -G),
            force_ok=True,
            step=0,
            pressing=False,
            in_contact=False,
            dt=0.01,
        )
    assert not ft.status().tared


def test_tracking_follows_a_slow_drift_while_pressing(vehicle):
    """The bias drifts 0.02 N/s along the normal for 30 s of pressing; the I&I estimate sees
    the part of the true contact force the fed-forward measurement misses (first-order lag at
    1.5 1/s). Tracking keeps the error a fraction of the untracked one."""
    arm = Arm(vehicle.arm)
    q = (0.0, 0.3, 0.6)
    R3 = _sensor_R(arm, q)
    R = rotmat9(1.0, 0.0, 0.0, 0.0)  # level
    n_ned = np.array((0.0, 0.0, -1.0))  # table facing up: the tool is pushed up
    f_true_frd = 2.0 * n_ned
    errs = {}
    for track in (False, True):
        ft = WristFt(WristFtParams(track_bias=track), vehicle.arm.wrist, arm)
        rng = np.random.default_rng(5)
        b0 = np.array((0.2, -0.1, 0.3))
        d = np.array((0.0, 0.0, 0.4))  # free-air I&I force (some model error), NED
        t = 0.0
        for _ in range(100):  # tare
            f = np.array((0.0, 0.0, ft.tool_mass * G)) + R3 @ b0 + rng.normal(0.0, 0.02, 3)
            ft.update(
                t,
                f,
                q,
                (0.0,) * 3,
                (0.0,) * 3,
                (0.0,) * 3,
                (0.0, 0.0, -G),
                force_ok=True,
                step=0,
                pressing=False,
                in_contact=False,
                d_hat_ned=d.tolist(),
                dt=0.01,
            )
            t += 0.01
        d0 = d.copy()
        f_ff = np.zeros(3)
        drift_dir = R3.T @ n_ned  # along the normal, in the sensor frame (level: FRD = NED)
        for k in range(3000):
            b = b0 + 0.02 * (0.01 * k) * drift_dir
            f = np.array((0.0, 0.0, ft.tool_mass * G)) + R3 @ b + f_true_frd + rng.normal(0.0, 0.02, 3)
            out = ft.update(
                t,
                f,
                q,
                (0.0,) * 3,
                (0.0,) * 3,
                (0.0,) * 3,
                (0.0, 0.0, -G),
                force_ok=True,
                step=0,
                pressing=True,
                in_contact=True,
                d_hat_ned=d.tolist(),
                R_ned_frd=R,
                normal_ned=n_ned.tolist(),
                f_ff_frd=f_ff.tolist(),
                dt=0.01,
            )
            f_ff += 0.5 * (np.asarray(out) - f_ff)  # the controller's 20 ms force filter
            # I&I: d_hat converges at 1.5 1/s to d0 + (true - fed forward)
            d += 1.5 * 0.01 * ((d0 + (f_true_frd - f_ff)) - d)
            t += 0.01
        errs[track] = abs(float(np.dot(np.asarray(out) - f_true_frd, n_ned)))
    assert errs[False] == pytest.approx(0.6, abs=0.05)  # the whole drift, 0.02 N/s x 30 s
    assert errs[True] < 0.3 * errs[False]  # ramp lag: 0.02 N/s / track_rate


def _fc(vehicle, **wrist_ft):
    cp = load_controller()
    cp = dataclasses.replace(cp, wrist_ft=dataclasses.replace(cp.wrist_ft, **wrist_ft))
    return FlightController(vehicle, cp)


def _tick(fc, t, f, sp, q=(0.0, 0.0, 0.0)):
    state = VehicleState(t, np.array((0.0, 0.0, -1.0)), np.zeros(3), np.array((1.0, 0.0, 0.0, 0.0)), np.zeros(3))
    imu = ImuSample(t, np.zeros(3), np.array((0.0, 0.0, -G)))
    arm = ArmState(t, np.array(q, float), np.zeros(3), np.array(f, float))
    return fc.update(t, sp, odometry=state, imu=imu, arm=arm)


def test_switches_off_pass_the_reading_through_as_today(vehicle, monkeypatch):
    fc = _fc(vehicle, compensate_tool=False, tare=False, track_bias=False)

    def _never(*a, **k):
        raise AssertionError("wrist_ft.update called with every switch off")

    monkeypatch.setattr(fc.wrist_ft, "update", _never)
    sp = Setpoints(ee=EndEffectorSetpoint(np.array((0.15, 0.0, -0.75)), np.zeros(3)))  # tool held, no plane
    f = (0.1, -0.2, 0.7)
    for k in range(500):  # 100 arm ticks: the 20 ms low-pass's remainder of the step is 0.5^100
        _tick(fc, 0.002 * k, f, sp)
    np.testing.assert_allclose(fc.f_tip_frd_filt, f, rtol=0.0, atol=ulps(16, 1.0))  # the raw reading, low-passed
    assert fc.contact_force_meas_n == pytest.approx(math.sqrt(0.1**2 + 0.2**2 + 0.7**2), abs=ulps(16, 1.0))


def test_default_controller_subtracts_the_tool_weight(vehicle):
    fc = _fc(vehicle)
    sp = Setpoints(ee=EndEffectorSetpoint(np.array((0.15, 0.0, -0.75)), np.zeros(3)))  # tool held, no plane
    m = vehicle.arm.wrist.tool_mass
    for k in range(200):  # hanging tool, its weight read, nothing else
        _tick(fc, 0.002 * k, (0.0, 0.0, m * G), sp)
    # the weight less its prediction; what is left is m_tool r'' of the setpoints' last steps onto the target
    np.testing.assert_allclose(fc.f_tip_frd_filt, 0.0, atol=1e-9)
    assert not fc.in_contact and fc.contact_force_meas_n < 1e-9


def test_bad_readings_are_still_caught_on_the_raw_value_and_teach_the_tare_nothing(vehicle):
    fc = _fc(vehicle)
    m = vehicle.arm.wrist.tool_mass
    ee = EndEffectorSetpoint(np.array((0.15, 0.0, -0.75)), np.zeros(3))
    press = Setpoints(ee=ee, contact=ContactSetpoint(np.array((0.0, 0.0, -1.0)), 1.0), task=ContactTask(0, 1.0))
    t = 0.0
    for k in range(100):  # pressing, a live reading
        _tick(fc, t, (0.0, 0.0, m * G - 1.0 + 1e-3 * k), press)
        t += 0.002
    assert not fc.force_reading_bad
    for f in ((math.nan, 0.0, 0.0), (0.0, 0.0, 0.0)):
        _tick(fc, t, f, press)
        t += 0.002
        assert fc.force_reading_bad
        k += 1
        live = (0.0, 0.0, m * G - 1.0 + 1e-3 * k)  # a new value: good again
        _tick(fc, t, live, press)
        t += 0.002
        assert not fc.force_reading_bad
    _tick(fc, t, live, press)  # the same reading bit for bit: frozen
    t += 0.002
    assert fc.force_reading_bad
    # free air with a contact step armed, the sensor dead (NaN): no tare from it
    free = Setpoints(ee=ee, task=ContactTask(1, 1.0))
    rejected = fc.rejected_samples
    for _ in range(300):
        _tick(fc, t, (math.nan,) * 3, free)
        t += 0.002
    assert fc.rejected_samples == rejected + 300
    assert not fc.wrist_ft.status().tared


def test_the_bias_is_tared_on_the_ground_and_kept_through_a_flight_without_contact(vehicle):
    # Before take-off the controller zeroes the sensor (a flight with no contact step would
    # otherwise feed the whole bias forward into both loops); it keeps that bias airborne.
    fc = _fc(vehicle)
    m = vehicle.arm.wrist.tool_mass
    bias = (0.25, -0.3, 0.2)  # FRD = sensor axes rotated; only the reading's sum matters here
    sp = Setpoints(ee=EndEffectorSetpoint(np.array((0.15, 0.0, -0.75)), np.zeros(3)))  # tool held, no plane
    f = (bias[0], bias[1], m * G + bias[2])
    for k in range(500):  # 1 s on the ground (the controller never leaves z = -1: not airborne)
        _tick(fc, 0.002 * k, f, sp)
    assert not fc.airborne and fc.wrist_ft.status().tared
    # within 5 mN of the 0.45 N bias: the load's m_tool r'' follows the joint-acceleration
    # reference of the arm's first move, while this test's joints stay where they are
    np.testing.assert_allclose(fc.f_tip_frd_filt, 0.0, atol=5e-3)
    fc.airborne = True  # taken off: no tare in flight without a contact step, the bias is kept
    for k in range(500, 700):
        _tick(fc, 0.002 * k, (f[0] + 0.5, f[1], f[2]), sp)  # a 0.5 N force on the tool in flight
    assert not fc.wrist_ft.status().tared
    np.testing.assert_allclose(fc.f_tip_frd_filt, (0.5, 0.0, 0.0), atol=5e-3)  # read, not tared away
