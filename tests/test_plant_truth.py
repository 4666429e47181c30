"""The plant's truth apart from the controller's belief: world.vehicle, world.vehicle_errors,
world.payloads, the plant overlay, and the true non-rotor wrench the plant logs.

Each perturbation is checked through what the plant does (a total mass from the vertical
acceleration under a known thrust, a rotor's thrust, the motor lag, a servo torque, the yaw
acceleration for a torque, the torque a CoM offset gives in a static hover); the logged
non-rotor wrench against an independent static balance; the loaders' messages against the
file and key; and the controller's side against any trace of these keys.
"""

from __future__ import annotations

import copy
import math
import re

import numpy as np
import pytest
import yaml

from uam_fc.config import ConfigError, load_vehicle
from uam_fc.geometry import rotmat9
from uam_fc.messages import ActuatorCommand, ArmCommand
from uam_fc.mission import load_mission
from uam_fc.model.arm import Arm
from uam_fc.model.mixer import Mixer

pytest.importorskip("mujoco")

from test_mission import _set, write  # noqa: E402
from tolerances import ulps  # noqa: E402

from uam_sitl.plant import Plant  # noqa: E402
from uam_sitl.plant_log import plant_log_row  # noqa: E402
from uam_sitl.vehicle_truth import apply_errors, combine_link_with_payloads, plant_vehicle, with_payloads  # noqa: E402
from uam_sitl.world import Disturbance, Payload, SensorConfig, VehicleErrors, World, WorldError, load_world  # noqa: E402

from helpers import REPO  # noqa: E402

ENGINES = ("mujoco", "rk4")
MISSIONS = REPO / "config" / "missions"
PLANTS = REPO / "config" / "plants"
QUIET = SensorConfig(
    position_noise=0.0,
    velocity_noise=0.0,
    attitude_noise=0.0,
    gyro_noise=0.0,
    accel_noise=0.0,
    joint_angle_noise=0.0,
    joint_rate_noise=0.0,
    force_noise=0.0,
)
# Motors that reach their command within one step (alpha = 1 - exp(-100) is 1.0 in double):
# the thrust of every step is then known exactly.
FAST = 1e-5


def _world(errors: VehicleErrors | None = None, **kw) -> World:
    """Free space, vehicle 1 m up, no sensor noise, fast motors unless ``errors`` says otherwise."""
    kw.setdefault("ground", None)
    kw.setdefault("initial_p_ned", (0.0, 0.0, -1.0))
    kw.setdefault("sensors", QUIET)
    return World(vehicle_errors=errors or VehicleErrors(motor_time_constant=FAST), **kw)


def _command(vp, thrusts, t=0.0) -> ActuatorCommand:
    """The command for per-rotor ``thrusts`` (N) through the vehicle file's motor map (the
    thrust scale of the world acts after it, as a weaker rotor would)."""
    return ActuatorCommand(t, Mixer(vp).thrust_to_command(np.asarray(thrusts, dtype=float)), True)


def _vertical_mass(plant, vp, n: int, thrust_total: float = 14.0) -> float:
    """The total mass (kg) the plant flies, from its vertical acceleration over ``n`` steps
    under equal rotor thrusts summing to ``thrust_total`` (N), level with the arm hanging:
    ``M = T / (g - a_z)``. Constant forces and a rigidly hanging arm: both integrators are
    exact for it, up to round-off."""
    cmd = _command(vp, np.full(4, thrust_total / 4))
    v0 = plant.state[5]
    for _ in range(n):
        plant.step(cmd)
    a_z = (plant.state[5] - v0) / (n * plant.dt)
    return float(np.sum(plant.status().rotor_thrusts)) / (vp.gravity - a_z)


