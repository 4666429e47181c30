"""uam_fc.model.mixer: allocation matrix and its inverse, torque signs per rotor, the
saturation priorities (roll/pitch kept, yaw given up first) and the motor mappings."""

from __future__ import annotations

import numpy as np
import pytest
from tolerances import ulps

from uam_fc.model.mixer import Mixer


@pytest.fixture(scope="module")
def mixer(vehicle):
    return Mixer(vehicle)


@pytest.fixture(scope="module")
def hover_thrust(vehicle):
    return vehicle.total_mass * vehicle.gravity


@pytest.fixture(scope="module")
def pinv_ulps(mixer):
    """Accuracy of an allocation in ulps: the pseudo-inverse comes from LAPACK's SVD, which
    is backward stable, so its entries (and every ``A_pinv @ w``) are good to about cond(A)
    ulp of their size (62.5 for the default rotors), whichever LAPACK build computed them."""
    return float(np.linalg.cond(mixer.A))


def independent_wrench(vehicle, f):
    """Force and torque about the CoM of rotor thrusts along -z FRD plus the rotor drag torques."""
    force, torque = np.zeros(3), np.zeros(3)
    k_m = vehicle.motor.torque_coefficient
    for rotor, fi in zip(vehicle.rotors, f):
        F = np.array([0.0, 0.0, -fi])
        force += F
        torque += np.cross(rotor.position_frd, F) + np.array([0.0, 0.0, rotor.spin * k_m * fi])
    return force, torque


def test_wrench_matches_rigid_body_sum(mixer, vehicle):
    rng = np.random.default_rng(20)
    for _ in range(50):
        f = rng.uniform(0.0, mixer.f_max, mixer.n)
        force, torque = mixer.wrench(f)
        F_ref, T_ref = independent_wrench(vehicle, f)
        # Both sides sum n products (a different order, maybe FMA): 2n roundings of the sum of
        # |terms|, n f_max for the force, n f_max max|r_i| for the torque; 16 ulp covers both sides.
        f_scale = mixer.n * mixer.f_max
        t_scale = f_scale * max(float(np.max(np.abs(r.position_frd))) for r in vehicle.rotors)
        np.testing.assert_allclose(force, F_ref, atol=ulps(16, f_scale))
        np.testing.assert_allclose(torque, T_ref, atol=ulps(16, t_scale))
        np.testing.assert_allclose(mixer.A @ f, [-F_ref[2], *T_ref], atol=ulps(16, f_scale))


def test_allocate_inverts_A(mixer):
    rng = np.random.default_rng(21)
    for _ in range(100):
        T = rng.uniform(0.0, 40.0)
        tau = rng.uniform(-2.0, 2.0, 3)
        f = mixer.allocate(T, tau)
        np.testing.assert_allclose(mixer.A @ f, [T, *tau], rtol=0.0, atol=1e-12)


def test_hover_thrust_split_evenly(mixer, hover_thrust, pinv_ulps):
    # f_i = A_pinv[i, 0] * T: as exact as the pseudo-inverse's 1/4 (+ one rounding)
    f = mixer.allocate(hover_thrust, [0.0, 0.0, 0.0])
    np.testing.assert_allclose(f, hover_thrust / 4.0, rtol=ulps(pinv_ulps + 1))
    r = mixer.mix(hover_thrust, [0.0, 0.0, 0.0])
    np.testing.assert_allclose(r.thrusts, hover_thrust / 4.0, rtol=ulps(pinv_ulps + 1))
    assert not (r.saturated or r.yaw_limited or r.thrust_limited or r.roll_pitch_limited)


def test_roll_torque_raises_left_rotors(mixer, vehicle, hover_thrust):
    # +roll (right wing down) needs more lift on the left (y < 0): thrust -f at y < 0 gives
    # torque r x F = (-y f, x f, 0) with -y f > 0.
    df = mixer.allocate(hover_thrust, [0.2, 0.0, 0.0]) - mixer.allocate(hover_thrust, [0.0, 0.0, 0.0])
    for rotor, d in zip(vehicle.rotors, df):
        assert (d > 0.0) if rotor.position_frd[1] < 0.0 else (d < 0.0)


def test_pitch_torque_raises_front_rotors(mixer, vehicle, hover_thrust):
    # +pitch (nose up) needs more lift in front (x > 0).
    df = mixer.allocate(hover_thrust, [0.0, 0.2, 0.0]) - mixer.allocate(hover_thrust, [0.0, 0.0, 0.0])
    for rotor, d in zip(vehicle.rotors, df):
        assert (d > 0.0) if rotor.position_frd[0] > 0.0 else (d < 0.0)


