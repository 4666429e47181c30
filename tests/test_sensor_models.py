"""Plant sensors as flown (issue 15): delivery lines, odometry rate and dropouts, IMU bias and
scale, the wrist F/T model, presets and their validation, and mocap unchanged bit for bit.

Statistical checks run on fixed seeds (deterministic); each bound is the theory's standard
error times 4 (a 4-sigma band: a correct model fails it with probability ~6e-5 per check over
seeds, so a failure means the model, not bad luck), written next to the check.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math

import numpy as np
import pytest

from uam_fc.config import ConfigError, load_vehicle
from uam_sitl.environment import NO_WRENCH
from uam_sitl.sensor_delay import DelayLine, delivery_delay, lockstep_arm_lag_s
from uam_sitl.sensor_presets import PRESETS
from uam_sitl.sensors import SensorSuite
from uam_sitl.world import ForceFault, SensorConfig, World, WorldError, world_from_document

from helpers import REPO

VP = load_vehicle(REPO / "config" / "vehicle.yaml")
G = 9.81
QUIET = dict(
    wrist_rate_hz=100.0,  # the arm stream at the joints' 100 Hz, as these tests count its samples
    position_noise=0.0,
    velocity_noise=0.0,
    attitude_noise=0.0,
    gyro_noise=0.0,
    accel_noise=0.0,
    joint_angle_noise=0.0,
    joint_rate_noise=0.0,
    force_noise=0.0,
)


def _truth(k: int) -> list:
    """A smooth scripted 19-value truth at step k (1 ms steps), unit quaternion."""
    t = k * 1e-3
    s, c = math.sin(3.0 * t), math.cos(2.0 * t)
    q = (c, 0.1 * s, 0.05 * c, 0.2 * s)
    n = math.sqrt(sum(v * v for v in q))
    return [
        s,
        c,
        -1.0 + 0.1 * s,
        0.3 * c,
        0.2 * s,
        0.0,
        *(v / n for v in q),
        0.1 * s,
        -0.2 * c,
        0.05,
        0.3 * s,
        -0.4,
        0.5 * c,
        0.1,
        0.0,
        -0.1 * s,
    ]


def _run(cfg: SensorConfig, steps: int, seed: int = 3, dt: float = 1e-3, truth=_truth, wrist=None):
    """Every delivered sample: list of (step, stream, sample)."""
    suite = SensorSuite(cfg, seed=seed, dt=dt)
    out = []
    for k in range(1, steps + 1):
        x = truth(k)
        f = (x[2], 1.0, -2.0 * x[0]) if wrist is None else wrist(k)
        m = suite.update(k, k * dt, x, (0.1 * x[0], -0.2, -G + x[1]), f)
        for name in ("odometry", "imu", "arm"):
            s = getattr(m, name)
            if s is not None:
                out.append((k, name, s))
    return out


# ----------------------------------------------------------------------------------
# mocap: today's samples, bit for bit
# ----------------------------------------------------------------------------------
_FIELDS = {
    "odometry": ("t_s", "p_ned", "v_ned", "q_wxyz", "omega_frd"),
    "imu": ("t_s", "omega_frd", "specific_force_frd"),
    "arm": ("t_s", "q", "qdot", "f_tip_frd"),
}


def test_mocap_samples_are_todays_bit_for_bit():
    # The digest was taken on main (894edd9) before the sensor models, with the same script:
    # defaults at seed 11, and 100 Hz odometry with a freezing force sensor at seed 12. It
    # pins the white-noise stream, the schedules and the arithmetic of every reading (numpy's
    # PCG64 normals are stable across its releases; a new numpy that changed them would be news).
    # The tool's weight in the wrist reading is physics every preset has (force_tool_load is
    # true by default); with it off, every stream is today's bit for bit.
    h = hashlib.sha256()
    for cfg, seed in (
        (SensorConfig(force_tool_load=False, wrist_rate_hz=100.0), 11),
        (
            SensorConfig(
                odometry_rate_hz=100.0,
                force_fault=ForceFault(t_s=0.3, mode="freeze"),
                force_tool_load=False,
                wrist_rate_hz=100.0,
            ),
            12,
        ),
    ):
        assert cfg == dataclasses.replace(cfg, preset="mocap")
        for k, name, s in _run(cfg, 600, seed=seed):  # (the wrist at the joints' 100 Hz: today's stream)
            h.update(name[0].encode() + str(k).encode())
            for f in _FIELDS[name]:
                h.update(np.asarray(getattr(s, f), dtype=float).tobytes())
            if name == "arm":
                assert s.tau_ft_frd is None
    assert h.hexdigest() == "07809de3b1a6c101b3c447682b0438174de577050495b1b2e383a66194dd438a"


def test_the_mocap_preset_is_the_default():
    doc = {"world": {"sensors": {"preset": "mocap"}}}
    assert world_from_document(doc).sensors == SensorConfig() == world_from_document({}).sensors


# ----------------------------------------------------------------------------------
# the delivery line
# ----------------------------------------------------------------------------------
def test_delivery_delay_is_uniform_jitter_clipped_at_zero():
    assert delivery_delay(0.025, 0.005, 0.5) == 0.025
    assert delivery_delay(0.025, 0.005, 0.0) == pytest.approx(0.020, abs=1e-15)
    assert delivery_delay(0.025, 0.005, 1.0) == pytest.approx(0.030, abs=1e-15)
    assert delivery_delay(0.001, 0.005, 0.0) == 0.0  # never before it is measured


def test_delay_line_keeps_order_and_hands_out_one_per_step():
    line = DelayLine()
    assert line.push(0.010, "a") == 0.010
    assert line.push(0.005, "b") == 0.010  # measured later, not delivered before "a"
    line.push(0.012, "c")
    assert line.pop(0.009) is None
    assert [line.pop(0.012), line.pop(0.012), line.pop(0.012), line.pop(0.012)] == ["a", "b", "c", None]


def test_lockstep_arm_lag_is_the_arm_delay_in_whole_arm_periods():
    assert lockstep_arm_lag_s(0.0, 0.0, 100.0, 1e-3) == 0.0  # as before: at once
    assert lockstep_arm_lag_s(5.0, 1.0, 100.0, 1e-3) == pytest.approx(0.010, abs=1e-12)  # vio: 7 ms -> 10
    assert lockstep_arm_lag_s(10.0, 3.0, 100.0, 1e-3) == pytest.approx(0.020, abs=1e-12)  # degraded: 14 -> 20
    assert lockstep_arm_lag_s(8.0, 1.0, 100.0, 1e-3) == pytest.approx(0.010, abs=1e-12)  # 10 ms fits exactly


def test_latency_shifts_delivery_but_not_the_measurement_time():
    base = _run(SensorConfig(), 300)
    late = _run(SensorConfig(odometry_latency_ms=25.0, imu_latency_ms=2.0, arm_latency_ms=5.0), 300)
    shift = {"odometry": 25, "imu": 2, "arm": 5}
    for name in shift:
        b = [(k, s) for k, n, s in base if n == name]
        d = [(k, s) for k, n, s in late if n == name]
        assert len(d) == len([1 for k, _ in b if k + shift[name] <= 300])
        for (kb, sb), (kd, sd) in zip(b, d):
            assert kd == kb + shift[name]
            for f in _FIELDS[name]:  # the same sample: same time stamp, same values
                np.testing.assert_array_equal(getattr(sd, f), getattr(sb, f))


def test_jitter_keeps_order_and_bounds_the_delay():
    cfg = SensorConfig(odometry_latency_ms=25.0, odometry_jitter_ms=5.0, imu_latency_ms=2.0, imu_jitter_ms=1.0)
    out = _run(cfg, 2000, seed=5)
    for name, lat, jit in (("odometry", 25, 5), ("imu", 2, 1)):
        ks = [k for k, n, _ in out if n == name]
        ts = [s.t_s for _, n, s in out if n == name]
        assert all(b > a for a, b in zip(ks, ks[1:]))  # at most one per step, in order
        assert all(b > a for a, b in zip(ts, ts[1:]))  # measurement times in order
        delays = np.array(ks) * 1e-3 - np.array(ts)
        assert delays.min() >= (lat - jit) * 1e-3 - 1e-9
        # the IMU's 2 ms samples with +-1 ms jitter bunch: a sample can wait a step behind another
        assert delays.max() <= (lat + jit + 1) * 1e-3 + 1e-9
        assert np.ptp(delays) > jit * 1e-3  # the jitter is there
        assert abs(delays.mean() - (lat + 0.5) * 1e-3) < 1e-3  # due times round up to steps: +0.5 ms


def test_force_is_older_than_its_joints_by_force_latency():
    lag = 7  # ms = steps: the arm sample at step k carries the force of step k - 7
    cfg = SensorConfig(force_latency_ms=float(lag), **QUIET)
    out = _run(cfg, 100, wrist=lambda k: (float(k), 0.0, 0.0))
    arm = [(k, s) for k, n, s in out if n == "arm"]
    assert [k for k, _ in arm] == list(range(10, 101, 10))
    for k, s in arm:
        assert s.f_tip_frd[0] == (k if k <= lag else k - lag)  # the first ones: nothing earlier
        assert s.t_s == pytest.approx(k * 1e-3, abs=1e-12)


# ----------------------------------------------------------------------------------
# odometry rate and dropouts
# ----------------------------------------------------------------------------------
def test_odometry_at_a_rate_that_divides_nothing():
    out = _run(SensorConfig(odometry_rate_hz=30.0), 3000)
    ks = [k for k, n, _ in out if n == "odometry"]
    assert len(ks) == 90  # 30 Hz exactly over 3 s
    assert set(np.diff(ks).tolist()) == {33, 34}
    with pytest.raises(WorldError, match="sensors.odometry_rate_hz"):
        SensorConfig(odometry_rate_hz=19.0)
    with pytest.raises(WorldError, match="sensors.odometry_rate_hz"):
        SensorConfig(odometry_rate_hz=251.0)


def test_dropout_fraction_and_burst_length_match_the_configuration():
    # 50 Hz odometry on a 50 Hz plant (every step a sample, h = 20 ms), 20000 samples.
    p, mean_s, h, n = 0.05, 0.1, 0.02, 20000
    cfg = SensorConfig(
        odometry_rate_hz=50.0,
        imu_rate_hz=50.0,
        arm_rate_hz=50.0,
        odometry_dropout_prob=p,
        odometry_dropout_mean_s=mean_s,
        **{**QUIET, "wrist_rate_hz": 50.0},
    )
    suite = SensorSuite(cfg, seed=8, dt=h)
    x = _truth(0)
    kept = np.array(
        [suite.update(k, k * h, x, (0.0, 0.0, -G), (0.0, 0.0, 0.0)).odometry is not None for k in range(1, n + 1)]
    )
    lost = ~kept
    starts = np.flatnonzero(lost[1:] & kept[:-1]) + 1
    bursts = [int(np.argmax(kept[s:])) for s in starts[:-1]]  # lengths in samples
    # Theory: a burst starting at a sample lasts D ~ Exp(mean_s) and loses the N = ceil(D / h)
    # samples measured in it: N is geometric, P(N >= j) = r^(j-1), r = exp(-h / mean_s).
    r = math.exp(-h / mean_s)
    mu_n, var_n = 1.0 / (1.0 - r), r / (1.0 - r) ** 2
    # between bursts: G kept samples, geometric with mean (1 - p) / p, variance (1 - p) / p^2
    mu_g, var_g = (1.0 - p) / p, (1.0 - p) / p**2
    frac = mu_n / (mu_n + mu_g)
    cycles = n / (mu_n + mu_g)
    se_len = math.sqrt(var_n / len(bursts))
    se_frac = math.sqrt(((1 - frac) ** 2 * var_n + frac**2 * var_g) / cycles) / (mu_n + mu_g)  # delta method
    assert abs(np.mean(bursts) - mu_n) < 4 * se_len
    assert abs(lost.mean() - frac) < 4 * se_frac
    # in seconds the mean burst is the configured mean plus half a sample interval (discretised)
    assert mu_n * h == pytest.approx(mean_s + h / 2, rel=0.01)


# ----------------------------------------------------------------------------------
# IMU bias and scale
# ----------------------------------------------------------------------------------
def test_bias_random_walk_grows_like_sqrt_t():
    # a 100 Hz plant and IMU (the walk steps per sample: sigma sqrt(h) each), 100 runs
    sg, sa, seeds, dt = 0.002, 0.02, 100, 0.01
    cfg = SensorConfig(
        gyro_bias_walk=sg, accel_bias_walk=sa, imu_rate_hz=100.0, odometry_rate_hz=20.0, arm_rate_hz=20.0, **QUIET
    )
    times = {10: 0.1, 40: 0.4, 160: 1.6}  # step: time
    still = [0.0] * 19
    still[6] = 1.0
    g = {t: [] for t in times.values()}
    a = {t: [] for t in times.values()}
    for seed in range(seeds):
        suite = SensorSuite(cfg, seed=seed, dt=dt)
        for k in range(1, 161):
            m = suite.update(k, k * dt, still, (0.0, 0.0, -G), (0.0, 0.0, 0.0))
            if k in times:
                g[times[k]].extend(m.imu.omega_frd.tolist())
                a[times[k]].extend((m.imu.specific_force_frd - (0.0, 0.0, -G)).tolist())
    n = 3 * seeds
    for t in times.values():
        # the std of n zero-mean normals has a relative standard error of 1 / sqrt(2 n)
        assert np.sqrt(np.mean(np.square(g[t]))) == pytest.approx(sg * math.sqrt(t), rel=4 / math.sqrt(2 * n))
        assert np.sqrt(np.mean(np.square(a[t]))) == pytest.approx(sa * math.sqrt(t), rel=4 / math.sqrt(2 * n))


def test_scale_errors_and_constant_biases_per_run():
    cfg = SensorConfig(gyro_scale_error=0.01, accel_scale_error=0.02, gyro_bias=0.005, accel_bias=0.05, **QUIET)
    x = [0.0] * 19
    x[6], x[10], x[11], x[12] = 1.0, 1.0, -2.0, 3.0
    sf = (0.5, -1.0, -G)
    scales, biases = [], []
    for seed in range(300):
        suite = SensorSuite(cfg, seed=seed, dt=1e-3)
        imu = suite.update(2, 2e-3, x, sf, None).imu
        expected_gyro = [s * w + b for s, w, b in zip(suite.gyro_scale, x[10:13], suite.gyro_bias_frd)]
        expected_acc = [s * f + b for s, f, b in zip(suite.accel_scale, sf, suite.accel_bias_frd)]
        np.testing.assert_allclose(imu.omega_frd, expected_gyro, rtol=0, atol=1e-15)  # 3 flops on O(1) values
        np.testing.assert_allclose(imu.specific_force_frd, expected_acc, rtol=0, atol=1e-14)
        scales.append(suite.gyro_scale + suite.accel_scale)
        biases.append(suite.gyro_bias_frd + suite.accel_bias_frd)
    s, b = np.array(scales) - 1.0, np.array(biases)
    band = 4 / math.sqrt(2 * 900)  # 300 runs x 3 axes: relative standard error of a std
    assert np.std(s[:, :3]) == pytest.approx(0.01, rel=band) and np.std(s[:, 3:]) == pytest.approx(0.02, rel=band)
    assert np.std(b[:, :3]) == pytest.approx(0.005, rel=band) and np.std(b[:, 3:]) == pytest.approx(0.05, rel=band)


def test_odometry_body_rate_carries_no_imu_bias():
    cfg = SensorConfig(gyro_bias=0.1, gyro_scale_error=0.1, **QUIET)
    out = _run(cfg, 8)
    odo = [s for _, n, s in out if n == "odometry"][0]
    np.testing.assert_array_equal(odo.omega_frd, _truth(4)[10:13])


# ----------------------------------------------------------------------------------
# the wrist F/T sensor
# ----------------------------------------------------------------------------------
def _ft_plant(**sensors):
    from uam_sitl.plant import Plant

    cfg = SensorConfig(**{**QUIET, "force_tool_load": True, "force_torque": True, **sensors})
    return Plant(VP, World(ground=None, sensors=cfg), engine="mujoco")


def _level_state(q_arm, v=(0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0)) -> list:
    x = [0.0] * 19
    x[2], x[6] = -1.0, 1.0
    x[3:6], x[10:13], x[13:16] = list(v), list(w), list(q_arm)
    return x


_I9 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
DOWN, FORWARD = (0.0, 0.0, 0.0), (0.0, -math.pi / 2, 0.0)  # arm straight down, horizontal forward


@pytest.mark.parametrize("q_arm", (DOWN, FORWARD), ids=("down", "horizontal"))
def test_tool_load_at_rest_is_the_tools_weight(q_arm):
    plant = _ft_plant()
    x = _level_state(q_arm)
    f, tau, R3 = plant._wrist_truth(x, x, _I9, _I9, NO_WRENCH, plant.dt)
    w = VP.arm.wrist
    np.testing.assert_allclose(f, (0.0, 0.0, w.tool_mass * G), rtol=0, atol=1e-12)
    R = np.array(R3).reshape(3, 3)
    lever = R @ (np.asarray(w.tool_com) - w.sensor_position)  # FRD, sensor origin to tool CoM
    np.testing.assert_allclose(tau, np.cross(lever, (0.0, 0.0, w.tool_mass * G)), rtol=0, atol=1e-13)
    if q_arm == DOWN:  # hanging: pure tension along the sensor's x axis
        np.testing.assert_allclose(R.T @ f, (w.tool_mass * G, 0.0, 0.0), rtol=0, atol=1e-12)
    else:  # reaching forward: the weight pitches the wrist nose down (-y FRD)
        assert tau[1] == pytest.approx(-0.025 * w.tool_mass * G, rel=1e-9)


def test_tool_load_under_a_known_acceleration():
    plant = _ft_plant()
    w, dt = VP.arm.wrist, plant.dt
    a = np.array((1.0, -2.0, 0.5))  # m/s^2, NED = FRD (level)
    wd = np.array((0.0, 3.0, -1.0))  # rad/s^2, from rest
    x0 = _level_state(FORWARD)
    x1 = _level_state(FORWARD, v=tuple(a * dt), w=tuple(wd * dt))
    f, tau, R3 = plant._wrist_truth(x0, x1, _I9, _I9, NO_WRENCH, dt)
    R = np.array(R3).reshape(3, 3)
    _, os = plant._tool_arm.frames(x1[13:16])
    r_c = os[2] + R @ w.tool_com  # tool CoM, FRD from the vehicle CoM
    omega = wd * dt
    a_c = a + np.cross(wd, r_c) + np.cross(omega, np.cross(omega, r_c))
    f_ref = w.tool_mass * (np.array((0.0, 0.0, G)) - a_c)
    np.testing.assert_allclose(f, f_ref, rtol=1e-12, atol=1e-12)
    I_frd = R @ w.tool_inertia @ R.T
    tau_ref = np.cross(R @ (w.tool_com - w.sensor_position), f_ref) - I_frd @ wd - np.cross(omega, I_frd @ omega)
    np.testing.assert_allclose(tau, tau_ref, rtol=1e-12, atol=1e-12)


def test_without_tool_load_the_reading_is_the_environments_force_and_its_moment():
    plant = _ft_plant(force_tool_load=False)
    x = _level_state(FORWARD)
    wrench = dataclasses.replace(NO_WRENCH, force_tip_ned_n=(0.0, 0.0, -2.0), torque_tip_ned_nm=(0.0, 0.0, 0.1))
    f, tau, R3 = plant._wrist_truth(x, x, _I9, _I9, wrench, plant.dt)
    np.testing.assert_allclose(f, (0.0, 0.0, -2.0), rtol=0, atol=1e-12)
    w, R = VP.arm.wrist, np.array(R3).reshape(3, 3)
    lever = R @ (np.asarray(VP.arm.tool) - w.sensor_position)  # sensor origin to the tool point
    np.testing.assert_allclose(tau, np.array((0.0, 0.0, 0.1)) + np.cross(lever, (0.0, 0.0, -2.0)), rtol=0, atol=1e-12)


def test_the_plant_at_rest_on_the_ground_reads_the_tool_weight_plus_bias():
    from uam_sitl.plant import Plant

    cfg = SensorConfig(force_tool_load=True, force_bias=0.3, **QUIET)
    plant = Plant(VP, World(sensors=cfg, initial_q_arm=FORWARD), engine="mujoco", seed=4)
    bias = np.array(plant._sensors.force_bias_sensor)
    for _ in range(400):
        m = plant.step()
    R = np.array(plant._tool_arm.frames(plant.state[13:16])[0][2])
    # settled on its feet; the servos hold the arm (a residual sway of a few mm/s^2)
    np.testing.assert_allclose(m.arm.f_tip_frd, (0.0, 0.0, VP.arm.wrist.tool_mass * G) + R @ bias, atol=2e-3)


def test_force_drift_is_a_random_walk_in_the_sensor_frame():
    # a 100 Hz plant and arm stream, 1 s, 150 runs; the reading rotated back into the sensor frame
    dt, seeds = 0.01, 150
    cfg = SensorConfig(force_drift=0.05, force_tool_load=True, imu_rate_hz=100.0, odometry_rate_hz=20.0, **QUIET)
    R3 = (0.0, -1.0, 0.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0)  # sensor x along FRD z (arm down)
    x = _truth(0)
    ends = []
    for seed in range(seeds):
        suite = SensorSuite(cfg, seed=seed, dt=dt)
        for k in range(1, 101):
            m = suite.update(k, k * dt, x, (0.0, 0.0, -G), (0.0, 0.0, 0.0), None, R3)
        ends.append(np.array(R3).reshape(3, 3).T @ m.arm.f_tip_frd)
    assert np.std(ends) == pytest.approx(0.05 * math.sqrt(1.0), rel=4 / math.sqrt(2 * 3 * seeds))


# ----------------------------------------------------------------------------------
# presets, overrides, validation
# ----------------------------------------------------------------------------------
def test_presets_load_and_keys_beside_them_override():
    vio = world_from_document({"world": {"sensors": {"preset": "vio"}}}).sensors
    assert vio.preset == "vio"
    assert (vio.odometry_rate_hz, vio.odometry_latency_ms, vio.odometry_jitter_ms) == (30.0, 25.0, 5.0)
    assert vio.position_noise == 0.003 and vio.attitude_noise == math.radians(0.3)
    assert (vio.gyro_bias, vio.accel_bias, vio.force_bias, vio.force_drift) == (0.005, 0.05, 0.3, 0.02)
    assert vio.odometry_dropout_mean_s == 0.2 and vio.force_tool_load and not vio.force_torque
    over = world_from_document(
        {
            "world": {
                "sensors": {
                    "preset": "vio",
                    "odometry_latency_ms": 0.0,
                    "attitude_noise_deg": 0.1,
                    "force_torque": True,
                }
            }
        }
    ).sensors
    assert over.odometry_latency_ms == 0.0 and over.attitude_noise == math.radians(0.1) and over.force_torque
    assert over.odometry_jitter_ms == 5.0 and over.position_noise == 0.003  # the rest stays the preset's
    deg = world_from_document({"world": {"sensors": {"preset": "degraded"}}}).sensors
    for key in (
        "odometry_latency_ms",
        "position_noise",
        "gyro_bias",
        "force_bias",
        "force_drift",
        "odometry_dropout_prob",
        "odometry_dropout_mean_s",
    ):
        assert getattr(deg, key) > getattr(vio, key), key
    assert deg.odometry_rate_hz < vio.odometry_rate_hz
    for name, p in PRESETS.items():  # every preset key is a file key the loader reads
        world_from_document({"world": {"sensors": {"preset": name, **p}}})


def test_the_old_odometry_rate_key_still_reads():
    s = world_from_document({"world": {"sensors": {"preset": "vio", "odometry_rate": 50}}}).sensors
    assert s.odometry_rate_hz == 50.0


BAD = [
    ({"preset": "lidar"}, "world.sensors.preset", "must be one of mocap, vio, degraded"),
    ({"odometry_rate_hz": 10}, "world.sensors.odometry_rate_hz", "must be >= 20.0"),
    ({"odometry_rate_hz": 300}, "world.sensors.odometry_rate_hz", "must be <= 250.0"),
    ({"odometry_rate_hz": 50, "odometry_rate": 50}, "world.sensors.odometry_rate", "not both"),
    ({"odometry_latency_ms": -1}, "world.sensors.odometry_latency_ms", "must be >= 0.0"),
    ({"imu_jitter_ms": "a lot"}, "world.sensors.imu_jitter_ms", "must be a number"),
    ({"odometry_dropout_prob": 1.0}, "world.sensors.odometry_dropout_prob", "must be < 1.0"),
    (
        {"odometry_dropout_prob": 0.1, "odometry_dropout_mean_s": 0.0},
        "world.sensors.odometry_dropout_mean_s",
        "must be > 0 s",
    ),
    ({"gyro_bias_walk": -0.1}, "world.sensors.gyro_bias_walk", "must be >= 0.0"),
    ({"force_tool_load": 1}, "world.sensors.force_tool_load", "must be true or false"),
    ({"force_drift_rate": 0.1}, "world.sensors", "unknown key(s): force_drift_rate"),
]


@pytest.mark.parametrize(
    "sensors, key_path, fragment", BAD, ids=[b[1].split(".")[-1] + "-" + str(i) for i, b in enumerate(BAD)]
)
def test_bad_sensor_keys_name_the_key(sensors, key_path, fragment):
    with pytest.raises(ConfigError) as exc:
        world_from_document({"world": {"sensors": sensors}}, "m.yaml")
    msg = str(exc.value)
    assert msg.startswith(f"m.yaml: {key_path}: ") and fragment in msg, msg


@pytest.mark.parametrize(
    "field, value",
    [
        ("imu_latency_ms", -1.0),
        ("accel_scale_error", math.nan),
        ("odometry_dropout_prob", 1.0),
        ("force_torque", 1),
        ("preset", "lidar"),
        ("torque_bias", True),
    ],
)
def test_the_dataclass_names_the_bad_key(field, value):
    with pytest.raises(WorldError, match=f"sensors.{field}"):
        SensorConfig(**{field: value})


def test_a_vehicle_without_a_wrist_has_a_massless_tool():
    from uam_sitl.plant import _wrist_model

    bare = dataclasses.replace(VP, arm=dataclasses.replace(VP.arm, wrist=None))
    arm, sensor = _wrist_model(bare, SensorConfig(force_tool_load=True))
    assert arm.params.links[2].mass == 0.0 and sensor == tuple(float(v) for v in VP.arm.tool)


def test_the_wrist_reading_is_the_mean_over_its_sample_period():
    # The accelerations come from the rates' change since the previous wrist sample: a jerk
    # inside the period (a servo step at the arm command rate) is averaged, not sampled.
    plant = _ft_plant()
    h = 10 * plant.dt  # one 100 Hz arm period
    a = np.array((1.0, -2.0, 0.5))
    x0 = _level_state(FORWARD)
    x1 = _level_state(FORWARD, v=tuple(a * h))
    f_window, _, _ = plant._wrist_truth(x0, x1, _I9, _I9, NO_WRENCH, h)
    f_step, _, _ = plant._wrist_truth(x0, x1, _I9, _I9, NO_WRENCH, plant.dt)  # as if it all happened in 1 ms
    m = VP.arm.wrist.tool_mass
    G_FRD = np.array((0.0, 0.0, G))
    np.testing.assert_allclose(f_window, m * (G_FRD - a), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(f_step, m * (G_FRD - 10.0 * a), rtol=1e-9, atol=1e-12)


def test_arm_state_goes_at_the_wrist_rate_carrying_the_joints():
    # default: joints 100 Hz, wrist 500 Hz -> one arm state every 2 ms, each with both
    cfg = SensorConfig(**{**QUIET, "wrist_rate_hz": 500.0})
    assert cfg.arm_state_rate_hz == 500.0 and SensorConfig().arm_state_rate_hz == 500.0
    out = _run(cfg, 40, wrist=lambda k: (float(k), 0.0, 0.0))
    arm = [(k, s) for k, n, s in out if n == "arm"]
    assert [k for k, _ in arm] == list(range(2, 41, 2))
    for k, s in arm:
        assert s.f_tip_frd[0] == k
        np.testing.assert_array_equal(s.q, _truth(k)[13:16])
    # a wrist slower than the joints leaves the stream at the joints' rate
    assert SensorConfig(arm_rate_hz=200.0, wrist_rate_hz=50.0).arm_state_rate_hz == 200.0


def test_force_latency_longer_than_the_wrist_period():
    lag = 5  # steps, more than the 2-step period: readings for later samples wait in order
    cfg = SensorConfig(**{**QUIET, "wrist_rate_hz": 500.0, "force_latency_ms": float(lag)})
    out = _run(cfg, 30, wrist=lambda k: (float(k), 0.0, 0.0))
    arm = [(k, s) for k, n, s in out if n == "arm"]
    assert [k for k, _ in arm] == list(range(2, 31, 2))
    for k, s in arm:
        assert s.f_tip_frd[0] == (k if k <= lag else k - lag)