# ----------------------------------------------------------------------------------
# Each perturbation changes the truth as it says
# ----------------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ENGINES)
def test_mass_scales_and_a_payload_change_the_mass_the_thrust_carries(vehicle, engine):
    m_body, m_arm = vehicle.mass, vehicle.arm.mass
    nominal = Plant(vehicle, _world(), engine=engine)
    heavier = Plant(
        vehicle, _world(VehicleErrors(mass_scale=1.12, arm_mass_scale=1.25, motor_time_constant=FAST)), engine=engine
    )
    # The round-off of 10 steps of an exact integration, through g - a_z (~2 m/s^2): far below 1e-9.
    assert _vertical_mass(nominal, vehicle, 10) == pytest.approx(m_body + m_arm, rel=1e-9)
    assert _vertical_mass(heavier, vehicle, 10) == pytest.approx(1.12 * m_body + 1.25 * m_arm, rel=1e-9)
    # An 80 g payload at the tool, released at 10 ms: its weight while held, not after.
    payload = Payload(mass=0.08, t_grasp=0.0, t_release=0.010, inertia=(2e-5, 2e-5, 2e-5))
    plant = Plant(vehicle, _world(payloads=(payload,)), engine=engine)
    assert plant.payload_held and plant_log_row(plant)["payload_held"]
    assert _vertical_mass(plant, vehicle, 10) == pytest.approx(m_body + m_arm + 0.08, rel=1e-9)
    assert plant.payload_held  # the 10th step started at 9 ms
    assert _vertical_mass(plant, vehicle, 10) == pytest.approx(m_body + m_arm, rel=1e-9)
    assert not plant.payload_held and not plant_log_row(plant)["payload_held"]


def test_thrust_scale_weakens_one_rotor_and_the_vehicle_rolls_and_pitches_toward_it(vehicle):
    errors = VehicleErrors(thrust_scale=(1.0, 0.9, 1.0, 1.0), motor_time_constant=FAST)
    weak, nominal = (Plant(vehicle, _world(e), engine="rk4") for e in (errors, None))
    cmd = _command(vehicle, np.full(4, 4.5))
    for _ in range(5):
        weak.step(cmd)
        nominal.step(cmd)
    f_weak, f_nom = weak.status().rotor_thrusts, nominal.status().rotor_thrusts
    # k_f * 0.9 rounded once more than k_f: a couple of ulps on the product
    np.testing.assert_allclose(f_weak[1], 0.9 * f_nom[1], rtol=ulps(8))
    assert np.array_equal(f_weak[[0, 2, 3]], f_nom[[0, 2, 3]])  # the same arithmetic
    # rotor 2 sits rear left (x, y = -0.159, -0.159): less lift there rolls left and pitches up
    wx, wy, _ = weak.state[10:13]
    assert wx < -1e-4 and wy > 1e-4
    assert np.max(np.abs(nominal.state[10:13])) < 1e-12


def test_motor_time_constant_replaces_the_motor_lag(vehicle):
    tau = 0.03
    plant = Plant(vehicle, _world(VehicleErrors(motor_time_constant=tau)), engine="rk4")
    u = np.array((0.3, 0.5, 0.7, 0.9))
    w_cmd = Mixer(vehicle).command_to_speed(u)
    plant.step(ActuatorCommand(0.0, u, True))
    for _ in range(29):
        plant.step()
    # w_n = w_cmd (1 - (1 - alpha)^n) with 1 - alpha = exp(-dt / tau): 30 roundings of a lag
    np.testing.assert_allclose(plant.status().motor_speeds, w_cmd * (1.0 - math.exp(-0.030 / tau)), rtol=1e-12)
    assert vehicle.motor.time_constant != tau  # the vehicle file's lag would give another speed
    assert not np.allclose(plant.status().motor_speeds, w_cmd * (1.0 - math.exp(-0.030 / vehicle.motor.time_constant)))


def test_servo_kp_scale_changes_the_servo_torque_for_an_error(vehicle):
    q_sp = np.array((0.004, -0.003, 0.002))  # within one step of the servo's reference ramp
    taus = []
    for scale in (1.0, 0.7):
        plant = Plant(vehicle, _world(VehicleErrors(servo_kp_scale=scale)), engine="rk4")
        plant.step(None, ArmCommand(0.0, q_sp, np.zeros(3)))
        taus.append(plant.status().joint_torques)
    # at rest, from q = 0: tau = kp * scale * q_sp, one or two roundings
    np.testing.assert_allclose(taus[0], vehicle.servos.kp * q_sp, rtol=ulps(8))
    np.testing.assert_allclose(taus[1], vehicle.servos.kp * 0.7 * q_sp, rtol=ulps(8))


@pytest.mark.parametrize("engine", ENGINES)
def test_inertia_scale_changes_the_yaw_acceleration_for_a_torque(vehicle, engine):
    # Yaw: joint 1 turns about the body's z axis with no servo torque at rest, so over the
    # first step the body alone takes the torque, J_zz omegadot_z = torque_z (the joint's
    # viscous friction, 0.01 N m s/rad on a relative rate of ~1e-3 rad/s, is 2e-4 of it).
    torque_z = 0.05
    rates = {}
    for s_z in (1.0, 1.25):  # with x, y at 1.2: Izz <= Ixx + Iyy still
        errors = VehicleErrors(inertia_scale=(1.2, 1.2, s_z), motor_time_constant=FAST)
        plant = Plant(vehicle, _world(errors), engine=engine)
        plant.set_external_body_wrench(torque_ned=(0.0, 0.0, torque_z))
        plant.step()
        rates[s_z] = plant.state[12] / plant.dt
        assert rates[s_z] == pytest.approx(torque_z / (s_z * vehicle.inertia[2, 2]), rel=1e-3)
    assert rates[1.0] / rates[1.25] == pytest.approx(1.25, rel=1e-3)


