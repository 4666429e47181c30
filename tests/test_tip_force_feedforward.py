"""A tip force the wrist sensor measures is fed into both loops with the right frame and sign
(control.arm_feedforward), the position law acts on it with a phase lead it does not let the
estimator learn (control.force_lead), the I&I estimator driven by the thrust acting along the
measured attitude (position.estimator_thrust) does not mistake the attitude loop's lag for a
force, and in flight a 2 N tip force step in the mission 1 hold is rejected within 15 mm."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import yaml

from uam_fc.config import load_vehicle
from uam_fc.control.arm_feedforward import arm_wrench
from uam_fc.control.force_lead import ForceLead
from uam_fc.control.position import PositionController, PositionParams, thrust_acceleration
from uam_fc.geometry import quat_to_rotmat
from uam_fc.model.arm import Arm
from uam_sitl.runner import RunOptions, run_mission

from helpers import REPO, VEHICLE_YAML

G = 9.81
Q_YAW90 = (math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5))  # heading east: body x = NED east


@pytest.fixture(scope="module")
def arm():
    v = load_vehicle(VEHICLE_YAML)
    return Arm(v.arm), float(v.arm.mass)


def _wrench(arm, q_arm, f_tip, pressing=False, q=Q_YAW90):
    model, mass = arm
    z3 = (0.0, 0.0, 0.0)
    return arm_wrench(model, mass, q_arm, z3, z3, z3, q, (0.0, 0.0, -G), f_tip, pressing)


def test_hanging_arm_in_hover_puts_no_wrench_beyond_a_point_mass(arm):
    # The arm hangs straight below the CoM (tool at FRD (0, 0, 0.41) m): its weight is carried
    # through the total mass, so the feedforward is zero.
    tau, f = _wrench(arm, (0.0, 0.0, 0.0), None)
    assert arm[0].forward_kinematics_tuple((0.0, 0.0, 0.0)) == pytest.approx((0.0, 0.0, 0.41), abs=1e-12)
    assert tau == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)
    assert f == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_tip_force_enters_as_the_force_on_the_vehicle_in_ned_and_its_moment_about_the_com(arm):
    # Hand computation: a 2 N push on the tool along body x (FRD), the tool 0.41 m below the
    # CoM, heading east. Force on the vehicle: +2 N along body x = NED east. Moment about the
    # CoM: r x f = (0, 0, 0.41) x (2, 0, 0) = (0, 0.82, 0) N m (nose up, FRD y).
    tau, f = _wrench(arm, (0.0, 0.0, 0.0), (2.0, 0.0, 0.0))
    assert f == pytest.approx((0.0, 2.0, 0.0), abs=1e-12)
    assert tau == pytest.approx([0.0, 0.82, 0.0], abs=1e-12)
    # A push along body -z (up the arm, through the CoM): no moment, force NED up.
    tau, f = _wrench(arm, (0.0, 0.0, 0.0), (0.0, 0.0, -1.5))
    assert f == pytest.approx((0.0, 0.0, -1.5), abs=1e-12)
    assert tau == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)


def test_while_pressing_only_the_tip_forces_yaw_moment_is_left_out(arm):
    q_arm = (0.0, -0.34, -1.24)  # the mission 1 reach: tool at FRD (0.2, 0, 0.25) m
    rx, ry, rz = arm[0].forward_kinematics_tuple(q_arm)
    f_tip = (0.5, 1.0, -0.3)
    base_tau, base_f = _wrench(arm, q_arm, None)
    tau, f = _wrench(arm, q_arm, f_tip)
    moment = np.cross((rx, ry, rz), f_tip)
    assert np.subtract(tau, base_tau) == pytest.approx(moment, abs=1e-12)
    assert np.subtract(f, base_f) == pytest.approx(quat_to_rotmat(Q_YAW90) @ f_tip, abs=1e-12)
    tau_p, f_p = _wrench(arm, q_arm, f_tip, pressing=True)
    assert np.subtract(tau_p, base_tau) == pytest.approx((moment[0], moment[1], 0.0), abs=1e-12)
    assert f_p == pytest.approx(f, abs=1e-12)


# ------------------------------------------------------------------------------ the lead
def test_force_lead_step_response_is_the_discrete_washout():
    lead_s, tau, dt = 0.1, 0.03, 0.01
    fl = ForceLead(lead_s, tau, 100.0)
    assert fl.update((0.0, 0.0, 0.0), dt) == (0.0, 0.0, 0.0)  # first call: the filter starts there
    a = dt / (tau + dt)
    out = [fl.update((2.0, 0.0, 0.0), dt)[0] for _ in range(40)]
    expected = [lead_s / tau * 2.0 * (1.0 - a) ** (k + 1) for k in range(40)]
    assert out == pytest.approx(expected, rel=1e-12)
    assert out[0] == pytest.approx(5.0)  # lead/tau * 2 N * (1 - a), a = 0.25
    assert abs(out[-1]) < 1e-3  # a held force gets no lead


def test_force_lead_cap_off_switch_and_bad_input():
    fl = ForceLead(0.1, 0.03, 1.0)
    fl.update((0.0, 0.0, 0.0), 0.01)
    lx, ly, lz = fl.update((3.0, 4.0, 0.0), 0.01)
    assert math.hypot(lx, ly, lz) == pytest.approx(1.0)
    assert (lx / ly) == pytest.approx(0.75)  # capped along its own direction
    assert fl.update((math.nan, 0.0, 0.0), 0.01) == (0.0, 0.0, 0.0)
    assert fl.update((5.0, 0.0, 0.0), 0.01) == (0.0, 0.0, 0.0)  # restarted from the new input
    off = ForceLead(0.0, 0.03, 1.0)
    off.update((0.0, 0.0, 0.0), 0.01)
    assert off.update((2.0, 0.0, 0.0), 0.01) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        ForceLead(0.1, 0.0, 1.0)


def _params(**kw):
    return dataclasses.replace(PositionParams(), **kw)


def test_the_lead_shapes_the_command_and_the_estimator_only_sees_the_force():
    # Same state, a 2 N measured force stepped on: the law with the lead commands the extra
    # -lead/mass, while the estimate (driven by the thrust acting, here the hover) is equal.
    p0, z3 = (0.0, 0.0, -2.0), (0.0, 0.0, 0.0)
    a_hover = (0.0, 0.0, -G)
    res = {}
    for lead in (0.0, 0.1):
        pc = PositionController(_params(ff_lead=lead, ff_lead_tau=0.03, ff_lead_max=10.0, estimator_thrust=True))
        kw = dict(a_thrust_ned=a_hover)
        pc.update(p0, z3, p0, z3, z3, 0.0, 0.01, f_ff_ned=z3, f_lead_src_ned=z3, **kw)
        f = (2.0, 0.0, 0.0)
        r1 = pc.update(p0, z3, p0, z3, z3, 0.0, 0.01, f_ff_ned=f, f_lead_src_ned=f, **kw)
        r2 = pc.update(p0, z3, p0, z3, z3, 0.0, 0.01, f_ff_ned=f, f_lead_src_ned=f, **kw)
        res[lead] = (r1, r2, pc.status())
    (a1, a2, s0), (b1, b2, s1) = res[0.0], res[0.1]
    m = PositionParams().mass
    assert a1.acc_cmd_ned[0] == pytest.approx(-2.0 / m, abs=1e-12)
    assert b1.acc_cmd_ned[0] - a1.acc_cmd_ned[0] == pytest.approx(-5.0 / m, rel=1e-9)
    assert b2.acc_cmd_ned[0] - a2.acc_cmd_ned[0] == pytest.approx(-3.75 / m, rel=1e-9)
    assert s1.d_hat_raw_ned == pytest.approx(s0.d_hat_raw_ned, abs=1e-12)
    assert s1.omega_hat_ned == pytest.approx(s0.omega_hat_ned, abs=1e-12)


def test_no_lead_while_told_not_to_and_none_without_a_source():
    p0, z3, f = (0.0, 0.0, -2.0), (0.0, 0.0, 0.0), (2.0, 0.0, 0.0)
    out = {}
    for name, src, free in (("off", f, False), ("none", None, True), ("on", f, True)):
        pc = PositionController(_params(ff_lead=0.1))
        pc.update(p0, z3, p0, z3, z3, 0.0, 0.01, f_ff_ned=z3, f_lead_src_ned=None if src is None else z3)
        out[name] = pc.update(p0, z3, p0, z3, z3, 0.0, 0.01, f_ff_ned=f, f_lead_src_ned=src, free=free)
    m = PositionParams().mass
    assert out["off"].acc_cmd_ned[0] == pytest.approx(-2.0 / m, abs=1e-12)
    assert out["none"].acc_cmd_ned[0] == pytest.approx(-2.0 / m, abs=1e-12)
    assert out["on"].acc_cmd_ned[0] < -4.0 / m  # 2 N plus a capped lead of 3 N


def test_thrust_acceleration_is_the_thrust_along_body_minus_z():
    assert thrust_acceleration((1.0, 0.0, 0.0, 0.0), 18.0, 2.0) == pytest.approx((0.0, 0.0, -9.0))
    c, s = math.cos(0.1), math.sin(0.1)  # pitched nose up by 0.2 rad: thrust tilts backwards
    assert thrust_acceleration((c, 0.0, s, 0.0), 10.0, 1.0) == pytest.approx(
        (-10.0 * math.sin(0.2), 0.0, -10.0 * math.cos(0.2))
    )


def _lagged_hold(estimator_thrust: bool, lag_s=0.1, dt=0.01, n=300):
    """A point mass holding the origin while a known 2 N force (fed forward) steps on at
    tick 10; the thrust acceleration follows the command through a first-order lag (the
    attitude loop's). Returns the largest |d_hat| the estimator reaches (the true unknown
    force is zero) and the largest position error."""
    pc = PositionController(_params(estimator_thrust=estimator_thrust, ff_lead=0.0))
    m, g = pc.params.mass, np.array((0.0, 0.0, G))
    p, v, a_act = np.array((0.0, 0.0, -2.0)), np.zeros(3), -g.copy()
    p_d, z3 = p.copy(), np.zeros(3)
    d_max = e_max = 0.0
    for k in range(n):
        f = np.array((2.0, 0.0, 0.0)) if k >= 10 else z3
        res = pc.update(p, v, p_d, z3, z3, 0.0, dt, f_ff_ned=f, a_thrust_ned=a_act)
        d_max = max(d_max, float(np.linalg.norm(pc.status().d_hat_raw_ned)))
        for _ in range(10):  # the plant at 10x the controller rate
            h = dt / 10
            a_act = a_act + h / lag_s * (res.acc_cmd_ned - a_act)
            acc = g + a_act + f / m
            p, v = p + h * v + 0.5 * h * h * acc, v + h * acc
        e_max = max(e_max, float(np.linalg.norm(p - p_d)))
    return d_max, e_max


def test_estimator_on_the_acting_thrust_does_not_learn_the_attitude_lag_as_a_force():
    d_thrust, _ = _lagged_hold(True)
    d_cmd, _ = _lagged_hold(False)
    assert d_thrust < 0.02  # the model holds: no phantom force
    assert d_cmd > 0.25  # told the command acted at once, it learns the lag as ~0.3 N


# ------------------------------------------------------------------------------ in flight
def _tip_force_mission(tmp_path, force_ned):
    spec = yaml.safe_load((REPO / "config" / "missions" / "mission1.yaml").read_text())
    spec["mission"]["vehicle"] = str(VEHICLE_YAML)
    spec["world"]["disturbances"] = [
        {"t_start": 16.0, "t_end": 19.0, "torque_ned": [0.0, 0.0, 0.0], "force_ned": list(force_ned)}
        | {"at": "end_effector"}
    ]
    path = tmp_path / "tip_force.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def test_a_2n_tip_force_step_in_the_hold_is_rejected_within_15_mm(tmp_path):
    # 2 N north on the tool, on at 16 s and off at 19 s, in the mission 1 hold (no wind):
    # 13.9 mm with the lead (position.ff_lead 0.07 s) and the free-air estimator rate 3 1/s,
    # 11.4 mm with the lead at the 1.5 1/s rate, 21.6 mm with neither.
    path = _tip_force_mission(tmp_path, (2.0, 0.0, 0.0))
    r = run_mission(path, RunOptions(out_dir=tmp_path / "out", progress=False, write_figures=False))
    m = r.metrics
    assert m["completed"] is True and m["failures"] == []
    assert m["hold_max_deviation_m"] < 0.015
    log = np.load(r.out_dir / "log.npz")
    t = log["t"]
    on = (t > 16.1) & (t < 19.0)
    # the wrist force reaches the position law's feedforward as the force on the vehicle
    assert np.median(log["f_ff_ned"][on, 0]) == pytest.approx(2.0, abs=0.1)
    assert np.abs(np.median(log["f_ff_ned"][on, 1:], axis=0)).max() < 0.1
    # and the estimator is left with little to find: what it holds 1 s after the step
    late = (t > 17.0) & (t < 19.0)
    assert np.abs(log["d_hat_ned"][late]).max() < 0.15


def test_the_free_air_estimator_rate_switches_without_a_jump_of_the_estimate():
    # A held position error (r != 0): a tick at the contact rate, then one in free air. The
    # second tick's estimate is the one it would be without the switch (omega_hat re-based),
    # and from then on the estimate moves at the free-air rate (twice as fast here).
    p, z3, p_d = (0.02, -0.01, -2.0), (0.0, 0.0, 0.0), (0.0, 0.0, -2.0)
    runs = {}
    for name, flags in (("switch", (False, True, True)), ("stay", (False, False, False))):
        pc = PositionController(_params(estimator_rate=1.5, estimator_rate_free=3.0))
        d = []
        for free in flags:
            pc.update(p, z3, p_d, z3, z3, 0.0, 0.01, free=free)
            d.append(pc.status().d_hat_raw_ned)
        runs[name] = d
    assert runs["switch"][0] == pytest.approx(runs["stay"][0], abs=1e-12)
    assert runs["switch"][1] == pytest.approx(runs["stay"][1], abs=1e-12)
    step_switch = runs["switch"][2] - runs["switch"][1]
    step_stay = runs["stay"][2] - runs["stay"][1]
    assert step_switch == pytest.approx(2.0 * step_stay, rel=0.05)
