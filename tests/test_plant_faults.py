"""Plant-side faults that must make the contact guard trip (issue 13): contact planes that
change in flight (``world.contact_planes[i].changes``: stiffness steps and ramps, the surface
moving along its normal) and a wrist force sensor that dies (``world.sensors.force_fault``).

The plane changes are checked on the environment with a fixed tool (the force written down
from ``k delta - c v_n``), then end to end on both engines: two plants identical but for a
change give the same true normal force before it and the changed one after it. The force
fault is checked on the sensor suite against a working one of the same seed, and through
the plant. Every bad key fails at load naming the file and the key path.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from tolerances import ulps

from uam_fc.config import ConfigError, load_vehicle
from uam_sitl.campaign.generators import GENERATORS, GenContext
from uam_sitl.environment import Environment
from uam_sitl.sensors import SensorSuite
from uam_sitl.world import (
    ContactPlane,
    ForceFault,
    PlaneChange,
    SensorConfig,
    World,
    WorldError,
    ramp_schedule,
    world_from_document,
)

from helpers import REPO

VP = load_vehicle(REPO / "config" / "vehicle.yaml")
UP = (0.0, 0.0, -1.0)  # a floor's normal (NED up)


# ----------------------------------------------------------------------------------
# The schedule: a pure function of time
# ----------------------------------------------------------------------------------
def test_ramp_schedule_steps_ramps_and_hands_over_mid_ramp():
    assert ramp_schedule(2.0, (), 5.0) == (2.0, 0.0)
    step = ((1.0, 0.0, 5.0),)
    assert ramp_schedule(2.0, step, 0.999) == (2.0, 0.0)
    assert ramp_schedule(2.0, step, 1.0) == (5.0, 0.0)  # from t_s on
    ramp = ((1.0, 2.0, 6.0),)  # 2 -> 6 over 1..3 s: 2 per s
    v, rate = ramp_schedule(2.0, ramp, 1.5)
    assert v == pytest.approx(3.0, rel=ulps(8)) and rate == 2.0
    assert ramp_schedule(2.0, ramp, 3.0) == (6.0, 0.0)
    assert ramp_schedule(2.0, ramp, 10.0) == (6.0, 0.0)
    # a second change at 2 s (value 4 reached) takes over: 4 -> 0 over 1 s
    two = ((1.0, 2.0, 6.0), (2.0, 1.0, 0.0))
    assert ramp_schedule(2.0, two, 1.5)[0] == pytest.approx(3.0, rel=ulps(8))
    v, rate = ramp_schedule(2.0, two, 2.5)
    assert v == pytest.approx(2.0, rel=ulps(16)) and rate == pytest.approx(-4.0, rel=ulps(16))
    assert ramp_schedule(2.0, two, 3.0) == (0.0, 0.0)


def test_a_change_leaves_what_it_does_not_give():
    plane = ContactPlane(
        point_ned=(0, 0, 0),
        normal_ned=UP,
        stiffness=1000.0,
        changes=(
            PlaneChange(t_s=1.0, ramp_s=2.0, stiffness=3000.0),
            PlaneChange(t_s=2.0, offset_m=-0.01),  # the stiffness ramp goes on through it
        ),
    )
    assert plane.state_at(0.5) == (1000.0, 0.0, 0.0)
    k, o, o_dot = plane.state_at(2.0)
    assert k == pytest.approx(2000.0, rel=ulps(8)) and o == -0.01 and o_dot == 0.0
    assert plane.state_at(3.5) == (3000.0, -0.01, 0.0)


# ----------------------------------------------------------------------------------
# The environment with the tool held still
# ----------------------------------------------------------------------------------
DEPTH = 0.002  # m, the tool's penetration into the plane as built
TOOL_FRD = (0.0, 0.0, 0.4)  # m, tool below the CoM (level vehicle: FRD = NED offsets)
R_LEVEL = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


def _env(plane: ContactPlane) -> tuple[Environment, list]:
    """An environment whose tool sits still ``DEPTH`` into ``plane`` (a floor at z = 0)."""
    env = Environment(VP, World(contact_planes=(plane,), ground=None), 0.5, lambda x, R: (TOOL_FRD, (0.0, 0.0, 0.0)))
    x = [0.0] * 19
    x[2] = DEPTH - TOOL_FRD[2]
    x[6] = 1.0
    return env, x


def _fn(env, x, t):
    w = env.wrench(t, x, R_LEVEL)
    return w.contact_normal_force_n, w.in_contact


def test_stiffness_step_and_ramp_change_the_true_force():
    k0 = 2000.0
    env, x = _env(
        ContactPlane(
            point_ned=(0, 0, 0),
            normal_ned=UP,
            stiffness=k0,
            damping=20.0,
            changes=(PlaneChange(t_s=1.0, stiffness=5000.0), PlaneChange(t_s=2.0, ramp_s=0.5, stiffness=1000.0)),
        )
    )
    assert _fn(env, x, 0.999)[0] == pytest.approx(k0 * DEPTH, rel=ulps(16))  # 4 N before
    assert _fn(env, x, 1.0)[0] == pytest.approx(5000.0 * DEPTH, rel=ulps(16))  # 10 N from t_s
    assert _fn(env, x, 2.25)[0] == pytest.approx(3000.0 * DEPTH, rel=ulps(64))  # half way 5000 -> 1000
    assert _fn(env, x, 9.0)[0] == pytest.approx(1000.0 * DEPTH, rel=ulps(16))
    # damping is not changed: a stiffened surface pushing on a tool moving into it
    v_in = 0.01
    env2 = Environment(VP, env.world, 0.5, lambda x, R: (TOOL_FRD, (0.0, 0.0, v_in)))
    assert env2.wrench(1.5, x, R_LEVEL).contact_normal_force_n == pytest.approx(
        5000.0 * DEPTH + 20.0 * v_in, rel=ulps(16)
    )


def test_a_receding_surface_unloads_the_tool_and_a_rising_one_loads_it():
    c = 20.0
    env, x = _env(
        ContactPlane(
            point_ned=(0, 0, 0),
            normal_ned=UP,
            stiffness=2000.0,
            damping=c,
            changes=(
                PlaneChange(t_s=1.0, ramp_s=0.2, offset_m=-0.003),  # recedes 3 mm at 15 mm/s
                PlaneChange(t_s=3.0, offset_m=0.001),  # back, and 1 mm out towards the tool
            ),
        )
    )
    assert _fn(env, x, 0.5) == (pytest.approx(4.0, rel=ulps(16)), True)
    # half way: 0.5 mm deep, the surface moving away at 15 mm/s pulls the damper
    fn, touching = _fn(env, x, 1.1)
    assert touching and fn == pytest.approx(2000.0 * 0.0005 - c * 0.015, rel=ulps(1e4))
    assert _fn(env, x, 1.2) == (0.0, False)  # gone: 1 mm clear of the tool
    assert _fn(env, x, 2.9) == (0.0, False)
    assert _fn(env, x, 3.0)[0] == pytest.approx(2000.0 * (DEPTH + 0.001), rel=ulps(64))


def test_a_patch_moved_along_its_normal_keeps_its_outline_and_thickness():
    plane = ContactPlane(
        point_ned=(0, 0, 0),
        normal_ned=UP,
        stiffness=1000.0,
        size=(0.2, 0.2),
        thickness=0.004,
        changes=(PlaneChange(t_s=1.0, offset_m=0.003),),
    )
    env, x = _env(plane)
    assert _fn(env, x, 0.0)[0] == pytest.approx(1000.0 * DEPTH, rel=ulps(16))
    assert _fn(env, x, 1.0) == (0.0, False)  # 5 mm deep in a 4 mm thick patch: beside it
    x[0] = 0.15  # outside the patch's outline: never touched
    assert _fn(env, x, 0.0) == (0.0, False)


def test_a_surface_rising_from_out_of_reach_is_not_skipped():
    # 0.3 m below the tool, the CoM 0.7 m above it: beyond the 0.5 m reach, skipped as built
    env, x = _env(
        ContactPlane(
            point_ned=(0, 0, 0),
            normal_ned=UP,
            stiffness=2000.0,
            damping=0.0,
            changes=(PlaneChange(t_s=1.0, offset_m=0.3 + DEPTH),),
        )
    )
    x[2] = -0.3 - TOOL_FRD[2]
    fixed, _ = _env(ContactPlane(point_ned=(0, 0, 0), normal_ned=UP))
    assert not fixed.tool_may_touch(x) and env.tool_may_touch(x)  # it may rise to the tool
    assert _fn(env, x, 0.5) == (0.0, False)
    assert _fn(env, x, 1.0)[0] == pytest.approx(2000.0 * DEPTH, rel=ulps(1e3))  # 2 mm out of 0.3 m


# ----------------------------------------------------------------------------------
# Through the plant, on every engine
# ----------------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ("mujoco", "rk4"))
def test_a_plane_change_reaches_the_true_force_on_each_engine(engine):
    if engine == "mujoco":
        pytest.importorskip("mujoco")
    from uam_sitl.plant import Plant

    free = World(ground=None, initial_p_ned=(0.0, 0.0, -1.0))
    tool = Plant(VP, free, engine="rk4").tool_position_ned()
    k0, t_change = 2000.0, 0.010

    def plant(*changes):
        # undamped, so the force is k times the (shared) depth: the vehicle falls freely
        plane = ContactPlane(
            point_ned=tool - np.array((0.0, 0.0, DEPTH)),
            normal_ned=UP,
            stiffness=k0,
            damping=0.0,
            friction=0.0,
            changes=changes,
        )
        return Plant(VP, World(contact_planes=(plane,), ground=None, initial_p_ned=(0.0, 0.0, -1.0)), engine=engine)

    base = plant()
    stiff = plant(PlaneChange(t_s=t_change, stiffness=3.0 * k0))
    away = plant(PlaneChange(t_s=t_change, offset_m=-0.01))
    for _ in range(round(t_change / 1e-3)):
        for p in (base, stiff, away):
            p.step()
        fb = base.true_disturbance().contact_normal_force
        assert fb > 0.0
        assert stiff.true_disturbance().contact_normal_force == fb  # the same arithmetic on the same state
        assert away.true_disturbance().contact_normal_force == fb
    np.testing.assert_array_equal(stiff.state, base.state)
    for p in (base, stiff, away):
        p.step()  # the step from t_change: the change applies
    fb = base.true_disturbance().contact_normal_force
    assert stiff.true_disturbance().contact_normal_force == pytest.approx(3.0 * fb, rel=ulps(64))
    assert away.true_disturbance().contact_normal_force == 0.0 and not away.true_disturbance().in_contact


# ----------------------------------------------------------------------------------
# The wrist force sensor dies
# ----------------------------------------------------------------------------------
F_TRUE = (1.0, -2.0, 3.0)


def _arm_samples(fault: ForceFault | None, steps=100):
    """(t, q, qdot, f) of every arm sample of a suite at 100 Hz (joints and wrist) over ``steps``
    1 ms steps."""
    suite = SensorSuite(SensorConfig(force_fault=fault, wrist_rate_hz=100.0), seed=5, dt=1e-3)
    x = [0.1 * i for i in range(19)]
    out = []
    for k in range(1, steps + 1):
        m = suite.update(k, k * 1e-3, x, (0.0, 0.0, -9.81), F_TRUE)
        if m.arm is not None:
            out.append((m.arm.t_s, m.arm.q, m.arm.qdot, m.arm.f_tip_frd))
    return out


@pytest.mark.parametrize("mode", ("nan", "freeze", "zero"))
def test_force_fault_from_its_time_on_and_not_before(mode):
    t_fault = 0.05
    good = _arm_samples(None)
    bad = _arm_samples(ForceFault(t_s=t_fault, mode=mode))
    assert [s[0] for s in bad] == [s[0] for s in good]
    before = [k for k, s in enumerate(good) if s[0] < t_fault - 1e-9]
    after = [k for k, s in enumerate(good) if s[0] >= t_fault - 1e-9]
    assert len(before) == 4 and len(after) == 6  # samples at 0.01 .. 0.04 s, then 0.05 .. 0.10 s
    for k in range(len(good)):
        # joints untouched, and the noise stream too: bit-identical to the working sensor
        np.testing.assert_array_equal(bad[k][1], good[k][1])
        np.testing.assert_array_equal(bad[k][2], good[k][2])
    for k in before:
        np.testing.assert_array_equal(bad[k][3], good[k][3])
    assert not np.allclose(good[after[0]][3], good[before[-1]][3])  # the noise moves a working reading
    for k in after:
        f = bad[k][3]
        if mode == "nan":
            assert np.all(np.isnan(f))
        elif mode == "zero":
            np.testing.assert_array_equal(f, 0.0)  # noise-free
        else:
            np.testing.assert_array_equal(f, good[before[-1]][3])  # the last reading before the fault


def test_a_force_sensor_frozen_from_the_start_reads_zero():
    for s in _arm_samples(ForceFault(t_s=0.0, mode="freeze"), steps=30):
        np.testing.assert_array_equal(s[3], 0.0)


def test_the_plant_reads_its_world_force_fault():
    from uam_sitl.plant import Plant

    world = World(ground=None, sensors=SensorConfig(force_fault=ForceFault(t_s=0.02, mode="nan"), wrist_rate_hz=100.0))
    plant = Plant(VP, world, engine="rk4")
    readings = []
    for _ in range(40):
        m = plant.step()
        if m.arm is not None:
            readings.append((m.arm.t_s, bool(np.all(np.isfinite(m.arm.f_tip_frd))), bool(np.all(np.isfinite(m.arm.q)))))
    assert [(round(t, 3), f) for t, f, _ in readings] == [(0.01, True), (0.02, False), (0.03, False), (0.04, False)]
    assert all(q for _, _, q in readings)


def test_the_sensors_generator_keeps_a_force_fault():
    doc = {
        "mission": {"name": "x", "steps": [{"type": "takeoff", "altitude": 1.0}]},
        "world": {"sensors": {"force_fault": {"t_s": 3.0, "mode": "zero"}}},
    }
    gen = GENERATORS["sensors"]({"noise_scale": 2.0}, "camp.yaml", "vary.sensors")
    gen.apply(np.random.default_rng(0), doc, GenContext(VP, "camp.yaml"))
    world = world_from_document(doc, "run.yaml")
    assert world.sensors.force_fault == ForceFault(t_s=3.0, mode="zero")
    assert world.sensors.force_noise == pytest.approx(0.1, rel=ulps(4))


# ----------------------------------------------------------------------------------
# Loading: the keys, and every error naming its key path
# ----------------------------------------------------------------------------------
BASE = {
    "world": {
        "contact_planes": [
            {
                "point": [0.0, 0.0, 0.0],
                "normal": [0.0, 0.0, -1.0],
                "stiffness": 2000,
                "damping": 20,
                "friction": 0.3,
                "changes": [{"t_s": 1.0, "stiffness": 8000}, {"t_s": 2.5, "ramp_s": 0.5, "offset": -0.02}],
            }
        ],
        "sensors": {"force_noise": 0.02, "force_fault": {"t_s": 4.0, "mode": "freeze"}},
    }
}


def test_changes_and_force_fault_load():
    w = world_from_document(copy.deepcopy(BASE), "m.yaml")
    assert w.contact_planes[0].changes == (
        PlaneChange(t_s=1.0, stiffness=8000.0),
        PlaneChange(t_s=2.5, ramp_s=0.5, offset_m=-0.02),
    )
    assert w.sensors.force_fault == ForceFault(t_s=4.0, mode="freeze") and w.sensors.force_noise == 0.02
    plain = world_from_document(
        {
            "world": {
                "contact_planes": [dict(BASE["world"]["contact_planes"][0], changes=[])],
                "sensors": {"force_fault": None},
            }
        },
        "m.yaml",
    )
    assert plain.contact_planes[0].changes == () and plain.sensors.force_fault is None
    assert world_from_document({}, "m.yaml").sensors.force_fault is None


def _with(path, value):
    doc = copy.deepcopy(BASE)
    node = doc["world"]
    for k in path[:-1]:
        node = node[k]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return doc


_DELETE = object()
CP = ("contact_planes", 0, "changes")
LOAD_CASES = [
    ("out of order", CP + (1, "t_s"), 0.5, "world.contact_planes[0].changes[1].t_s", "must be > changes[0].t_s (1.0)"),
    ("same time", CP + (1, "t_s"), 1.0, "world.contact_planes[0].changes[1].t_s", "must be > changes[0].t_s"),
    ("negative time", CP + (0, "t_s"), -1.0, "world.contact_planes[0].changes[0].t_s", "must be >= 0.0"),
    ("no time", CP + (0, "t_s"), _DELETE, "world.contact_planes[0].changes[0].t_s", "missing key"),
    ("negative ramp", CP + (1, "ramp_s"), -0.1, "world.contact_planes[0].changes[1].ramp_s", "must be >= 0.0"),
    ("zero stiffness", CP + (0, "stiffness"), 0.0, "world.contact_planes[0].changes[0].stiffness", "must be > 0.0"),
    ("offset not a number", CP + (1, "offset"), "up", "world.contact_planes[0].changes[1].offset", "must be a number"),
    (
        "nothing changed",
        CP + (0, "stiffness"),
        _DELETE,
        "world.contact_planes[0].changes[0]",
        "give stiffness and/or offset",
    ),
    ("unknown change key", CP + (0, "damping"), 5.0, "world.contact_planes[0].changes[0]", "unknown key(s): damping"),
    ("changes not a list", CP, {"t_s": 1.0}, "world.contact_planes[0].changes", "must be a list"),
    (
        "fault mode",
        ("sensors", "force_fault", "mode"),
        "stuck",
        "world.sensors.force_fault.mode",
        "must be one of nan, freeze, zero",
    ),
    ("fault time", ("sensors", "force_fault", "t_s"), -2.0, "world.sensors.force_fault.t_s", "must be >= 0.0"),
    (
        "fault without mode",
        ("sensors", "force_fault", "mode"),
        _DELETE,
        "world.sensors.force_fault.mode",
        "missing key",
    ),
    ("unknown fault key", ("sensors", "force_fault", "axis"), 1, "world.sensors.force_fault", "unknown key(s): axis"),
    ("fault not a mapping", ("sensors", "force_fault"), "nan", "world.sensors.force_fault", "must be a mapping"),
]


@pytest.mark.parametrize("name, path, value, key_path, fragment", LOAD_CASES, ids=[c[0] for c in LOAD_CASES])
def test_bad_changes_and_force_faults_name_their_key(name, path, value, key_path, fragment):
    with pytest.raises(ConfigError) as exc:
        world_from_document(_with(path, value), "m.yaml")
    msg = str(exc.value)
    assert msg.startswith(f"m.yaml: {key_path}: "), msg
    assert fragment in msg, msg


def test_the_dataclasses_validate_changes_and_faults():
    with pytest.raises(WorldError, match="give stiffness and/or offset"):
        PlaneChange(t_s=1.0)
    with pytest.raises(WorldError, match="changes.stiffness"):
        PlaneChange(t_s=1.0, stiffness=-1.0)
    with pytest.raises(WorldError, match="offset_m"):
        PlaneChange(t_s=1.0, offset_m=math.inf)
    with pytest.raises(WorldError, match=r"changes\[1\].t_s: must be > changes\[0\].t_s"):
        ContactPlane(
            point_ned=(0, 0, 0),
            normal_ned=UP,
            changes=(PlaneChange(t_s=2.0, offset_m=0.1), PlaneChange(t_s=1.0, offset_m=0.0)),
        )
    with pytest.raises(WorldError, match="changes\\[0\\]: must be a PlaneChange"):
        ContactPlane(point_ned=(0, 0, 0), normal_ned=UP, changes=({"t_s": 1.0},))
    with pytest.raises(WorldError, match="force_fault.mode"):
        ForceFault(t_s=1.0, mode="stuck")
    with pytest.raises(WorldError, match="force_fault: must be a ForceFault"):
        SensorConfig(force_fault={"t_s": 1.0, "mode": "nan"})