def test_yaw_torque_raises_ccw_rotors(mixer, vehicle, hover_thrust):
    # A ccw rotor's drag reaction on the body is +z FRD (yaw right): +yaw needs more ccw thrust.
    df = mixer.allocate(hover_thrust, [0.0, 0.0, 0.05]) - mixer.allocate(hover_thrust, [0.0, 0.0, 0.0])
    for rotor, d in zip(vehicle.rotors, df):
        assert (d > 0.0) if rotor.spin == 1 else (d < 0.0)
    # the collective parts (T/4 each) cancel: a few roundings of four T/4-sized thrusts, twice
    assert sum(df) == pytest.approx(0.0, abs=ulps(16, hover_thrust))


def test_mix_unsaturated_is_exact(mixer, hover_thrust):
    r = mixer.mix(hover_thrust, [0.3, -0.2, 0.05])
    np.testing.assert_allclose(r.achieved, [hover_thrust, 0.3, -0.2, 0.05], atol=1e-12)
    np.testing.assert_allclose(r.thrusts, mixer.allocate(hover_thrust, [0.3, -0.2, 0.05]), atol=1e-12)
    assert not r.saturated


@pytest.mark.parametrize("roll, pitch, yaw", [(0.5, 0.0, 50.0), (0.5, -0.3, -50.0), (-0.8, 0.4, 5.0)])
def test_huge_yaw_gives_way_first(mixer, hover_thrust, roll, pitch, yaw):
    r = mixer.mix(hover_thrust, [roll, pitch, yaw])
    assert r.yaw_limited and r.saturated
    assert not r.roll_pitch_limited and not r.thrust_limited
    assert r.achieved[1] == pytest.approx(roll, abs=1e-12)  # roll/pitch kept exactly
    assert r.achieved[2] == pytest.approx(pitch, abs=1e-12)
    assert r.achieved[0] == pytest.approx(hover_thrust, abs=1e-12)
    assert 0.0 < r.achieved[3] / yaw < 1.0  # some yaw, same sign, less than asked
    assert np.all(r.thrusts >= mixer.f_min) and np.all(r.thrusts <= mixer.f_max)
    np.testing.assert_allclose(r.achieved, mixer.A @ r.thrusts, atol=1e-12)
    # the yaw achieved is the most the band allows: one rotor sits at a limit
    assert np.any(np.isclose(r.thrusts, mixer.f_min, atol=1e-12) | np.isclose(r.thrusts, mixer.f_max, atol=1e-12))


def test_roll_beyond_authority(mixer, vehicle, hover_thrust):
    r = mixer.mix(hover_thrust, [10.0, 0.0, 0.0])
    assert r.roll_pitch_limited and r.saturated
    assert np.all(r.thrusts >= mixer.f_min - 1e-12) and np.all(r.thrusts <= mixer.f_max + 1e-12)
    # the most roll four rotors can give: left ones at f_max, right ones at f_min
    max_roll = sum(
        -rot.position_frd[1] * (mixer.f_max if rot.position_frd[1] < 0 else mixer.f_min) for rot in vehicle.rotors
    )
    assert r.achieved[1] == pytest.approx(max_roll, rel=1e-12)
    assert abs(r.achieved[2]) < 1e-12 and abs(r.achieved[3]) < 1e-12


def test_roll_pitch_beyond_authority_keeps_direction(mixer, hover_thrust):
    r = mixer.mix(hover_thrust, [-10.0, 5.0, 1.0])
    assert r.roll_pitch_limited and r.yaw_limited
    assert np.all(r.thrusts >= mixer.f_min - 1e-12) and np.all(r.thrusts <= mixer.f_max + 1e-12)
    assert r.achieved[1] < 0.0 and r.achieved[2] > 0.0
    assert r.achieved[1] / r.achieved[2] == pytest.approx(-2.0, rel=1e-12)


