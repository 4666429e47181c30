"""The closed loop's plain-float fast paths agree with the straightforward formulations.

The tick is written for what it costs (docs/conventions.md, the hot-path rule): the navigation filter, the
arm's kinematics and IK, the 3x3 solve and the mixer run on Python floats, the plant keeps
its state between steps and holds commands, the sensors draw their noise in blocks. Each
test pins one of these to an independent reference (numpy/geometry formulas, LAPACK, a
per-sample random draw, a plant re-sent the same command) so a later speed-up cannot
change behaviour unnoticed.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from tolerances import ulps

from uam_fc.geometry import quat_from_euler, quat_mul, quat_normalize, quat_rotate
from uam_fc.messages import ActuatorCommand, ArmCommand, ImuSample, VehicleState
from uam_fc.model.arm import Arm, Unreachable
from uam_fc.model.mixer import Mixer
from uam_fc.nav import NavFilter, NavParams
from uam_fc.vectors import solve3 as _solve3

pytest.importorskip("mujoco")

from uam_sitl.plant import Plant  # noqa: E402
from uam_sitl.runner import RunOptions, run_mission  # noqa: E402
from uam_sitl.world import ContactPlane, SensorConfig, World  # noqa: E402

# Columns the metrics and figures read (the log may carry more).
_LOG_COLUMNS = (
    "t",
    "step_index",
    "step_kind",
    "airborne",
    "p_ned",
    "v_ned",
    "q_wxyz",
    "omega_frd",
    "q_arm",
    "q_sp",
    "p_ref_ned",
    "ee_ned",
    "ee_ref_ned",
    "ee_est_ned",
    "ee_tracking",
    "contact_step",
    "contact_normal_ned",
    "pressing",
    "in_contact",
    "contact_force_n",
    "contact_force_cmd_n",
    "contact_force_meas_n",
    "tau_est_frd",
    "tau_true_frd",
    "tau_hat_frd",
    "tau_ff_frd",
    "f_est_ned",
    "f_true_ned",
    "d_hat_ned",
    "f_ff_ned",
    "thrust_n",
    "motors",
    "mixer_saturated",
    "ik_limited",
    "t_plant",
    "phase",
    "tau_est_total_frd",
)
from uam_sitl.sensors import SensorSuite  # noqa: E402


# ----------------------------------------------------------------------------------
# Navigation filter
# ----------------------------------------------------------------------------------
class _ReferenceNav:
    """The navigation filter's equations written with the geometry helpers (numpy)."""

    def __init__(self, params: NavParams, g: float, K: np.ndarray):
        self.p, self.K, self.g = params, K, g
        self.init = False
        self.t_imu = self.t_odo = None

    def predict(self, imu: ImuSample) -> None:
        if not self.init:
            return
        if self.t_imu is None:
            self.t_imu = imu.t_s
            return
        dt = imu.t_s - self.t_imu
        self.t_imu = imu.t_s
        if not (0.0 < dt <= 0.05):
            return
        w = np.asarray(imu.omega_frd, dtype=float)
        rate = float(np.linalg.norm(w))
        if rate * dt < 1e-12:
            dq = np.concatenate(([1.0], 0.5 * w * dt))
        else:
            dq = np.concatenate(([math.cos(0.5 * rate * dt)], w * math.sin(0.5 * rate * dt) / rate))
        q = quat_mul(self.q, dq)
        self.q = q / np.linalg.norm(q)
        a = quat_rotate(self.q, imu.specific_force_frd) + np.array((0.0, 0.0, self.g))
        self.pos = self.pos + self.vel * dt + 0.5 * a * dt * dt
        self.vel = self.vel + a * dt

    def correct(self, odo: VehicleState) -> None:
        if not self.init:
            self.pos, self.vel = np.array(odo.p_ned, float), np.array(odo.v_ned, float)
            self.q = quat_normalize(odo.q_wxyz)
            self.init, self.t_odo = True, odo.t_s
            return
        dt = odo.t_s - self.t_odo
        self.t_odo = odo.t_s
        ep, ev = odo.p_ned - self.pos, odo.v_ned - self.vel
        K = self.K
        self.pos = self.pos + K[0, 0] * ep + K[0, 1] * ev
        self.vel = self.vel + K[1, 0] * ep + K[1, 1] * ev
        qe = quat_mul(self.q * np.array((1.0, -1.0, -1.0, -1.0)), odo.q_wxyz)
        if qe[0] < 0.0:
            qe = -qe
        k = min(1.0, max(dt, 1.0 / self.p.odometry_rate) / self.p.attitude_tau)
        self.q = quat_normalize(quat_mul(self.q, np.concatenate(([1.0], k * qe[1:]))))


