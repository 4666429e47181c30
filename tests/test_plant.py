"""The SITL plant: motors, servos, environment, sensors, and the two engines agreeing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uam_fc.geometry import quat_conj, quat_error, quat_mul, quat_to_rotmat
from uam_fc.messages import ActuatorCommand, ArmCommand
from uam_fc.model.arm import Arm
from uam_fc.model.coupled import CoupledModel
from uam_fc.model.mixer import Mixer

pytest.importorskip("mujoco")

from tolerances import ulps  # noqa: E402

from uam_sitl.plant import Plant, PlantError  # noqa: E402
from uam_sitl.world import ContactPlane, Disturbance, SensorConfig, Wind, World, WorldError  # noqa: E402

ENGINES = ("mujoco", "rk4")
# Exact readings; the wrist reads the environment's force alone (its tool's load is
# tests/test_sensor_models.py's subject).
QUIET = SensorConfig(
    position_noise=0.0,
    velocity_noise=0.0,
    attitude_noise=0.0,
    gyro_noise=0.0,
    accel_noise=0.0,
    joint_angle_noise=0.0,
    joint_rate_noise=0.0,
    force_noise=0.0,
    force_tool_load=False,
)


def _air_world(**kw):
    """Free space (no ground), vehicle 1 m up (z = -1 NED)."""
    kw.setdefault("ground", None)
    kw.setdefault("initial_p_ned", (0.0, 0.0, -1.0))
    return World(**kw)


def _hold_base(plant, vp, p0):
    """A stiff PD wrench (test rig) holding the vehicle at ``p0``, level, weight included."""
    x = plant.state
    R = quat_to_rotmat(x[6:10])
    qv = x[7:10] if x[6] >= 0 else -x[7:10]
    weight = np.array((0.0, 0.0, -vp.total_mass * vp.gravity))
    plant.set_external_body_wrench(weight - 1e4 * (x[0:3] - p0) - 200.0 * x[3:6], R @ (-800.0 * qv - 6.0 * x[10:13]))


class Stabilizer:
    """A plain PD position + attitude controller on the true state (test helper only)."""

    def __init__(self, vp, p_ref):
        self.mixer = Mixer(vp)
        self.m = vp.total_mass
        self.g = vp.gravity
        self.p_ref = np.asarray(p_ref, dtype=float)

    def __call__(self, t, x) -> ActuatorCommand:
        p, v, q, w = x[0:3], x[3:6], x[6:10], x[10:13]
        a = -4.0 * (p - self.p_ref) - 3.0 * v
        F = self.m * (a - np.array((0.0, 0.0, self.g)))  # thrust force wanted, NED
        R = quat_to_rotmat(q)
        T = float(-F @ R[:, 2])
        # desired body z axis along -F, yaw 0
        zd = -F / np.linalg.norm(F)
        xc = np.array((1.0, 0.0, 0.0))
        yd = np.cross(zd, xc)
        yd /= np.linalg.norm(yd)
        xd = np.cross(yd, zd)
        from uam_fc.geometry import rotmat_to_quat

        q_d = rotmat_to_quat(np.column_stack((xd, yd, zd)))
        e = quat_error(q_d, q)[1:4]
        torque = -2.0 * 2.0 * e - 0.4 * w
        f = self.mixer.mix(T, torque).thrusts
        return ActuatorCommand(t, self.mixer.thrust_to_command(f), True)


def _arm_trajectory(t):
    q = np.array((0.4 * math.sin(1.5 * t), -0.6 * (1.0 - math.cos(2.0 * t)), 0.5 * math.sin(2.5 * t)))
    qdot = np.array((0.6 * math.cos(1.5 * t), -1.2 * math.sin(2.0 * t), 1.25 * math.cos(2.5 * t)))
    return q, qdot


# ----------------------------------------------------------------------------------
# Configuration
# ----------------------------------------------------------------------------------
def test_plant_rejects_a_bad_engine_and_sensor_rate(vehicle):
    with pytest.raises(PlantError, match="engine"):
        Plant(vehicle, engine="bullet")
    with pytest.raises(WorldError, match="faster than the plant"):
        Plant(vehicle, World(sensors=SensorConfig(imu_rate_hz=2000.0)))


# ----------------------------------------------------------------------------------
# One step against the model it claims to integrate
# ----------------------------------------------------------------------------------
def test_rk4_engine_step_is_coupled_model_rk4_with_the_motor_and_servo_models(vehicle):
    plant = Plant(vehicle, _air_world(sensors=QUIET), engine="rk4")
    rng = np.random.default_rng(3)
    x0 = plant.state
    x0[3:6] = rng.normal(scale=0.3, size=3)
    x0[10:13] = rng.normal(scale=0.3, size=3)
    x0[13:16] = (0.2, -0.4, 0.3)
    x0[16:19] = (0.5, -0.2, 0.1)
    plant.reset(x0)
    u = np.array((0.5, 0.6, 0.55, 0.45))
    q_sp = np.array((0.25, -0.3, 0.2))
    qdot_sp = np.array((0.1, 0.0, -0.1))
    plant.step(ActuatorCommand(0.0, u, True), ArmCommand(0.0, q_sp, qdot_sp))
    mixer = Mixer(vehicle)
    alpha = 1.0 - math.exp(-1e-3 / vehicle.motor.time_constant)
    w = alpha * mixer.command_to_speed(u)  # from standstill
    thrusts = vehicle.motor.thrust_coefficient * w * w
    s = vehicle.servos
    # the servo reference moves toward q_sp at up to max_speed
    q_ref = x0[13:16] + np.clip(q_sp - x0[13:16], -s.max_speed * 1e-3, s.max_speed * 1e-3)
    tau = np.clip(s.kp * (q_ref - x0[13:16]) + s.kd * (qdot_sp - x0[16:19]), -s.max_torque, s.max_torque)
    cm = CoupledModel(vehicle)
    expected = cm.rk4_step(x0, 1e-3, thrusts, tau)
    # The plant runs the same four RK4 stages over the model's M and bias but assembles the
    # right-hand side its own way (a few ulp apart at most); the solve amplifies that by up to
    # cond(M) (~5e3), and the step scales the accelerations' difference by dt.
    cond = float(np.linalg.cond(cm.mass_matrix(x0[13:16])))
    accel = float(np.max(np.abs(cm.derivatives(x0, thrusts, tau))))
    atol = ulps(16, np.max(np.abs(expected))) + 1e-3 * ulps(cond, accel)
    np.testing.assert_allclose(plant.state, expected, rtol=0, atol=atol)
    st = plant.status()
    # alpha (w_cmd - w) and k w^2: a few roundings, in the plant's order or numpy's
    np.testing.assert_allclose(st.rotor_thrusts, thrusts, rtol=ulps(8))
    # the servo law's two terms, each rounded, and their sum: a few roundings of their size
    terms = np.abs(s.kp * (q_ref - x0[13:16])) + np.abs(s.kd * (qdot_sp - x0[16:19]))
    np.testing.assert_allclose(st.joint_torques, tau, rtol=0, atol=ulps(16, np.max(terms)))
    assert st.steps == 1 and plant.t_s == pytest.approx(1e-3) and st.armed


# ----------------------------------------------------------------------------------
# Motors
# ----------------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ENGINES)
def test_motors_follow_a_first_order_lag_and_spin_down_when_disarmed(vehicle, engine):
    plant = Plant(vehicle, _air_world(sensors=QUIET), engine=engine)
    mixer = Mixer(vehicle)
    u = np.array((0.3, 0.5, 0.7, 0.9))
    w_cmd = mixer.command_to_speed(u)
    tau_m = vehicle.motor.time_constant
    plant.step(ActuatorCommand(0.0, u, True))
    for _ in range(19):
        plant.step()  # held command
    t = 20e-3
    np.testing.assert_allclose(plant.status().motor_speeds, w_cmd * (1 - math.exp(-t / tau_m)), rtol=1e-12)
    np.testing.assert_allclose(
        plant.status().rotor_thrusts, vehicle.motor.thrust_coefficient * plant.status().motor_speeds ** 2
    )
    w_before = plant.status().motor_speeds
    plant.step(ActuatorCommand(t, u, False))
    for _ in range(99):
        plant.step()
    np.testing.assert_allclose(plant.status().motor_speeds, w_before * math.exp(-0.1 / tau_m), rtol=1e-12)
    assert not plant.status().armed


def test_invalid_commands_are_dropped_and_counted(vehicle):
    plant = Plant(vehicle, _air_world(sensors=QUIET))
    plant.step(ActuatorCommand(0.0, np.full(4, 0.5), True))
    plant.step(ActuatorCommand(0.0, np.array((0.5, np.nan, 0.5, 0.5)), True))
    plant.step(ActuatorCommand(0.0, np.full(3, 0.5), True))
    plant.step(None, ArmCommand(0.0, np.array((0.0, np.inf, 0.0))))
    st = plant.status()
    assert st.rejected_actuator_commands == 2 and st.rejected_arm_commands == 1
    w_cmd = Mixer(vehicle).command_to_speed(0.5)
    a = 1.0 - math.exp(-1e-3 / vehicle.motor.time_constant)
    np.testing.assert_allclose(st.motor_speeds, w_cmd * (1 - (1 - a) ** 4), rtol=1e-12)  # the 0.5 command held


# ----------------------------------------------------------------------------------
# Servos
# ----------------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ENGINES)
def test_servos_reach_large_setpoint_steps_within_the_speed_limit(vehicle, engine):
    plant = Plant(vehicle, _air_world(sensors=QUIET), engine=engine)
    q_sp = np.array((0.8, -1.2, 1.0))
    plant.step(None, ArmCommand(0.0, q_sp))
    s = vehicle.servos
    peak_rate = 0.0
    for _ in range(2999):
        plant.step()
        assert np.all(np.abs(plant.status().joint_torques) <= s.max_torque + 1e-12)
        peak_rate = max(peak_rate, float(np.max(np.abs(plant.state[16:19]))))
    assert peak_rate < s.max_speed * 1.1, peak_rate
    assert peak_rate > s.max_speed * 0.8  # it did move as fast as allowed
    # Free fall: no gravity load on the servos, they settle on the setpoint.
    np.testing.assert_allclose(plant.state[13:16], q_sp, atol=1e-3)
    assert np.max(np.abs(plant.state[16:19])) < 1e-2


@pytest.mark.parametrize("engine", ENGINES)
def test_servo_torque_saturates_under_a_heavy_tip_load(vehicle, engine):
    # Base held by a rig; arm reaching forward, 20 N pushing the tool down: the servo needs
    # ~5 N m at joint 2, gives at most max_torque and yields.
    q0 = np.array((0.0, -1.2, 0.0))
    world = _air_world(
        sensors=QUIET, initial_q_arm=q0, disturbances=(Disturbance(t_start=0.0, force_ned=(0.0, 0.0, 20.0)),)
    )
    plant = Plant(vehicle, world, engine=engine)
    s = vehicle.servos
    peak = 0.0
    for _ in range(300):
        _hold_base(plant, vehicle, world.initial_p_ned)
        plant.step()
        tau = plant.status().joint_torques
        assert np.all(np.abs(tau) <= s.max_torque + 1e-12)
        peak = max(peak, float(np.max(np.abs(tau))))
    assert peak == pytest.approx(s.max_torque, abs=1e-12)
    assert plant.state[14] - q0[1] > 0.2  # joint 2 gave way toward hanging down


@pytest.mark.parametrize("engine", ENGINES)
def test_servo_setpoints_are_clipped_into_the_joint_limits(vehicle, engine):
    plant = Plant(vehicle, _air_world(sensors=QUIET), engine=engine)
    hi = np.array([j.limits[1] for j in vehicle.arm.joints])
    plant.step(None, ArmCommand(0.0, np.array((0.0, 5.0, 0.0))))
    for _ in range(3000):
        plant.step()
    assert plant.state[14] <= hi[1] + 0.02


# ----------------------------------------------------------------------------------
# Ground
# ----------------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ENGINES)
def test_vehicle_rests_on_the_ground_and_lands_from_a_drop(vehicle, engine):
    world = World(sensors=QUIET, initial_p_ned=(0.0, 0.0, -0.2), initial_q_arm=(0.0, -1.5, 2.5))
    plant = Plant(vehicle, world, engine=engine)
    z_max = -1.0
    for _ in range(2000):
        plant.step()
        z_max = max(z_max, float(plant.state[2]))
    x = plant.state
    # Rests: CoM at the ground (feet at FRD z = 0) to within the feet's sub-mm compression.
    weight = vehicle.total_mass * vehicle.gravity
    sink = weight / (4 * world.ground.stiffness)
    assert abs(x[2] - sink) < 2e-4, x[2]
    assert z_max < 0.01  # never sank through
    assert np.linalg.norm(x[3:6]) < 1e-3 and np.linalg.norm(x[10:13]) < 1e-2
    assert np.linalg.norm(x[0:2]) < 5e-3  # friction held it in place
    # The ground carries the weight: accelerometer reads -g along body z, body force = weight.
    imu = None
    while imu is None:
        imu = plant.step().imu
    np.testing.assert_allclose(imu.specific_force_frd, (0.0, 0.0, -vehicle.gravity), atol=2e-2)
    np.testing.assert_allclose(plant.true_disturbance().body_force_ned, (0.0, 0.0, -weight), atol=0.05)


@pytest.mark.parametrize("engine", ENGINES)
def test_vehicle_takes_off_and_climbs_to_a_setpoint(vehicle, engine):
    plant = Plant(vehicle, World(sensors=QUIET, initial_q_arm=(0.0, -1.5, 2.5)), engine=engine)
    ctrl = Stabilizer(vehicle, (0.0, 0.0, -0.5))
    for k in range(3000):
        plant.step(ctrl(k * 1e-3, plant.state))
    x = plant.state
    # (The test's PD stabilizer has no integral action: the folded arm's weight torque tilts
    # it and leaves a horizontal offset, so only height and rest are checked.)
    assert abs(x[2] + 0.5) < 0.03
    assert np.linalg.norm(x[3:6]) < 0.05
    assert np.all(plant.true_disturbance().body_force_ned == 0.0)  # off the ground


# ----------------------------------------------------------------------------------
# Environment: scheduled disturbance, wind
# ----------------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ENGINES)
def test_scheduled_tip_wrench_and_true_disturbance(vehicle, engine):
    F = np.array((0.0, 1.5, -0.5))
    N = np.array((0.0, 0.0, 0.3))
    world = _air_world(sensors=QUIET, disturbances=(Disturbance(t_start=0.05, t_end=0.1, force_ned=F, torque_ned=N),))
    plant = Plant(vehicle, world, engine=engine)
    plant.step(None, ArmCommand(0.0, np.array((0.3, -0.8, 0.9))))
    arm = Arm(vehicle.arm)
    for _k in range(1, 150):
        x = plant.state
        t = plant.t_s
        meas = plant.step()
        d = plant.true_disturbance()
        assert d.t_s == pytest.approx(t)
        active = 0.05 <= t < 0.1 - 1e-12
        if not active:
            assert np.all(d.f_tip_ned == 0.0) and np.all(d.torque_com_frd == 0.0)
            continue
        np.testing.assert_allclose(d.f_tip_ned, F)
        np.testing.assert_allclose(d.torque_tip_ned, N)
        R = quat_to_rotmat(x[6:10])
        r = R @ arm.forward_kinematics(x[13:16])
        np.testing.assert_allclose(d.torque_com_frd, R.T @ (N + np.cross(r, F)), atol=1e-12)
        np.testing.assert_allclose(d.force_frd, R.T @ F, atol=1e-12)
        assert not d.in_contact and np.all(d.contact_force_ned == 0.0)
        if meas.arm is not None:  # the wrist sensor sees the force (noise off)
            np.testing.assert_allclose(meas.arm.f_tip_frd, R.T @ F, atol=1e-12)


def test_tip_wrench_moves_the_vehicle_as_the_model_says(vehicle):
    """Both engines integrate the same tip wrench: after 0.3 s they agree (open loop)."""
    F = np.array((1.0, -0.5, 0.5))
    N = np.array((0.05, 0.1, -0.1))
    world = _air_world(sensors=QUIET, disturbances=(Disturbance(t_start=0.0, force_ned=F, torque_ned=N),))
    plants = [Plant(vehicle, world, engine=e) for e in ENGINES]
    for p in plants:
        p.step(None, ArmCommand(0.0, np.array((0.2, -0.5, 0.6))))
        for _ in range(299):
            p.step()
    a, b = (p.state for p in plants)
    assert np.linalg.norm(a[0:3] - plants[0].world.initial_p_ned) > 0.3  # free fall + push
    np.testing.assert_allclose(a[0:3], b[0:3], atol=1e-5)
    np.testing.assert_allclose(a[13:16], b[13:16], atol=1e-4)


@pytest.mark.parametrize("engine", ENGINES)
def test_wind_pushes_the_whole_vehicle(vehicle, engine):
    Fw = np.array((0.9, -0.4, 0.0))
    world = _air_world(sensors=QUIET, wind=Wind(force_ned=Fw))
    plant = Plant(vehicle, world, engine=engine)
    for _ in range(200):
        plant.step()
    # Total momentum grows as F t; the vehicle CoM (not the system CoM) tracks it closely
    # while the servos hold the arm.
    L, _ = CoupledModel(vehicle).momentum(plant.state)
    np.testing.assert_allclose(L[0:2], Fw[0:2] * 0.2, rtol=1e-3)
    np.testing.assert_allclose(plant.true_disturbance().body_force_ned, Fw, atol=1e-12)


# ----------------------------------------------------------------------------------
# Contact
# ----------------------------------------------------------------------------------
def _slide(vehicle, engine, press=0.002, seconds=3.0):
    """Hold the base with a stiff PD wrench and drag the tool across a plane 0.25 m below
    the CoM (IK target 2 mm into the surface), x from 0.05 to 0.18 m FRD, with a sideways wiggle."""
    arm = Arm(vehicle.arm)
    h = 0.25
    p0 = np.array((0.0, 0.0, -1.0))
    plane = ContactPlane(point_ned=(0.0, 0.0, p0[2] + h), normal_ned=(0.0, 0.0, -1.0), friction=0.3)
    world = _air_world(sensors=QUIET, contact_planes=(plane,))
    plant = Plant(vehicle, world, engine=engine)
    x = plant.state
    x[13:16] = arm.inverse_kinematics((0.05, 0.0, h - 0.01), q_seed=(0.0, -0.5, 0.5))
    plant.reset(x)
    out = {"t": [], "fn": [], "tool": [], "contact": [], "f_tip": []}
    dt = plant.dt
    for k in range(int(seconds / dt)):
        t = k * dt
        _hold_base(plant, vehicle, p0)
        x = plant.state
        s = min(max((t - 0.5) / 2.0, 0.0), 1.0)
        s = s * s * (3.0 - 2.0 * s)
        target = (0.05 + 0.13 * s, 0.03 * math.sin(2.0 * math.pi * s), h + press)
        q = arm.inverse_kinematics(target, q_seed=x[13:16])
        plant.step(None, ArmCommand(t, q))
        d = plant.true_disturbance()
        out["t"].append(t)
        out["fn"].append(d.contact_normal_force)
        out["contact"].append(d.in_contact)
        out["f_tip"].append(d.f_tip_ned)
        out["tool"].append(plant.tool_position_ned())
    return {k: np.array(v) for k, v in out.items()}, plane


@pytest.mark.parametrize("engine", ENGINES)
def test_sliding_tool_keeps_continuous_contact(vehicle, engine):
    r, plane = _slide(vehicle, engine)
    t, fn = r["t"], r["fn"]
    slide = (t > 0.5) & (t < 2.5)
    moved = r["tool"][slide][-1] - r["tool"][slide][0]
    assert moved[0] > 0.1  # the tool really slid ~13 cm
    assert np.all(r["contact"][t > 0.3])
    assert fn[slide].min() > 1.0, fn[slide].min()  # never drops to zero (or near it)
    assert 1.5 < fn[slide].mean() < 3.0  # pressing ~2 N
    assert fn[slide].std() < 0.5  # varies only slowly with the arm's posture ...
    smooth = np.convolve(fn, np.ones(51) / 51, mode="same")
    assert (fn - smooth)[slide].std() < 0.01  # ... and does not chatter
    # The tool rides on the surface: penetration = normal force / stiffness, about 1 mm.
    depth = r["tool"][slide][:, 2] - plane.point_ned[2]
    np.testing.assert_allclose(depth, fn[slide] / plane.stiffness, atol=2e-4)
    # Friction opposes the sliding (+x) motion: force along -x while moving forward.
    moving = (t > 1.2) & (t < 1.8)
    assert np.all(r["f_tip"][moving][:, 0] < 0.0)
    ratio = -r["f_tip"][moving][:, 0] / fn[moving]
    assert np.all(ratio <= plane.friction + 1e-9) and np.median(ratio) > 0.5 * plane.friction


def test_engines_agree_in_contact(vehicle):
    a, _ = _slide(vehicle, "mujoco", seconds=1.5)
    b, _ = _slide(vehicle, "rk4", seconds=1.5)
    np.testing.assert_allclose(a["fn"], b["fn"], atol=0.02)
    np.testing.assert_allclose(a["tool"], b["tool"], atol=2e-5)


# ----------------------------------------------------------------------------------
# Sensors
# ----------------------------------------------------------------------------------
def test_sensor_rates_noise_and_seed(vehicle):
    plant = Plant(vehicle, _air_world(), seed=42)
    counts = {"odometry": [], "imu": [], "arm": []}
    errs = {"p": [], "v": [], "att": [], "w": [], "g": [], "a": [], "q": [], "qdot": [], "f": []}
    accel = []
    for k in range(1, 2001):
        x_prev = plant.state
        m = plant.step()
        assert plant.sensors_due() is m
        x = plant.state
        if m.odometry is not None:
            counts["odometry"].append(k)
            o = m.odometry
            assert o.t_s == pytest.approx(plant.t_s)
            errs["p"].append(o.p_ned - x[0:3])
            errs["v"].append(o.v_ned - x[3:6])
            dq = quat_mul(quat_conj(x[6:10]), o.q_wxyz)
            assert abs(np.linalg.norm(o.q_wxyz) - 1.0) < 1e-12
            errs["att"].append(2.0 * dq[1:4] * np.sign(dq[0]))
            errs["w"].append(o.omega_frd - x[10:13])
        if m.imu is not None:
            counts["imu"].append(k)
            errs["g"].append(m.imu.omega_frd - x[10:13])
            R = quat_to_rotmat(x[6:10])
            a_true = R.T @ ((x[3:6] - x_prev[3:6]) / plant.dt - vehicle.g_ned)
            errs["a"].append(m.imu.specific_force_frd - a_true)
            accel.append(m.imu.specific_force_frd)
        if m.arm is not None:
            counts["arm"].append(k)
            errs["q"].append(m.arm.q - x[13:16])
            errs["qdot"].append(m.arm.qdot - x[16:19])
            errs["f"].append(m.arm.f_tip_frd)
    assert counts["odometry"] == list(range(4, 2001, 4))  # 250 Hz
    assert counts["imu"] == list(range(2, 2001, 2))  # 500 Hz
    assert counts["arm"] == list(range(2, 2001, 2))  # 500 Hz: the wrist sensor's rate, the joints with it
    c = SensorConfig()
    expected = {
        "p": c.position_noise,
        "v": c.velocity_noise,
        "att": c.attitude_noise,
        "w": c.gyro_noise,
        "g": c.gyro_noise,
        "a": c.accel_noise,
        "q": c.joint_angle_noise,
        "qdot": c.joint_rate_noise,
        "f": c.force_noise,
    }
    for key, sigma in expected.items():
        e = np.array(errs[key])
        assert np.all(np.abs(e.mean(axis=0)) < 4 * sigma / math.sqrt(len(e))), key
        assert np.all(np.abs(e.std(axis=0) / sigma - 1.0) < 0.2), (key, e.std(axis=0), sigma)
    # Free fall (no ground, disarmed): the accelerometer reads ~0, not gravity.
    assert np.linalg.norm(np.mean(accel, axis=0)) < 0.01


def test_sensor_noise_is_reproducible_per_seed(vehicle):
    def run(seed):
        p = Plant(vehicle, _air_world(), seed=seed)
        out = []
        for _ in range(40):
            m = p.step()
            if m.odometry is not None:
                out.append(m.odometry.p_ned)
        return np.array(out)

    np.testing.assert_array_equal(run(1), run(1))
    assert not np.allclose(run(1), run(2))


def test_zero_noise_gives_the_truth(vehicle):
    plant = Plant(vehicle, _air_world(sensors=QUIET))
    for _ in range(20):
        m = plant.step()
        x = plant.state
        if m.odometry is not None:
            np.testing.assert_array_equal(m.odometry.p_ned, x[0:3])
            np.testing.assert_allclose(m.odometry.q_wxyz, x[6:10], atol=ulps(16))  # zero noise, renormalised
        if m.arm is not None:
            np.testing.assert_array_equal(m.arm.q, x[13:16])


# ----------------------------------------------------------------------------------
# The two engines fly the same manoeuvre
# ----------------------------------------------------------------------------------
def test_mujoco_and_rk4_engines_fly_the_same_manoeuvre(vehicle):
    p_ref = np.array((0.3, -0.2, -1.2))
    plants = [Plant(vehicle, _air_world(sensors=QUIET), engine=e) for e in ENGINES]
    ctrl = Stabilizer(vehicle, p_ref)
    traj = {e: [] for e in ENGINES}
    for k in range(2000):
        t = k * 1e-3
        q, qdot = _arm_trajectory(t)
        for e, p in zip(ENGINES, plants):
            p.step(ctrl(t, p.state), ArmCommand(t, q, qdot))
            traj[e].append(p.state)
    a, b = (np.array(traj[e]) for e in ENGINES)
    # The manoeuvre did something: the vehicle moved toward p_ref and the arm swung.
    assert np.linalg.norm(a[-1, 0:3] - (0.0, 0.0, -1.0)) > 0.1
    assert np.ptp(a[:, 14]) > 0.8
    assert np.max(np.abs(a[:, 10:13])) > 0.05
    assert np.max(np.linalg.norm(a[:, 0:3] - b[:, 0:3], axis=1)) < 1e-3
    assert np.max(np.abs(a[:, 13:16] - b[:, 13:16])) < 1e-3
    print(
        f"engine difference over 2 s: position {np.max(np.linalg.norm(a[:, 0:3] - b[:, 0:3], axis=1)):.2e} m, "
        f"joints {np.max(np.abs(a[:, 13:16] - b[:, 13:16])):.2e} rad"
    )