def test_inertia_scale_is_a_diagonal_congruence_and_must_stay_physical(vehicle):
    import dataclasses

    I = np.array(((0.03, 0.002, -0.001), (0.002, 0.031, 0.0015), (-0.001, 0.0015, 0.05)))
    vp = dataclasses.replace(vehicle, inertia=I)
    s = (1.1, 1.3, 0.9)
    out = apply_errors(vp, VehicleErrors(inertia_scale=s)).inertia
    S = np.diag(np.sqrt(s))
    np.testing.assert_allclose(out, S @ I @ S, rtol=ulps(8))  # a product or two per entry
    assert np.array_equal(np.diag(out), np.array(s) * np.diag(I))  # s * I_aa, computed as that
    # Izz scaled by 1.5 on this flat body breaks the triangle inequality: no rigid body has it.
    with pytest.raises(WorldError, match="inertia_scale"):
        Plant(vehicle, World(vehicle_errors=VehicleErrors(inertia_scale=(1.0, 1.0, 1.5))))


def test_a_nominal_world_flies_the_mission_vehicle_itself(vehicle):
    plant = Plant(vehicle, World())
    assert plant.true_vp is vehicle and plant_vehicle(vehicle, World()) is vehicle
    assert with_payloads(vehicle, ()) is vehicle


def test_errors_move_rotors_mount_and_links_as_documented(vehicle):
    c = np.array((0.005, -0.004, 0.002))
    off = ((0.0, 0.001, 0.0), (0.002, 0.0, 0.0), (0.0, 0.0, -0.003))
    tvp = apply_errors(vehicle, VehicleErrors(com_offset_frd=c, arm_mass_scale=1.25, arm_com_offset=off))
    for r, r0 in zip(tvp.rotors, vehicle.rotors):
        np.testing.assert_array_equal(r.position_frd, r0.position_frd - c)
        assert r.spin == r0.spin
    np.testing.assert_array_equal(tvp.arm.mount_position, vehicle.arm.mount_position - c)
    for lk, lk0, o in zip(tvp.arm.links, vehicle.arm.links, off):
        assert lk.mass == 1.25 * lk0.mass
        np.testing.assert_array_equal(lk.com, lk0.com + np.array(o))
        np.testing.assert_array_equal(lk.inertia, lk0.inertia)
    assert tvp.mass == vehicle.mass and np.array_equal(tvp.inertia, vehicle.inertia)


def test_a_payload_combines_with_link_3_by_the_parallel_axis_theorem(vehicle):
    link, tool = vehicle.arm.links[2], vehicle.arm.tool
    payloads = (Payload(mass=0.08, com=(0.01, 0.0, -0.02), inertia=(2e-5, 3e-5, 4e-5)), Payload(mass=0.05))
    out = combine_link_with_payloads(link, tool, payloads)
    parts = [(link.mass, np.asarray(link.com), np.asarray(link.inertia))]
    parts += [(p.mass, np.asarray(tool) + p.com, np.diag(p.inertia)) for p in payloads]
    assert out.mass == pytest.approx(sum(m for m, _, _ in parts), rel=ulps(4))
    # Independent reference: mass moments and inertia about the frame-3 origin, summed part by part.
    np.testing.assert_allclose(out.mass * out.com, sum(m * c for m, c, _ in parts), rtol=ulps(16))

    def about_origin(m, c, Ic):
        return Ic + m * (float(c @ c) * np.eye(3) - np.outer(c, c))

    expected = sum(about_origin(*p) for p in parts)
    np.testing.assert_allclose(
        about_origin(out.mass, out.com, out.inertia), expected, rtol=0, atol=ulps(64, np.max(np.abs(expected)))
    )