def test_thrust_beyond_authority(mixer, pinv_ulps):
    r = mixer.mix(100.0, [0.0, 0.0, 0.0])
    assert r.thrust_limited and not r.roll_pitch_limited
    # The collective shift cancels A_pinv[i, 0] * 100 N (~25 N) down to f_max: not exact, but
    # good to the pseudo-inverse's accuracy of those magnitudes (was a relative 1e-15, which a newer
    # numpy/LAPACK missed by 1.2e-15).
    np.testing.assert_allclose(r.thrusts, mixer.f_max, rtol=0, atol=ulps(pinv_ulps, mixer.f_max + 100.0 / mixer.n))
    r = mixer.mix(0.0, [0.5, 0.0, 0.0])  # roll at zero thrust: collective raised to keep roll
    assert r.thrust_limited and not r.roll_pitch_limited
    assert r.achieved[1] == pytest.approx(0.5, abs=1e-12)
    assert np.all(r.thrusts >= mixer.f_min - 1e-12)


def test_random_requests_stay_in_band(mixer):
    rng = np.random.default_rng(22)
    for _ in range(200):
        r = mixer.mix(rng.uniform(-10.0, 60.0), rng.uniform(-5.0, 5.0, 3) * rng.choice([0.01, 0.1, 1.0]))
        assert np.all(r.thrusts >= mixer.f_min - 1e-12) and np.all(r.thrusts <= mixer.f_max + 1e-12)
        np.testing.assert_allclose(r.achieved, mixer.A @ r.thrusts, atol=1e-12)


# ---------------------------------------------------------------------------------------
# Motor mapping
# ---------------------------------------------------------------------------------------
def test_motor_mapping_end_points(mixer, vehicle):
    m = vehicle.motor
    assert mixer.command_to_speed(0.0) == m.min_speed  # w_min + 0 * span: exact
    # integer speeds (0 and 1100 rad/s): w_min + 1 * (w_max - w_min) has nothing to round
    assert mixer.command_to_speed(1.0) == m.max_speed
    # (k w) w against k (w^2) with w^2 exact: 3 roundings
    assert mixer.command_to_thrust(1.0) == pytest.approx(m.max_thrust, rel=ulps(4))
    assert mixer.command_to_speed(1.5) == m.max_speed  # clipped to 1, then as above
    assert mixer.command_to_speed(-0.5) == m.min_speed  # clipped to 0: exact
    assert mixer.thrust_to_speed(-1.0) == 0.0  # clamped at 0 thrust: sqrt(0) = 0
    assert mixer.thrust_to_command(2.0 * m.max_thrust) == 1.0  # clip returns the limit itself
    # (k w) w against k (w^2) with w^2 exact: 3 roundings
    assert mixer.speed_to_thrust(500.0) == pytest.approx(m.thrust_coefficient * 500.0**2, rel=ulps(4))


def test_motor_mapping_round_trips(mixer):
    rng = np.random.default_rng(23)
    u = rng.uniform(0.0, 1.0, 100)
    # u -> w_min + u span -> (w - w_min) / span: four roundings, relative to values <= 1
    np.testing.assert_allclose(mixer.speed_to_command(mixer.command_to_speed(u)), u, atol=ulps(16))
    np.testing.assert_allclose(mixer.thrust_to_command(mixer.command_to_thrust(u)), u, atol=1e-12)
    f = rng.uniform(mixer.f_min, mixer.f_max, 100)
    np.testing.assert_allclose(mixer.command_to_thrust(mixer.thrust_to_command(f)), f, rtol=1e-12)
    w = rng.uniform(0.0, 1100.0, 100)
    np.testing.assert_allclose(mixer.thrust_to_speed(mixer.speed_to_thrust(w)), w, rtol=1e-12)


def test_nonzero_min_speed(vehicle):
    import dataclasses

    vp = dataclasses.replace(vehicle, motor=dataclasses.replace(vehicle.motor, min_speed=200.0))
    mixer = Mixer(vp)
    k = vp.motor.thrust_coefficient
    assert mixer.f_min == k * 200.0**2  # MotorParams.min_thrust is this same expression: exact
    assert mixer.command_to_speed(0.0) == 200.0  # w_min + 0 * span: exact
    assert mixer.command_to_speed(0.5) == 650.0  # 200 + 0.5 * (1100 - 200): all exact integers
    assert mixer.thrust_to_command(0.0) == 0.0  # below the idle thrust: clipped to 0
    rng = np.random.default_rng(24)
    u = rng.uniform(0.0, 1.0, 50)
    np.testing.assert_allclose(mixer.thrust_to_command(mixer.command_to_thrust(u)), u, atol=1e-12)
    for _ in range(50):
        r = mixer.mix(rng.uniform(0.0, 45.0), rng.uniform(-4.0, 4.0, 3))
        assert np.all(r.thrusts >= mixer.f_min - 1e-12) and np.all(r.thrusts <= mixer.f_max + 1e-12)