def test_nav_filter_float_arithmetic_matches_the_numpy_formulation():
    rng = np.random.default_rng(7)
    # the filter without what issue 15 added (bias estimation, late-odometry handling): the
    # formulation this reference writes out
    params = dataclasses.replace(NavParams(), bias_estimation=False, delay_compensation=False)
    nav = NavFilter(params, 9.81)
    ref = _ReferenceNav(params, 9.81, nav.K)
    q_true = quat_from_euler(0.1, -0.2, 0.7)
    for k in range(600):
        t = 0.002 * k
        omega = rng.normal(0.0, 0.5, 3)
        imu = ImuSample(t, omega, np.array((0.0, 0.0, -9.81)) + rng.normal(0.0, 0.3, 3))
        nav.predict(imu)
        ref.predict(imu)
        if k % 2 == 0:
            q_meas = quat_normalize(quat_mul(q_true, np.concatenate(([1.0], rng.normal(0.0, 0.01, 3)))))
            odo = VehicleState(t, rng.normal(0.0, 1.0, 3), rng.normal(0.0, 0.3, 3), q_meas, omega)
            nav.correct(odo)
            ref.correct(odo)
    st = nav.state()
    assert isinstance(st.q_wxyz, np.ndarray) and st.q_wxyz.shape == (4,)
    np.testing.assert_allclose(st.p_ned, ref.pos, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(st.v_ned, ref.vel, rtol=0.0, atol=1e-12)
    # 900 updates rounded in a different order: the odometry corrections pull both attitudes to
    # the same measurements, so the differences stay at a few dozen ulp of 1 rather than growing
    np.testing.assert_allclose(st.q_wxyz, ref.q, rtol=0.0, atol=ulps(64))
    assert st.q_wxyz[0] >= 0.0 and abs(float(st.q_wxyz @ st.q_wxyz) - 1.0) < ulps(16)  # normalised each step


def test_nav_filter_float_entry_points_equal_the_message_ones():
    a, b = NavFilter(NavParams()), NavFilter(NavParams())
    q = quat_from_euler(0.0, 0.1, 0.2)
    for k in range(50):
        t = 0.002 * k
        odo = VehicleState(t, np.array((0.1 * k, 0.0, -1.0)), np.array((0.1, 0.0, 0.0)), q, np.array((0.0, 0.1, 0.0)))
        imu = ImuSample(t, np.array((0.01, 0.1, -0.02)), np.array((0.1, 0.0, -9.7)))
        a.correct(odo)
        a.predict(imu)
        b.correct_floats(t, odo.p_ned.tolist(), odo.v_ned.tolist(), odo.q_wxyz.tolist(), odo.omega_frd.tolist())
        b.predict_floats(t, imu.omega_frd.tolist(), imu.specific_force_frd.tolist())
    assert (a.p_ned, a.v_ned, a.q_wxyz, a.omega_frd, a.t_s) == (b.p_ned, b.v_ned, b.q_wxyz, b.omega_frd, b.t_s)


# ----------------------------------------------------------------------------------
# Arm kinematics and IK
# ----------------------------------------------------------------------------------
def test_arm_tuple_forms_equal_the_array_forms(vehicle):
    arm = Arm(vehicle.arm)
    rng = np.random.default_rng(11)
    n_solved = 0
    for _ in range(400):
        q = tuple(rng.uniform(-2.5, 1.1, 3).tolist())
        assert np.array_equal(np.array(arm.forward_kinematics_tuple(q)), arm.forward_kinematics(np.array(q)))
        assert np.array_equal(np.array(arm.jacobian_tuple(q)).reshape(3, 3), arm.jacobian(np.array(q)))
        target = rng.uniform(-0.35, 0.35, 3) + np.array((0.0, 0.0, 0.15))
        seed = rng.uniform(-2.0, 1.0, 3)
        try:
            expected = arm.inverse_kinematics(target, seed)
        except Unreachable:
            with pytest.raises(Unreachable):
                arm.inverse_kinematics_tuple(tuple(target.tolist()), tuple(seed.tolist()))
            continue
        got = arm.inverse_kinematics_tuple(tuple(target.tolist()), tuple(seed.tolist()))
        assert np.array_equal(np.array(got), expected)
        np.testing.assert_allclose(arm.forward_kinematics(expected), target, atol=1e-9)
        n_solved += 1
    assert n_solved > 50
    with pytest.raises(Unreachable, match="3 finite numbers"):
        arm.inverse_kinematics_tuple((0.1, math.nan, 0.2))


def test_arm_chain_memo_never_returns_another_configuration(vehicle):
    arm, fresh = Arm(vehicle.arm), Arm(vehicle.arm)
    qa, qb = (0.1, -0.5, 0.8), (-0.3, 0.2, -1.0)
    for q in (qa, qb, qa, qa, list(qb), qb):
        expected = fresh.jacobian(np.array(q))
        assert np.array_equal(np.array(arm.jacobian_tuple(q)).reshape(3, 3), expected)
        assert np.array_equal(arm.forward_kinematics(q), fresh.forward_kinematics(np.array(q)))


# ----------------------------------------------------------------------------------
# 3x3 solve and mixer
# ----------------------------------------------------------------------------------
def test_solve3_agrees_with_lapack_and_reports_singular_matrices():
    rng = np.random.default_rng(5)
    for _ in range(2000):
        A = rng.normal(size=(3, 3))
        if np.linalg.cond(A) > 1e6:
            continue
        b = rng.normal(size=3)
        x = _solve3(tuple(A.reshape(9).tolist()), tuple(b.tolist()))
        np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-9, atol=1e-12)
    # a zero leading entry needs the row exchange
    A = np.array(((0.0, 1.0, 2.0), (1.0, 0.0, 3.0), (4.0, -3.0, 8.0)))
    np.testing.assert_allclose(_solve3(tuple(A.reshape(9)), (1.0, 2.0, 3.0)), np.linalg.solve(A, (1.0, 2.0, 3.0)))
    assert _solve3((0.0,) * 9, (1.0, 2.0, 3.0)) is None
    assert _solve3((1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 1.0, 1.0), (1.0, 2.0, 3.0)) is None