def test_mujoco_payload_set_at_run_time_equals_the_combined_link_compiled(vehicle):
    payload = Payload(mass=0.08, com=(0.01, 0.0, 0.02), inertia=(2e-5, 3e-5, 4e-5))
    held = Plant(vehicle, _world(payloads=(payload,)))
    combined = Plant(with_payloads(vehicle, (payload,)), _world())
    x0 = held.state
    x0[10:13] = (0.3, -0.2, 0.1)
    x0[13:16] = (0.3, -0.6, 0.8)
    x0[16:19] = (0.5, -0.4, 0.2)
    cmd, arm = _command(vehicle, (4.0, 5.0, 4.5, 5.5)), ArmCommand(0.0, np.array((0.2, -0.5, 0.9)), np.zeros(3))
    for plant in (held, combined):
        plant.reset(x0)
        for _ in range(20):
            plant.step(cmd, arm)
    a, b = held.state, combined.state
    moved = np.max(np.abs(b - x0))
    # the same rigid bodies, summed by MuJoCo in two ways: round-off of 20 steps
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, moved))
    assert moved > 1e-3


def test_engines_agree_with_a_payload_and_it_changes_the_arm_motion(vehicle):
    payload = Payload(mass=0.08, com=(0.0, 0.0, 0.0), inertia=(2e-5, 2e-5, 2e-5))
    worlds = {"held": _world(payloads=(payload,)), "none": _world()}
    x = {}
    for name, engine in (("held", "mujoco"), ("held", "rk4"), ("none", "mujoco")):
        plant = Plant(vehicle, worlds[name], engine=engine)
        cmd = _command(vehicle, np.full(4, 4.6))
        for k in range(200):
            q = np.array((0.0, -0.8 * math.sin(10.0 * k * 1e-3), 0.0))
            plant.step(cmd, ArmCommand(0.0, q, np.zeros(3)))
        x[name, engine] = plant.state
    engines = np.max(np.abs(x["held", "mujoco"][13:19] - x["held", "rk4"][13:19]))
    effect = np.max(np.abs(x["held", "mujoco"][13:19] - x["none", "mujoco"][13:19]))
    # MuJoCo's RK4 and the plant's RK4 on the coupled model integrate the same equations with
    # the same scheme and step: they differ by round-off (1e-14 measured), the payload by 0.6 rad/s.
    assert engines < 1e-10 and effect > 0.1, (engines, effect)


# ----------------------------------------------------------------------------------
# The true non-rotor wrench
# ----------------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ENGINES)
def test_nonrotor_wrench_is_the_arm_weight_about_the_true_com_plus_a_tip_torque_in_full(vehicle, engine):
    """A static hover with the arm hanging: the rotors hold the whole vehicle with a CoM offset,
    then also a tip torque about x (no joint axis: the arm stays rigid). Everything is at rest,
    so the non-rotor torque on the body is the arm's and payload's weight about the true body
    CoM plus the tip torque, and the non-rotor force their weight."""
    c = np.array((0.005, -0.004, 0.0))
    payload = Payload(mass=0.08, com=(0.02, 0.0, 0.0))  # 2 cm past the tool along the hanging arm
    tip = np.array((0.3, 0.0, 0.0))
    t_tip = 0.020
    world = _world(
        VehicleErrors(com_offset_frd=c, motor_time_constant=FAST),
        payloads=(payload,),
        disturbances=(Disturbance(t_start=t_tip, torque_ned=tip),),
    )
    plant = Plant(vehicle, world, engine=engine)
    g = vehicle.gravity
    # Independent of the plant: the vehicle file's arm at q = 0, every point moved by -c.
    arm = Arm(vehicle.arm)
    points = [(lk.mass, r - c) for lk, r in zip(vehicle.arm.links, arm.link_com_frd(np.zeros(3)))]
    R3, o3 = arm.frames(np.zeros(3))
    points.append((payload.mass, o3[2] + R3[2] @ (np.asarray(vehicle.arm.tool) + payload.com) - c))
    m_hanging = sum(m for m, _ in points)
    weight_torque = sum(np.cross(r, (0.0, 0.0, m * g)) for m, r in points)
    assert np.linalg.norm(weight_torque) > 0.01  # the offset makes it non-trivial
    # Rotor thrusts for [total thrust, roll, pitch, yaw] at the true rotor positions.
    A = np.array(
        [
            [1.0, -(r.position_frd[1] - c[1]), r.position_frd[0] - c[0], r.spin * vehicle.motor.torque_coefficient]
            for r in vehicle.rotors
        ]
    ).T
    weight = (vehicle.mass + m_hanging) * g

    def hover(extra_torque):
        return np.linalg.solve(A, np.array((weight, *(-(weight_torque + extra_torque))[0:2], 0.0)))

    rows = {}
    for k in range(40):
        t = k * 1e-3
        plant.step(_command(vehicle, hover(tip if t >= t_tip else np.zeros(3)), t))
        if k + 1 in (10, 40):
            rows[k + 1] = plant_log_row(plant)
    x = plant.state
    assert np.max(np.abs(x[3:6])) < 1e-9 and np.max(np.abs(x[10:13])) < 1e-9 and np.max(np.abs(x[16:19])) < 1e-9
    # Static: the rates stay at the round-off of the balance, so the finite differences give
    # that round-off back (a few ulp of the torques and forces that cancel, ~1e-16 measured);
    # 1000 ulp covers the sums of a dozen such terms in either engine.
    scale = np.max(np.abs(weight_torque)) + 0.3
    for k, extra in ((10, np.zeros(3)), (40, tip)):
        row = rows[k]
        np.testing.assert_allclose(row["tau_nonrotor_true_frd"], weight_torque + extra, rtol=0, atol=ulps(1000, scale))
        np.testing.assert_allclose(
            row["f_nonrotor_true_ned"], (0.0, 0.0, m_hanging * g), rtol=0, atol=ulps(1000, weight)
        )
        assert row["payload_held"]
    # the environment's own column sees only the tip torque
    np.testing.assert_allclose(rows[40]["tau_true_frd"], tip, rtol=0, atol=ulps(16, 0.3))


