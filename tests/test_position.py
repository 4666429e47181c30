"""Tests of the Eq. 7 position controller with I&I force estimate (uam_fc.control.position)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tolerances import ulps

from uam_fc.config import ConfigError, Reader
from uam_fc.control.position import PositionController, PositionParams, PositionResult, _attitude_from_body_z
from uam_fc.geometry import quat_rotate, quat_to_euler, quat_to_rotmat

Z3 = np.zeros(3)
G = 9.81


def _hover(pc, p_ned, yaw=0.0, estimate=True, p_d=(0.0, 0.0, -2.0), v_ned=Z3, dt=0.01):
    return pc.update(
        np.asarray(p_ned, float), np.asarray(v_ned, float), np.asarray(p_d, float), Z3, Z3, yaw, dt, estimate=estimate
    )


def _tilt(q_wxyz) -> float:
    """Angle between body -z and NED up."""
    body_up = quat_rotate(q_wxyz, (0.0, 0.0, -1.0))
    return math.acos(max(-1.0, min(1.0, -body_up[2])))


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def simulate(
    pc, d_ned, T, dt=0.01, p0=(0.0, 0.0, -2.0), p_d=(0.0, 0.0, -2.0), estimate=True, f_ff=None, d_known=None, step=None
):
    """Point mass m p_ddot = m g + T b + d (+ d_known), the controller's thrust vector applied
    exactly (constant over each tick, integrated exactly). Returns per-tick records."""
    m = pc.params.mass
    g = np.array((0.0, 0.0, pc.params.gravity))
    p = np.array(p0, float)
    v = np.zeros(3)
    total = np.asarray(d_ned, float) + (np.zeros(3) if d_known is None else np.asarray(d_known, float))
    out = []
    for k in range(int(round(T / dt))):
        t = k * dt
        pd = np.array(p_d if step is None or t < step[0] else step[1], float)
        res = pc.update(p, v, pd, Z3, Z3, 0.0, dt, f_ff_ned=f_ff, estimate=estimate)
        thrust_ned = quat_rotate(res.q_d_wxyz, (0.0, 0.0, -res.thrust_n))
        acc = g + (thrust_ned + total) / m
        st = pc.status()
        out.append(dict(t=t, p=p.copy(), e=p - pd, res=res, d_hat_raw=st.d_hat_raw_ned, thrust_ned=thrust_ned))
        p = p + v * dt + 0.5 * acc * dt * dt
        v = v + acc * dt
    return out


# -- zero case and directions -------------------------------------------------------------
@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5])
def test_hover_without_error_gives_weight_and_level_attitude(yaw):
    pc = PositionController()
    res = _hover(pc, (0.0, 0.0, -2.0), yaw=yaw)
    assert isinstance(res, PositionResult)
    assert res.thrust_n == pytest.approx(pc.params.mass * G, rel=1e-12)
    np.testing.assert_allclose(res.acc_cmd_ned, (0.0, 0.0, -G), atol=1e-12)
    np.testing.assert_allclose(quat_to_euler(res.q_d_wxyz), (0.0, 0.0, yaw), atol=1e-12)
    # first estimating tick: omega_hat = -beta, so d_hat = -beta + beta = 0.0 exactly
    np.testing.assert_array_equal(res.d_hat_ned, 0.0)
    assert not res.tilt_limited and not res.thrust_limited


@pytest.mark.parametrize("estimate", [True, False])
def test_position_errors_give_restoring_acceleration(estimate):
    p = PositionParams()
    pc = PositionController(p)
    ex = 0.2
    res = _hover(pc, (ex, 0.0, -2.0), estimate=estimate)
    # first tick: d_hat starts at zero, so q'_x = -k_p Lambda e
    gain = p.k_p[0]
    assert res.acc_cmd_ned[0] == pytest.approx(-gain * p.lam[0] * ex, rel=1e-12)
    np.testing.assert_array_equal(res.d_hat_ned, 0.0)  # first tick (-beta + beta) or estimate off (0.0): exact
    if estimate:  # next tick, same state: d_hat = omega_hat + gamma r has moved by one Euler step
        res2 = _hover(pc, (ex, 0.0, -2.0), estimate=estimate)
        dh = -p.gamma * 0.01 * res.acc_cmd_ned[0]  # omega_hat step, with rho_x = 0 at rest
        assert res2.d_hat_ned[0] == pytest.approx(dh, rel=1e-12)
        assert res2.d_hat_ned[0] > 0.0  # pushing back towards -x, like an integral would
    roll, pitch, yaw = quat_to_euler(res.q_d_wxyz)
    assert pitch > 0.0  # nose up: thrust tilts towards -x (north error -> fly south)
    assert abs(roll) < 1e-12 and abs(yaw) < 1e-12
    # +y (east) error -> -y acceleration -> roll left (negative)
    res = _hover(PositionController(p), (0.0, 0.2, -2.0), estimate=estimate)
    assert res.acc_cmd_ned[1] < 0.0
    assert quat_to_euler(res.q_d_wxyz)[0] < 0.0
    # +z (too low, NED down) -> more thrust; too high -> less
    assert _hover(PositionController(p), (0.0, 0.0, -1.8), estimate=estimate).thrust_n > p.mass * G
    assert _hover(PositionController(p), (0.0, 0.0, -2.2), estimate=estimate).thrust_n < p.mass * G
    # velocity error is damped the same way
    # (r = e_dot and rho = Lambda e_dot both carry it)
    res = _hover(PositionController(p), (0.0, 0.0, -2.0), v_ned=(0.3, 0.0, 0.0), estimate=estimate)
    assert res.acc_cmd_ned[0] == pytest.approx(-(gain + p.lam[0]) * 0.3, rel=1e-12)


def test_desired_yaw_and_thrust_axis_are_respected_when_tilted():
    pc = PositionController()
    for yaw in np.linspace(-3.1, 3.1, 9):
        for p_ned in ((0.3, -0.2, -2.1), (-0.1, 0.4, -1.9), (0.05, 0.05, -2.0)):
            res = _hover(PositionController(pc.params), p_ned, yaw=float(yaw))
            roll, pitch, yaw_out = quat_to_euler(res.q_d_wxyz)
            assert abs(_wrap(yaw_out - yaw)) < 1e-12
            assert abs(roll) > 1e-3 or abs(pitch) > 1e-3  # really tilted
            # thrust along body -z equals the commanded thrust acceleration
            thrust_ned = quat_rotate(res.q_d_wxyz, (0.0, 0.0, -res.thrust_n))
            np.testing.assert_allclose(thrust_ned, pc.params.mass * res.acc_cmd_ned, atol=1e-12)
            assert res.q_d_wxyz[0] >= 0.0
            # Shepperd's method on body axes that are unit to a few ulp (two normalised, one
            # their cross product): never normalised again, so a few dozen roundings of 1
            assert np.linalg.norm(res.q_d_wxyz) == pytest.approx(1.0, abs=ulps(32))


def test_attitude_construction_singular_case_is_guarded():
    for yaw in (0.0, 0.9, -2.0):
        c, s = math.cos(yaw), math.sin(yaw)
        for z_b in ((-s, c, 0.0), (s, -c, 0.0)):  # body z parallel to y_c: the normal path is singular
            q = np.array(_attitude_from_body_z(*z_b, yaw))
            assert np.all(np.isfinite(q))
            assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)
            R = quat_to_rotmat(q)
            np.testing.assert_allclose(R[:, 2], z_b, atol=1e-12)
            np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
            assert np.linalg.det(R) == pytest.approx(1.0)


# -- limits -----------------------------------------------------------------------------------
def test_tilt_limit_binds_and_keeps_vertical():
    p = PositionParams()
    pc = PositionController(p)
    res = _hover(pc, (-8.0, 5.0, -2.1), yaw=0.4)
    raw = pc.status().acc_cmd_raw_ned
    assert res.tilt_limited and not res.thrust_limited
    assert _tilt(res.q_d_wxyz) == pytest.approx(p.tilt_max, abs=1e-12)
    assert res.acc_cmd_ned[2] == raw[2]  # vertical part kept: the limits return -(-a_z), exact
    # horizontal direction kept, only scaled
    h, h_raw = res.acc_cmd_ned[:2], raw[:2]
    assert np.cross(np.append(h, 0), np.append(h_raw, 0))[2] == pytest.approx(0.0, abs=1e-12)
    assert np.dot(h, h_raw) > 0 and np.linalg.norm(h) < np.linalg.norm(h_raw)


def test_thrust_max_binds_vertical_first():
    p = PositionParams()
    pc = PositionController(p)
    res = _hover(pc, (0.0, 0.0, 10.0))  # 12 m too low: wants far more than thrust_max
    assert res.thrust_limited and not res.tilt_limited
    assert res.thrust_n == pytest.approx(p.thrust_max, rel=1e-12)
    np.testing.assert_array_equal(res.acc_cmd_ned[:2], 0.0)  # vertical alone over thrust_max: set to 0.0
    # too low and off sideways: vertical kept within thrust_max, horizontal gives way
    pc = PositionController(p)
    res = _hover(pc, (1.9, 0.0, -1.09), p_d=(0.0, 0.0, -2.0))
    raw = pc.status().acc_cmd_raw_ned
    assert -raw[2] < p.thrust_max / p.mass < np.linalg.norm(raw)
    assert res.thrust_limited and not res.tilt_limited
    assert res.thrust_n == pytest.approx(p.thrust_max, rel=1e-12)
    assert res.acc_cmd_ned[2] == raw[2]  # only the horizontal part is scaled: -(-a_z), exact
    assert 0.0 < abs(res.acc_cmd_ned[0]) < abs(raw[0])


def test_thrust_min_binds_and_attitude_stays_upright():
    p = PositionParams()
    pc = PositionController(p)
    res = _hover(pc, (0.4, 0.0, -30.0))  # far too high: wants to fall faster than g
    assert pc.status().acc_cmd_raw_ned[2] > 0.0  # raw command points down
    assert res.thrust_limited
    assert res.thrust_n == pytest.approx(p.thrust_min, rel=1e-12)
    assert res.acc_cmd_ned[2] < 0.0
    assert _tilt(res.q_d_wxyz) <= p.tilt_max + 1e-12


def test_zero_thrust_min_and_fall_command_gives_zero_thrust_level_attitude():
    p = PositionParams(thrust_min=0.0)
    res = _hover(PositionController(p), (0.3, 0.0, -30.0), yaw=1.0)
    assert res.thrust_n == 0.0 and res.thrust_limited  # floor 0 and tilt bound 0 zero every component
    np.testing.assert_allclose(quat_to_euler(res.q_d_wxyz), (0.0, 0.0, 1.0), atol=1e-12)


def test_d_hat_clamp():
    p = PositionParams(d_hat_max=2.0)
    pc = PositionController(p)
    out = simulate(pc, np.array([0.0, 0.0, 6.0]), T=4.0, p0=(0.0, 0.0, -2.0))
    res = out[-1]["res"]
    assert np.linalg.norm(res.d_hat_ned) == pytest.approx(2.0, rel=1e-12)
    assert pc.status().d_hat_limited
    assert np.linalg.norm(pc.status().d_hat_raw_ned) > 2.0  # the estimator itself is not clamped


# -- estimator -----------------------------------------------------------------------------
D = np.array([1.0, -0.5, 2.0])


def test_estimate_converges_and_removes_the_position_error():
    p = PositionParams()
    pc = PositionController(p)
    rate = p.estimator_rate
    out = simulate(pc, D, T=10.0)
    k = int(round(5.0 / rate / 0.01))
    np.testing.assert_allclose(out[k]["res"].d_hat_ned, D, rtol=0.01)
    assert np.max(np.abs(out[0]["res"].d_hat_ned - D)) > 0.5  # it really started far away
    np.testing.assert_allclose(out[-1]["res"].d_hat_ned, D, rtol=1e-4)
    peak = max(np.linalg.norm(o["e"]) for o in out)
    assert peak > 0.01  # the disturbance did push the vehicle
    assert np.linalg.norm(out[-1]["e"]) < 1e-4


def test_estimate_error_obeys_z_dot_equals_minus_gamma_nu_z():
    p = PositionParams()
    rate = p.gamma / p.mass
    # at the 100 Hz default rate: the decay rate is gamma nu (explicit Euler: -ln(1 - rate dt)/dt)
    dt = 0.01
    out = simulate(PositionController(p), D, T=3.0, dt=dt)
    z = np.array([o["d_hat_raw"] for o in out]) - D  # value each tick used (before its step)
    t = np.array([o["t"] for o in out])
    np.testing.assert_array_equal(z[0], -D)  # d_hat starts at zero (-beta + beta): 0 - D is exact
    ratio = z / z[0]
    # z stays parallel to z(0); the per-axis spread is the Euler / zero-order-hold error,
    # ~gamma Lambda dt^2 e_ddot / 2 per step
    np.testing.assert_allclose(ratio, ratio[:, :1] * np.ones((1, 3)), rtol=5e-3, atol=1e-6)
    rate_fit = -np.polyfit(t, np.log(ratio[:, 0]), 1)[0]
    assert rate_fit == pytest.approx(-math.log(1.0 - rate * dt) / dt, rel=5e-3)
    assert rate_fit == pytest.approx(rate, rel=0.01)
    # pointwise dz/dt = -gamma nu z with a fine step, where the discretisation error vanishes
    dt = 0.001
    out = simulate(PositionController(p), D, T=2.0, dt=dt)
    z = np.array([o["d_hat_raw"] for o in out]) - D
    zdot = (z[2:] - z[:-2]) / (2 * dt)
    np.testing.assert_allclose(zdot, -rate * z[1:-1], rtol=5e-3, atol=1e-5)


def test_estimate_stays_exact_while_limits_bind():
    """Anti-windup: with the tilt and thrust limits binding for seconds, the estimate keeps
    converging at gamma*nu (it is driven by the applied command), and no overshoot follows."""
    p = PositionParams()
    pc = PositionController(p)
    dt = 0.001  # fine step: the Euler/ZOH error (~gamma Lambda dt^2 e_ddot / 2 per step) is large
    # while the limits bind (|e_ddot| ~ 10 m/s^2) and would mask the property at 100 Hz
    out = simulate(pc, D, T=12.0, dt=dt, p0=(-12.0, 9.0, 3.0))  # 15 m away and 5 m below
    limited = [o["res"].tilt_limited or o["res"].thrust_limited for o in out]
    assert sum(limited) * dt > 1.5  # limits bound for more than 1.5 s
    z = np.array([o["d_hat_raw"] for o in out]) - D
    t = np.array([o["t"] for o in out])
    rate = -math.log(1.0 - p.estimator_rate * dt) / dt
    np.testing.assert_allclose(z[:4000], -D * np.exp(-rate * t[:4000])[:, None], rtol=0.01, atol=0.02)
    assert np.linalg.norm(out[-1]["e"]) < 2e-3
    # approach without overshoot past the target (x started negative)
    assert max(o["e"][0] for o in out) < 0.05


def test_without_estimate_constant_disturbance_leaves_offset():
    p = PositionParams()
    pc = PositionController(p)
    out = simulate(pc, D, T=10.0, estimate=False)
    e_ss = out[-1]["e"]
    predicted = D / (p.mass * np.array(p.k_p) * np.array(p.lam))
    assert np.all(np.abs(e_ss) > 0.03)
    np.testing.assert_allclose(e_ss, predicted, rtol=0.01)
    # estimate=False writes 0.0 into the estimate every tick: exact
    np.testing.assert_allclose(out[-1]["res"].d_hat_ned, 0.0, atol=0.0)
    np.testing.assert_allclose(pc.status().omega_hat_ned, 0.0, atol=0.0)


def test_known_force_feedforward_is_not_estimated():
    p = PositionParams()
    known = np.array([0.5, 0.8, -1.5])
    out = simulate(PositionController(p), D, T=10.0, f_ff=known, d_known=known)
    np.testing.assert_allclose(out[-1]["res"].d_hat_ned, D, rtol=1e-4)
    assert np.linalg.norm(out[-1]["e"]) < 1e-4
    # all of the force known: the estimate stays (nearly) zero all along
    out = simulate(PositionController(p), np.zeros(3), T=3.0, f_ff=known, d_known=known)
    assert max(np.linalg.norm(o["res"].d_hat_ned) for o in out) < 1e-9
    assert max(np.linalg.norm(o["e"]) for o in out) < 1e-9


def test_reference_jump_keeps_estimate_continuous():
    p = PositionParams()
    out = simulate(PositionController(p), np.zeros(3), T=5.0, step=(0.5, (1.0, 0.0, -2.0)))
    assert max(np.linalg.norm(o["res"].d_hat_ned) for o in out) < 0.05
    x = np.array([o["p"][0] for o in out])
    assert x.max() < 1.0 + 1e-3  # critically damped: no overshoot
    assert x[-1] == pytest.approx(1.0, abs=2e-3)
    # without the compensation d_hat jumps by gamma * Lambda * step on the first tick after it
    pq = PositionParams(jump_compensation=False)
    out = simulate(PositionController(pq), np.zeros(3), T=5.0, step=(0.5, (1.0, 0.0, -2.0)))
    k = int(round(0.5 / 0.01))
    assert out[k]["res"].d_hat_ned[0] == pytest.approx(-pq.gamma * pq.lam[0] * 1.0, rel=1e-9)
    assert max(o["p"][0] for o in out) > 1.03  # and the response overshoots


def test_reset_and_status():
    pc = PositionController()
    st = pc.status()
    assert st.updates == 0 and np.all(st.omega_hat_ned == 0.0)
    simulate(pc, D, T=1.0)
    st = pc.status()
    assert st.updates == 100 and st.estimating
    assert np.linalg.norm(st.omega_hat_ned) > 0.1
    assert not st.d_hat_limited
    np.testing.assert_array_equal(st.d_hat_ned, st.d_hat_raw_ned)
    pc.reset()
    st = pc.status()
    assert st.updates == 0 and np.all(st.omega_hat_ned == 0.0)


def test_estimate_false_zeros_and_holds_the_estimator():
    pc = PositionController()
    simulate(pc, D, T=1.0)
    assert np.linalg.norm(pc.status().omega_hat_ned) > 0.1
    res = _hover(pc, (0.1, 0.0, -2.0), estimate=False)
    np.testing.assert_allclose(res.d_hat_ned, 0.0, atol=0.0)  # estimate=False writes 0.0: exact
    assert not pc.status().estimating
    np.testing.assert_allclose(pc.status().omega_hat_ned, 0.0, atol=0.0)


# -- invalid input and params -----------------------------------------------------------------
@pytest.mark.parametrize("which", range(5))
def test_nonfinite_inputs_raise(which):
    args = [np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)]
    args[which] = np.array([0.0, np.nan, 0.0])
    names = ["p_ned", "v_ned", "p_d_ned", "v_d_ned", "a_d_ned"]
    pc = PositionController()
    with pytest.raises(ValueError, match=names[which]):
        pc.update(*args, 0.0, 0.01)
    assert pc.status().updates == 0


def test_bad_dt_yaw_shape_raise():
    pc = PositionController()
    with pytest.raises(ValueError, match="dt"):
        pc.update(Z3, Z3, Z3, Z3, Z3, 0.0, 0.0)
    with pytest.raises(ValueError, match="dt"):
        pc.update(Z3, Z3, Z3, Z3, Z3, 0.0, float("nan"))
    with pytest.raises(ValueError, match="yaw_d"):
        pc.update(Z3, Z3, Z3, Z3, Z3, float("inf"), 0.01)
    with pytest.raises(ValueError, match="f_ff_ned"):
        pc.update(Z3, Z3, Z3, Z3, Z3, 0.0, 0.01, f_ff_ned=np.array([np.inf, 0, 0]))
    with pytest.raises(ValueError, match="shape"):
        pc.update(np.zeros(4), Z3, Z3, Z3, Z3, 0.0, 0.01)


@pytest.mark.parametrize(
    "kw",
    [
        dict(mass=0.0),
        dict(lam=(1.0, 0.0, 1.0)),
        dict(k_p=(1.0, 1.0)),
        dict(estimator_rate=-1.0),
        dict(tilt_max=math.radians(90.0)),
        dict(thrust_min=40.0),
        dict(thrust_min=-1.0),
        dict(d_hat_max=0.0),
    ],
)
def test_invalid_params_raise(kw):
    with pytest.raises(ValueError):
        PositionParams(**kw)


def test_defaults_match_default_vehicle(vehicle):
    p = PositionParams()
    assert p.mass == pytest.approx(vehicle.total_mass)
    total = len(vehicle.rotors) * vehicle.motor.max_thrust
    assert p.thrust_min == pytest.approx(0.1 * total, rel=0.01)
    assert p.thrust_max == pytest.approx(0.9 * total, rel=0.01)
    assert p.gravity == vehicle.gravity
    assert p.gamma == pytest.approx(p.estimator_rate * p.mass)
    assert p.estimator_rate == pytest.approx(1.5)
    assert math.degrees(p.tilt_max) == pytest.approx(35.0)


def test_from_reader():
    r = Reader({"lam": [2.0, 2.0, 3.0], "tilt_max_deg": 30.0, "jump_compensation": False}, "c.yaml", "position")
    p = PositionParams.from_reader(r, mass=2.2)
    assert p.mass == 2.2 and p.lam == (2.0, 2.0, 3.0)
    assert p.tilt_max == pytest.approx(math.radians(30.0))
    assert not p.jump_compensation
    assert PositionParams.from_reader(Reader({}, "c.yaml", "position")) == PositionParams()
    assert PositionParams.from_reader(Reader({"mass": 1.0}, "c.yaml", "position"), mass=2.0).mass == 1.0


@pytest.mark.parametrize(
    "data, match",
    [
        ({"gama": 1.0}, r"c.yaml: position: unknown key\(s\): gama"),
        ({"tilt_max_deg": 95.0}, r"position.tilt_max_deg: must be < 90"),
        ({"thrust_min": 40.0}, r"position.thrust_min: must be < 37"),
        ({"k_p": [1.0, -1.0, 1.0]}, r"position.k_p\[1\]: must be > 0"),
        ({"mass": 0}, r"position.mass: must be > 0"),
        ({"jump_compensation": "yes"}, r"position.jump_compensation: must be true or false"),
    ],
)
def test_from_reader_rejects_with_key_path(data, match):
    with pytest.raises(ConfigError, match=match):
        PositionParams.from_reader(Reader(data, "c.yaml", "position"))