def test_four_rotor_mixer_path_equals_the_general_path(vehicle):
    mixer = Mixer(vehicle)
    assert mixer.n == 4
    rng = np.random.default_rng(9)
    flags_seen = set()
    for _ in range(5000):
        thrust = float(rng.uniform(-5.0, 50.0))
        torque = (rng.normal(0.0, (1.5, 1.5, 0.2)) * rng.choice((0.01, 0.3, 1.0, 3.0))).tolist()
        fast = mixer.mix_floats(thrust, *torque)
        general = mixer._mix_general(thrust, *torque)
        assert fast[0] == general[0] and tuple(fast[1]) == tuple(general[1]) and fast[2:] == general[2:]
        res = mixer.mix(thrust, np.array(torque))
        assert res.thrusts.tolist() == fast[0] and res.achieved.tolist() == list(fast[1])
        flags_seen.add(fast[2:5])
    # every limit was exercised, alone and together
    assert len(flags_seen) >= 4
    with pytest.raises(ValueError, match="non-finite"):
        mixer.mix_floats(10.0, math.inf, 0.0, 0.0)


# ----------------------------------------------------------------------------------
# Plant and sensors
# ----------------------------------------------------------------------------------
def test_plant_holding_a_command_equals_resending_it(vehicle):
    world = World(
        ground=None,
        initial_p_ned=(0.0, 0.0, -1.0),
        initial_q_arm=(0.0, -1.0, 1.2),
        # the tool (about 0.66 m below the origin) starts 8 mm into the plane
        contact_planes=(ContactPlane(point_ned=(0.1, 0.0, -0.67), normal_ned=(0.0, 0.0, -1.0)),),
    )
    resend, hold = Plant(vehicle, world, seed=3), Plant(vehicle, world, seed=3)
    hover = float(Mixer(vehicle).thrust_to_command(vehicle.total_mass * vehicle.gravity / 4.0))
    rng = np.random.default_rng(1)
    act = arm = None
    touched = 0
    for k in range(600):
        if k % 2 == 0:
            act = ActuatorCommand(0.001 * k, np.clip(hover + rng.normal(0.0, 0.05, 4), 0.0, 1.0), True)
        if k % 10 == 0:
            arm = ArmCommand(0.001 * k, np.array((0.0, -1.0, 1.2)) + rng.normal(0.0, 0.2, 3), np.zeros(3))
        m_resend = resend.step(act, arm)
        m_hold = hold.step(act if k % 2 == 0 else None, arm if k % 10 == 0 else None)
        assert np.array_equal(resend.state, hold.state)
        touched += hold.true_disturbance().in_contact
        for name in ("odometry", "imu", "arm"):
            a, b = getattr(m_resend, name), getattr(m_hold, name)
            assert (a is None) == (b is None)
            if a is not None:
                for f in a.__dataclass_fields__:
                    assert np.array_equal(np.asarray(getattr(a, f)), np.asarray(getattr(b, f))), (k, name, f)
    assert np.array_equal(resend.tool_position_ned(), hold.tool_position_ned())
    # the state the plant keeps between steps is MuJoCo's
    m, d = hold.mujoco_model_data
    x = hold.state
    np.testing.assert_array_equal(x[0:3], d.qpos[0:3])
    np.testing.assert_array_equal(x[6:10], d.qpos[3:7])
    np.testing.assert_array_equal(x[13:16], d.qpos[7:10])
    np.testing.assert_array_equal(x[3:6], d.qvel[0:3])
    np.testing.assert_array_equal(x[10:13], d.qvel[3:6])
    np.testing.assert_array_equal(x[16:19], d.qvel[6:9])
    assert touched > 10  # the contact (tool kinematics every step) was exercised