@pytest.mark.parametrize("engine", ENGINES)
def test_nonrotor_wrench_is_undefined_before_the_first_step_then_holds_the_body_wrench(vehicle, engine):
    plant = Plant(vehicle, _world(), engine=engine)
    torque, force = plant.true_nonrotor_wrench_tuple()
    assert all(math.isnan(v) for v in torque + force)
    assert all(math.isnan(v) for v in plant_log_row(plant)["tau_nonrotor_true_frd"])
    # Rotors off, a vertical body force (along the hanging arm: it stays rigid) and a yaw
    # torque (joint 1 decouples the arm over a step from rest). The whole vehicle accelerates
    # at g + F / M, so the arm takes its share of F and the body keeps m_body F / M.
    f_up = np.array((0.0, 0.0, -6.0))
    plant.set_external_body_wrench(force_ned=f_up, torque_ned=(0.0, 0.0, 0.02))
    plant.step()
    nr = plant.true_nonrotor_wrench()
    # exact for a rigid vertical motion: the round-off of m (a - g) with a ~ 6 m/s^2 (1000 ulp of
    # the weight it nearly cancels, as above)
    np.testing.assert_allclose(
        nr.force_ned,
        f_up * vehicle.mass / vehicle.total_mass,
        rtol=0,
        atol=ulps(1000, vehicle.total_mass * vehicle.gravity),
    )
    assert nr.torque_frd[2] == pytest.approx(0.02, rel=1e-3)  # joint 1's viscous friction: 2e-4 of it
    np.testing.assert_allclose(nr.torque_frd[0:2], 0.0, rtol=0, atol=ulps(1000, 0.02))
    assert nr.t_s == plant.t_s


# ----------------------------------------------------------------------------------
# Loading: world keys, the overlay, messages naming file and key
# ----------------------------------------------------------------------------------
def test_shipped_overlays_load_over_the_missions():
    m1 = MISSIONS / "mission1.yaml"
    base = load_world(m1)
    w = load_world(m1, PLANTS / "model_errors.yaml")
    e = w.vehicle_errors
    assert (e.mass_scale, e.inertia_scale, e.arm_mass_scale) == (1.12, (1.15, 1.15, 1.15), 1.25)
    assert e.thrust_scale == (0.95,) * 4 and e.motor_time_constant == 0.03
    np.testing.assert_array_equal(e.com_offset_frd, (0.005, -0.004, 0.0))
    (p,) = w.payloads
    assert (p.t_grasp, p.t_release, p.mass) == (0.0, None, 0.08)
    np.testing.assert_array_equal(p.inertia, (2e-5, 2e-5, 2e-5))
    # keys the overlay does not give stay the mission's
    assert repr(w.disturbances) == repr(base.disturbances) and w.seed == base.seed == 1
    nominal = load_world(m1, PLANTS / "nominal.yaml")
    assert nominal.vehicle_errors.nominal and nominal.payloads == () and nominal.vehicle is None
    assert repr(nominal) == repr(base)


BASE = {
    "mission": {"name": "unit", "steps": [{"type": "takeoff", "altitude": 1.0}]},
    "world": {
        "seed": 3,
        "sensors": {"gyro_noise": 0.01, "arm_rate": 50},
        "disturbances": [{"t_start": 5.0, "torque_ned": [0.3, 0.0, 0.0]}],
        "vehicle_errors": {"mass_scale": 1.1, "thrust_scale": 0.9},
        "payloads": [{"t_grasp": 1.0, "t_release": 2.0, "mass": 0.05}],
    },
}


@pytest.fixture
def doc():
    return copy.deepcopy(BASE)


def test_overlay_replaces_world_keys_one_by_one(tmp_path, doc):
    path = write(tmp_path, doc)
    overlay = write(tmp_path, {"world": {"sensors": {"force_noise": 0.0}, "payloads": []}}, "plant.yaml")
    w = load_world(path, overlay)
    assert w.payloads == ()  # replaced
    assert w.sensors == SensorConfig(force_noise=0.0)  # replaced whole: the mission's gyro_noise is gone
    assert w.vehicle_errors.mass_scale == 1.1 and w.vehicle_errors.thrust_scale == (0.9,) * 4  # kept
    assert w.seed == 3 and len(w.disturbances) == 1
    # the mission's own world
    m = load_world(path)
    assert m.sensors.gyro_noise == 0.01 and m.payloads[0].held(1.5) and not m.payloads[0].held(2.0)


def test_world_vehicle_is_loaded_relative_to_its_file_and_flown(tmp_path, doc, vehicle_path):
    data = yaml.safe_load(vehicle_path.read_text())
    data["vehicle"]["mass"] = 2.0
    (tmp_path / "vehicles").mkdir()
    (tmp_path / "vehicles" / "heavy.yaml").write_text(yaml.safe_dump(data))
    (tmp_path / "plants").mkdir()
    overlay = write(tmp_path / "plants", {"world": {"vehicle": "../vehicles/heavy.yaml"}}, "heavy.yaml")
    doc["world"]["vehicle"] = "vehicles/heavy.yaml"
    for w in (load_world(write(tmp_path, doc)), load_world(write(tmp_path, {"world": {}}), overlay)):
        assert w.vehicle.mass == 2.0
    vp = load_vehicle(vehicle_path)
    plant = Plant(vp, load_world(write(tmp_path, doc)), engine="rk4")
    assert plant.vp is vp and plant.true_vp.mass == pytest.approx(2.0 * 1.1)  # errors apply to it


VE = ("world", "vehicle_errors")
PL = ("world", "payloads")
ERRORS = [
    ("mass scale", _set(VE, {"mass_scale": 0.0}), "world.vehicle_errors.mass_scale", "must be > 0.0"),
    ("mass scale nan", _set(VE, {"mass_scale": float("nan")}), "world.vehicle_errors.mass_scale", "must be finite"),
    (
        "inertia scale length",
        _set(VE, {"inertia_scale": [1.0, 1.0]}),
        "world.vehicle_errors.inertia_scale",
        "must be a list of 3 numbers",
    ),
    (
        "inertia scale",
        _set(VE, {"inertia_scale": [1.0, -1.0, 1.0]}),
        "world.vehicle_errors.inertia_scale[1]",
        "must be > 0.0",
    ),
    (
        "com offset",
        _set(VE, {"com_offset_frd": [0.0, "x", 0.0]}),
        "world.vehicle_errors.com_offset_frd[1]",
        "must be a number",
    ),
    (
        "arm com offset count",
        _set(VE, {"arm_com_offset": [[0, 0, 0], [0, 0, 0]]}),
        "world.vehicle_errors.arm_com_offset",
        "must be a list of 3 vectors",
    ),
    (
        "arm com offset vector",
        _set(VE, {"arm_com_offset": [[0, 0, 0], [0, 0], [0, 0, 0]]}),
        "world.vehicle_errors.arm_com_offset[1]",
        "must be a list of 3 numbers",
    ),
    (
        "thrust scale length",
        _set(VE, {"thrust_scale": [1.0, 1.0, 1.0]}),
        "world.vehicle_errors.thrust_scale",
        "must be a list of 4 numbers",
    ),
    ("thrust scale", _set(VE, {"thrust_scale": -0.9}), "world.vehicle_errors.thrust_scale", "must be > 0.0"),
    ("motor lag", _set(VE, {"motor_time_constant": 0.0}), "world.vehicle_errors.motor_time_constant", "must be > 0.0"),
    ("kp scale", _set(VE, {"servo_kp_scale": 0.0}), "world.vehicle_errors.servo_kp_scale", "must be > 0.0"),
    ("unknown error", _set(VE, {"drag_scale": 1.0}), "world.vehicle_errors", "unknown key(s): drag_scale"),
    ("payload mass", _set(PL, [{"t_grasp": 1.0}]), "world.payloads[0].mass", "missing key"),
    (
        "payload release",
        _set(PL, [{"t_grasp": 1.0, "t_release": 1.0, "mass": 0.1}]),
        "world.payloads[0].t_release",
        "must be > t_grasp (1.0) or null",
    ),
    (
        "payload inertia",
        _set(PL, [{"mass": 0.1, "inertia": [1e-5, 1e-5, 3e-5]}]),
        "world.payloads[0].inertia",
        "no rigid body",
    ),
    ("payload com", _set(PL, [{"mass": 0.1, "com": [0.0, 0.0]}]), "world.payloads[0].com", "must be a list of 3"),
    ("payloads not a list", _set(PL, {"mass": 0.1}), "world.payloads", "must be a list"),
    ("vehicle file", _set(("world", "vehicle"), "nowhere.yaml"), "world.vehicle", "vehicle file not found"),
]