def test_contact_quick_rejection_changes_nothing(vehicle):
    arm = Arm(vehicle.arm)
    rng = np.random.default_rng(2)
    reach = max(float(np.linalg.norm(arm.forward_kinematics(rng.uniform(-3.2, 3.2, 3)))) for _ in range(3000))
    assert reach <= arm.reach_bound and arm.reach_bound < 1.5 * reach
    # A patch the tool comes into reach of and touches while the vehicle sinks onto it.
    world = World(
        ground=None,
        initial_p_ned=(0.0, 0.0, -2.0),
        initial_q_arm=(0.0, -1.0, 1.2),
        contact_planes=(
            ContactPlane(point_ned=(0.1, 0.0, -1.3), normal_ned=(0.0, 0.0, -1.0), size=(0.4, 0.4), thickness=0.05),
        ),
    )
    quick, full = Plant(vehicle, world, seed=5), Plant(vehicle, world, seed=5)
    full.environment.tool_may_touch = lambda x: True  # always run the tool kinematics and the contact loop
    cmd = ActuatorCommand(0.0, np.full(4, 0.45), True)
    skipped = touched = 0
    for k in range(900):
        skipped += not quick.environment.tool_may_touch(list(quick.state_tuple()))
        quick.step(cmd)
        full.step(cmd)
        assert np.array_equal(quick.state, full.state), k
        a, b = quick.true_disturbance(), full.true_disturbance()
        for f in a.__dataclass_fields__:
            assert np.array_equal(np.asarray(getattr(a, f)), np.asarray(getattr(b, f))), (k, f)
        touched += a.in_contact
    assert skipped > 50 and touched > 10  # both branches were taken