@pytest.mark.parametrize("name, mutate, key_path, fragment", ERRORS, ids=[c[0] for c in ERRORS])
def test_bad_truth_keys_name_the_file_and_key(tmp_path, doc, name, mutate, key_path, fragment):
    mutate(doc)
    path = write(tmp_path, doc)
    with pytest.raises(ConfigError) as exc:
        load_world(path)
    assert str(exc.value).startswith(f"{path}: {key_path}: "), str(exc.value)
    assert fragment in str(exc.value), str(exc.value)
    # the same key in an overlay over a good mission: the overlay is named
    key = key_path.split(".")[1].split("[")[0]
    good = write(tmp_path, BASE, "good.yaml")
    overlay = write(tmp_path, {"world": {key: doc["world"][key]}}, "overlay.yaml")
    with pytest.raises(ConfigError) as exc:
        load_world(good, overlay)
    assert str(exc.value).startswith(f"{overlay}: {key_path}: "), str(exc.value)


@pytest.mark.parametrize(
    "overlay, key_path, fragment",
    [
        ({"mission": {}, "world": {}}, "<top>", "unknown key(s): mission"),
        ({"vehicle_errors": {}}, "<top>", "unknown key(s): vehicle_errors"),
        ({"world": [1]}, "world", "must be a mapping"),
        ({"world": {"gravity": 9.81}}, "world", "unknown key(s): gravity"),
    ],
)
def test_bad_overlay_is_named(tmp_path, doc, overlay, key_path, fragment):
    path = write(tmp_path, overlay, "plant.yaml")
    with pytest.raises(ConfigError) as exc:
        load_world(write(tmp_path, doc), path)
    assert str(exc.value).startswith(f"{path}: {key_path}: ") and fragment in str(exc.value), str(exc.value)


def test_the_overlay_reaches_both_transports(tmp_path):
    from uam_sitl.plant_process import build_parser, resolve_config
    from uam_sitl.runner import RunOptions, run_mission

    m1, overlay = MISSIONS / "mission1.yaml", PLANTS / "model_errors.yaml"
    cfg = resolve_config(
        build_parser().parse_args(["--mission", str(m1), "--plant", str(overlay), "--arm-cmd-rate", "100"])
    )
    assert cfg.world.vehicle_errors.mass_scale == 1.12 and len(cfg.world.payloads) == 1
    res = run_mission(
        m1,
        RunOptions(
            out_dir=tmp_path / "out",
            plant_path=overlay,
            engine="mujoco",
            progress=False,
            write_figures=False,
            max_time_s=0.2,
        ),
    )
    assert res.log["payload_held"].all()
    # The in-process log starts at the controller's first outer-loop tick, after the plant's
    # first steps: the non-rotor wrench (NaN before the first step) is known on every row.
    assert np.isfinite(res.log["tau_nonrotor_true_frd"]).all()


# ----------------------------------------------------------------------------------
# The controller's side never sees any of it
# ----------------------------------------------------------------------------------
def test_the_controller_source_never_reads_the_world():
    src = REPO / "src" / "uam_fc"
    hits = {}
    for path in sorted(src.rglob("*.py")):
        text = path.read_text()
        # the plant's keys by name, the plant's package, and the world: key as a string
        for pattern in (
            r"vehicle_errors",
            r"t_grasp",
            r"t_release",
            r"mass_scale",
            r"thrust_scale",
            r"[\"']payloads[\"']",
            r"^\s*(from|import)\s+uam_sitl",
            r"[\"']world[\"']",
        ):
            for m in re.finditer(pattern, text, re.MULTILINE):
                line = text[: m.start()].count("\n") + 1
                hits.setdefault(f"{path.relative_to(src)}:{line}", text.splitlines()[line - 1].strip())
    # the only mention of the world key: the mission loader dropping it unread
    assert len(hits) == 1, hits
    ((where, line),) = hits.items()
    assert where.startswith("mission.py:") and line.startswith('top.raw("world", None)'), hits


def test_load_mission_skips_the_plant_truth_keys(tmp_path, doc):
    doc["world"]["vehicle"] = "no/such/vehicle.yaml"  # not even opened: the world is the plant's
    mf = load_mission(write(tmp_path, doc))
    assert mf.mission.name == "unit" and len(mf.mission.steps) == 1
    text = repr(mf)
    assert "vehicle_errors" not in text and "payload" not in text and "mass_scale" not in text


def test_truth_dataclasses_validate_their_fields():
    assert VehicleErrors().nominal and not VehicleErrors(servo_kp_scale=0.9).nominal
    assert VehicleErrors(thrust_scale=0.95).thrust_scale == (0.95,) * 4
    for bad in (
        dict(mass_scale=0.0),
        dict(inertia_scale=(1.0, 1.0)),
        dict(thrust_scale=(1.0, -1.0, 1.0, 1.0)),
        dict(com_offset_frd=(0.0, math.nan, 0.0)),
        dict(arm_com_offset=((0, 0, 0),)),
        dict(motor_time_constant=0.0),
        dict(servo_kp_scale=math.inf),
    ):
        with pytest.raises(WorldError, match=f"vehicle_errors.{next(iter(bad))}"):
            VehicleErrors(**bad)
    with pytest.raises(WorldError, match="payload.t_release"):
        Payload(mass=0.1, t_grasp=2.0, t_release=1.0)
    with pytest.raises(WorldError, match="payload.inertia"):
        Payload(mass=0.1, inertia=(1.0, 1.0, 3.0))
    with pytest.raises(WorldError, match="payload.mass"):
        Payload(mass=0.0)
    with pytest.raises(WorldError, match=r"world.payloads\[0\]"):
        World(payloads=({"mass": 0.1},))
    with pytest.raises(WorldError, match="world.vehicle_errors"):
        World(vehicle_errors={"mass_scale": 1.1})
    held = Payload(mass=0.1, t_grasp=1.0, t_release=2.0)
    assert [held.held(t) for t in (0.5, 1.0, 1.999, 2.0)] == [False, True, True, False]


def test_odometry_and_logged_position_are_the_airframe_point_not_the_true_com(vehicle):
    """With a CoM offset c the plant's state is the true CoM, but odometry (a marker fixed to
    the airframe) and the logged ``p_ned`` are at the point the controller believes is the
    CoM: p - R c, v - R (omega x c). The true CoM is logged as ``p_com_ned``."""
    c = np.array((0.005, -0.004, 0.002))
    plant = Plant(vehicle, _world(VehicleErrors(com_offset_frd=c, motor_time_constant=FAST)), engine="rk4")
    x0 = plant.state
    x0[6:10] = (math.cos(0.3), math.sin(0.3), 0.0, 0.0)  # rolled 0.6 rad
    x0[10:13] = (0.4, -0.2, 0.7)  # spinning
    plant.reset(x0)
    odo = None
    for _ in range(4):  # odometry at 250 Hz: the 4th step
        odo = plant.step().odometry or odo
    x = plant.state
    R = np.array(rotmat9(*x[6:10])).reshape(3, 3)
    p_a = x[0:3] - R @ c
    v_a = x[3:6] - R @ np.cross(x[10:13], c)
    np.testing.assert_allclose(odo.p_ned, p_a, rtol=0, atol=ulps(8, 2.0))
    np.testing.assert_allclose(odo.v_ned, v_a, rtol=0, atol=ulps(8, 2.0))
    row = plant_log_row(plant)
    np.testing.assert_allclose(row["p_ned"], p_a, rtol=0, atol=ulps(8, 2.0))
    np.testing.assert_array_equal(row["p_com_ned"], x[0:3])  # a copy of the state
    assert np.linalg.norm(np.asarray(row["p_ned"]) - x[0:3]) > 0.005  # the offset shows