def test_block_drawn_sensor_noise_equals_one_draw_per_sample():
    cfg = SensorConfig()
    suite = SensorSuite(cfg, seed=4, dt=1e-3)
    rng = np.random.default_rng(4)
    scale_odo = np.array(
        (cfg.position_noise,) * 3 + (cfg.velocity_noise,) * 3 + (cfg.attitude_noise,) * 3 + (cfg.gyro_noise,) * 3
    )
    scale_imu = np.array((cfg.gyro_noise,) * 3 + (cfg.accel_noise,) * 3)
    scale_arm = np.array((cfg.joint_angle_noise,) * 3 + (cfg.joint_rate_noise,) * 3 + (cfg.force_noise,) * 3)
    x = [0.1 * i for i in range(19)]
    x[6:10] = quat_from_euler(0.1, 0.2, 0.3).tolist()
    sf, f_tip = (0.1, -0.2, -9.7), (0.5, 0.0, -1.0)
    n_samples = 0
    for k in range(1, 1500):  # well past one block of 2048 normals
        m = suite.update(k, 1e-3 * k, x, sf, f_tip)
        if m.odometry is not None:
            n = rng.standard_normal(12) * scale_odo
            np.testing.assert_array_equal(m.odometry.p_ned, np.array(x[0:3]) + n[0:3])
            np.testing.assert_array_equal(m.odometry.v_ned, np.array(x[3:6]) + n[3:6])
            np.testing.assert_array_equal(m.odometry.omega_frd, np.array(x[10:13]) + n[9:12])
            n_samples += 1
        if m.imu is not None:
            n = rng.standard_normal(6) * scale_imu
            np.testing.assert_array_equal(m.imu.omega_frd, np.array(x[10:13]) + n[0:3])
            np.testing.assert_array_equal(m.imu.specific_force_frd, np.array(sf) + n[3:6])
            n_samples += 1
        if m.arm is not None:
            n = rng.standard_normal(9) * scale_arm
            np.testing.assert_array_equal(m.arm.q, np.array(x[13:16]) + n[0:3])
            np.testing.assert_array_equal(m.arm.qdot, np.array(x[16:19]) + n[3:6])
            np.testing.assert_array_equal(m.arm.f_tip_frd, np.array(f_tip) + n[6:9])
            n_samples += 1
    assert n_samples > 1000


# ----------------------------------------------------------------------------------
# The in-process loop
# ----------------------------------------------------------------------------------
def test_in_process_loop_is_deterministic_and_keeps_its_log_columns(tmp_path):
    from helpers import REPO

    mission = REPO / "config" / "missions" / "mission1.yaml"
    runs = [
        run_mission(
            mission, RunOptions(out_dir=tmp_path / f"run{i}", progress=False, write_figures=False, max_time_s=1.5)
        )
        for i in range(2)
    ]
    a, b = (r.log for r in runs)
    assert set(_LOG_COLUMNS) <= set(a)
    n = a["t"].size
    assert n > 100
    for name in _LOG_COLUMNS:
        assert np.array_equal(a[name], b[name], equal_nan=a[name].dtype.kind == "f"), name
        assert a[name].shape[0] == n
    for name in ("p_ned", "v_ned", "omega_frd", "q_arm", "q_sp", "ee_ned", "tau_est_frd", "f_est_ned"):
        assert a[name].shape == (n, 3) and a[name].dtype == np.float64, name
    assert a["q_wxyz"].shape == (n, 4) and a["motors"].shape == (n, 4)
    assert a["airborne"].dtype == bool and a["step_index"].dtype.kind == "i"
