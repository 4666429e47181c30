"""uam_sitl.world: the world section of a mission file parsed once into the plant's schema.

The shipped worlds load; defaults are the dataclasses'; the file's units are converted
(degrees, air velocity to force); every bad key fails at load with a ConfigError naming the
file and the key path; the dataclasses reject bad values when built in code."""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest
from test_mission import _delete, _set, write  # the same document mutations
from tolerances import ulps

from uam_fc.config import ConfigError
from uam_sitl.world import (
    WIND_DRAG,
    ContactPlane,
    Disturbance,
    Ground,
    SensorConfig,
    Wind,
    World,
    WorldError,
    load_world,
    world_from_document,
)

from helpers import REPO

MISSIONS = REPO / "config" / "missions"

BASE = {
    "mission": {"name": "unit", "steps": [{"type": "takeoff", "altitude": 1.0}]},
    "world": {
        "seed": 3,
        "contact_planes": [
            {"point": [1.15, 0.0, -0.74], "normal": [0.0, 0.0, -1.0], "stiffness": 3000, "damping": 20, "friction": 0.3}
        ],
        "disturbances": [{"t_start": 5.0, "t_end": 6.0, "torque_ned": [0.3, 0.0, 0.0]}],
    },
}


@pytest.fixture
def doc():
    return copy.deepcopy(BASE)


def load_doc(tmp_path, doc) -> World:
    return load_world(write(tmp_path, doc))


# ---------------------------------------------------------------------------------------
# The shipped worlds
# ---------------------------------------------------------------------------------------
def test_mission1_world_is_the_thesis_tip_torque():
    w = load_world(MISSIONS / "mission1.yaml")
    (dist,) = w.disturbances
    np.testing.assert_array_equal(dist.torque_ned, [0.3, 0.0, 0.0])  # about NED x, not y (DESIGN pitfall)
    np.testing.assert_array_equal(dist.force_ned, [0.0, 0.0, 0.0])
    assert dist.at == "end_effector" and dist.t_end is None
    assert w.contact_planes == ()
    assert w.sensors.attitude_noise == math.radians(0.1)  # the loader's own conversion of 0.1: exact


def test_mission2_world_is_a_finite_table():
    w = load_world(MISSIONS / "mission2.yaml")
    (cp,) = w.contact_planes
    np.testing.assert_array_equal(cp.normal_ned, [0.0, 0.0, -1.0])
    assert cp.size is not None and cp.thickness == 0.1 and w.disturbances == ()


# ---------------------------------------------------------------------------------------
# Values, defaults, conversions, immutability
# ---------------------------------------------------------------------------------------
def test_base_world_values_and_defaults(tmp_path, doc):
    w = load_doc(tmp_path, doc)
    assert w.seed == 3 and w.contact_planes[0].size is None
    # an infinite plane touches at any depth: the file's thickness applies to patches only
    assert w.contact_planes[0].thickness == math.inf
    assert w.disturbances[0].active(5.0) and w.disturbances[0].active(5.99) and not w.disturbances[0].active(6.0)
    assert not w.disturbances[0].active(4.99)
    np.testing.assert_array_equal(w.initial_p_ned, [0.0, 0.0, 0.0])
    assert w.sensors == SensorConfig()  # every sensor key defaulted to the dataclass's
    assert w.sensors.odometry_rate_hz == 250.0 and w.sensors.imu_rate_hz == 500.0 and w.sensors.force_noise == 0.05
    assert w.wind is None and w.ground == Ground()


def test_world_is_optional_and_defaults(tmp_path, doc):
    del doc["world"]
    w = load_doc(tmp_path, doc)
    assert w.seed == 0 and w.contact_planes == () and w.disturbances == ()
    assert w.sensors == SensorConfig() and w.sensors.position_noise == 0.001 and w.wind is None
    assert w.ground == Ground() and w.initial_yaw == 0.0
    assert world_from_document({"mission": {}}).seed == 0  # the mission section is not read here


def test_patch_size_thickness_and_initial_state(tmp_path, doc):
    cp = doc["world"]["contact_planes"][0]
    cp.update(size=[0.4, 0.2], thickness=0.05, normal=[0.0, 3.0, -4.0])
    doc["world"]["initial"] = {"p_ned": [1.0, 2.0, -0.5], "yaw": 0.5, "q_arm": [0.1, -0.2, 0.3]}
    w = load_doc(tmp_path, doc)
    plane = w.contact_planes[0]
    np.testing.assert_allclose(plane.normal_ned, [0.0, 0.6, -0.8], atol=ulps(4))  # a norm and a division
    assert plane.size == (0.4, 0.2) and plane.thickness == 0.05
    np.testing.assert_allclose(plane.u_ned, [1.0, 0.0, 0.0], atol=ulps(16))  # NED north projected, normalised
    np.testing.assert_array_equal(w.initial_p_ned, [1.0, 2.0, -0.5])
    assert w.initial_yaw == 0.5
    np.testing.assert_array_equal(w.initial_q_arm, [0.1, -0.2, 0.3])


def test_sensor_keys_and_attitude_in_degrees(tmp_path, doc):
    doc["world"]["sensors"] = {
        "odometry_rate": 100,
        "gyro_rate": 250,
        "arm_rate": 50,
        "attitude_noise_deg": 0.5,
        "joint_noise": 0.002,
        "force_noise": 0.0,
    }
    s = load_doc(tmp_path, doc).sensors
    assert (s.odometry_rate_hz, s.imu_rate_hz, s.arm_rate_hz) == (100.0, 250.0, 50.0)
    assert s.attitude_noise == math.radians(0.5) and s.joint_angle_noise == 0.002 and s.force_noise == 0.0


def test_wind_air_velocity_becomes_a_drag_force(tmp_path, doc):
    doc["world"]["wind"] = {"mean_ned": [2.0, -1.0, 0.0], "gust_std": 0.5, "gust_time_constant": 2.0}
    wind = load_doc(tmp_path, doc).wind
    np.testing.assert_array_equal(wind.force_ned, np.array([2.0, -1.0, 0.0]) * WIND_DRAG)
    np.testing.assert_array_equal(wind.gust_ned, np.array([0.5 * math.sqrt(2.0), 0.0, 0.0]) * WIND_DRAG)
    assert wind.gust_frequency_hz == 1.0 / (2.0 * math.pi * 2.0)
    doc["world"]["wind"] = {"gust_std": 0.0}
    assert load_doc(tmp_path, doc).wind is None  # calm


def test_thickness_of_an_infinite_plane_is_checked_and_ignored(tmp_path, doc):
    doc["world"]["contact_planes"][0]["thickness"] = 0.05
    assert load_doc(tmp_path, doc).contact_planes[0].thickness == math.inf


def test_nullable_keys_accept_null(tmp_path, doc):
    doc["world"]["disturbances"][0]["t_end"] = None
    doc["world"]["contact_planes"][0]["size"] = None
    w = load_doc(tmp_path, doc)
    assert w.disturbances[0].t_end is None and w.disturbances[0].active(1e9)
    assert w.contact_planes[0].size is None


def test_world_is_immutable(tmp_path, doc):
    w = load_doc(tmp_path, doc)
    with pytest.raises(dataclasses.FrozenInstanceError):
        w.seed = 4
    with pytest.raises(ValueError):
        w.contact_planes[0].normal_ned[2] = 1.0
    with pytest.raises(ValueError):
        w.disturbances[0].torque_ned[0] = 1.0


# ---------------------------------------------------------------------------------------
# Every kind of error: file and key named
# ---------------------------------------------------------------------------------------
W = ("world",)
CASES = [
    (
        "stiffness",
        _set(W + ("contact_planes", 0, "stiffness"), 0.0),
        "world.contact_planes[0].stiffness",
        "must be > 0.0",
    ),
    (
        "no stiffness",
        _delete(W + ("contact_planes", 0, "stiffness")),
        "world.contact_planes[0].stiffness",
        "missing key",
    ),
    (
        "friction",
        _set(W + ("contact_planes", 0, "friction"), -0.1),
        "world.contact_planes[0].friction",
        "must be >= 0.0",
    ),
    (
        "world zero normal",
        _set(W + ("contact_planes", 0, "normal"), [0, 0, 0]),
        "world.contact_planes[0].normal",
        "must be a non-zero vector",
    ),
    (
        "u_axis along the normal",
        _set(W + ("contact_planes", 0, "u_axis"), [0, 0, 1]),
        "world.contact_planes[0].u_axis",
        "parallel to the normal",
    ),
    (
        "plane size",
        _set(W + ("contact_planes", 0, "size"), [0.5, -0.5]),
        "world.contact_planes[0].size[1]",
        "must be > 0.0",
    ),
    (
        "plane thickness",
        _set(W + ("contact_planes", 0, "thickness"), 0.0),
        "world.contact_planes[0].thickness",
        "must be > 0.0",
    ),
    (
        "unknown plane key",
        _set(W + ("contact_planes", 0, "colour"), "red"),
        "world.contact_planes[0]",
        "unknown key(s): colour",
    ),
    (
        "planes not a list",
        _set(W + ("contact_planes",), {"point": [0, 0, 0]}),
        "world.contact_planes",
        "must be a list",
    ),
    (
        "t_end before t_start",
        _set(W + ("disturbances", 0, "t_end"), 4.0),
        "world.disturbances[0].t_end",
        "must be > t_start (5.0) or null",
    ),
    (
        "negative t_start",
        _set(W + ("disturbances", 0, "t_start"), -1.0),
        "world.disturbances[0].t_start",
        "must be >= 0.0",
    ),
    (
        "torque length",
        _set(W + ("disturbances", 0, "torque_ned"), [0.3, 0.0]),
        "world.disturbances[0].torque_ned",
        "must be a list of 3 numbers",
    ),
    (
        "no wrench",
        _delete(W + ("disturbances", 0, "torque_ned")),
        "world.disturbances[0]",
        "give force_ned and/or torque_ned",
    ),
    (
        "disturbance at",
        _set(W + ("disturbances", 0, "at"), "rotor"),
        "world.disturbances[0].at",
        "must be one of end_effector",
    ),
    ("sensor noise", _set(W + ("sensors",), {"gyro_noise": -1.0}), "world.sensors.gyro_noise", "must be >= 0.0"),
    (
        "attitude noise",
        _set(W + ("sensors",), {"attitude_noise_deg": -1.0}),
        "world.sensors.attitude_noise_deg",
        "must be >= 0.0",
    ),
    ("sensor rate", _set(W + ("sensors",), {"arm_rate": 0}), "world.sensors.arm_rate", "must be > 0"),
    ("unknown sensor", _set(W + ("sensors",), {"lidar_rate": 10}), "world.sensors", "unknown key(s): lidar_rate"),
    ("initial yaw", _set(W + ("initial",), {"yaw": "north"}), "world.initial.yaw", "must be a number"),
    ("unknown initial key", _set(W + ("initial",), {"roll": 0.1}), "world.initial", "unknown key(s): roll"),
    ("unknown world key", _set(W + ("gravity",), 9.81), "world", "unknown key(s): gravity"),
    ("seed", _set(W + ("seed",), 1.5), "world.seed", "must be an integer"),
    ("negative seed", _set(W + ("seed",), -1), "world.seed", "must be >= 0"),
    ("wind", _set(W + ("wind",), {"mean_ned": [1.0]}), "world.wind.mean_ned", "must be a list of 3 numbers"),
    (
        "gust time constant",
        _set(W + ("wind",), {"gust_time_constant": 0.0}),
        "world.wind.gust_time_constant",
        "must be > 0.0",
    ),
    ("world not a mapping", _set(W, [1, 2]), "world", "must be a mapping"),
]


@pytest.mark.parametrize("name, mutate, key_path, fragment", CASES, ids=[c[0] for c in CASES])
def test_invalid_world_is_rejected_with_file_and_key(tmp_path, doc, name, mutate, key_path, fragment):
    mutate(doc)
    path = write(tmp_path, doc)
    with pytest.raises(ConfigError) as exc:
        load_world(path)
    msg = str(exc.value)
    assert msg.startswith(f"{path}: {key_path}: "), msg
    assert fragment in msg, msg


def test_a_document_names_its_source():
    with pytest.raises(ConfigError, match=r"^<dict>: world.seed: must be an integer"):
        world_from_document({"world": {"seed": "one"}})
    with pytest.raises(ConfigError, match=r"^<dict>: <top>: must be a mapping"):
        world_from_document([1])


# ---------------------------------------------------------------------------------------
# The dataclasses built in code
# ---------------------------------------------------------------------------------------
def test_world_dataclasses_validate_their_fields():
    plane = ContactPlane(point_ned=(0, 0, 1), normal_ned=(0, 0, -2))
    np.testing.assert_allclose(plane.normal_ned, (0, 0, -1))
    with pytest.raises(WorldError, match="normal_ned"):
        ContactPlane(point_ned=(0, 0, 1), normal_ned=(0, 0, 0))
    with pytest.raises(WorldError, match="stiffness"):
        ContactPlane(point_ned=(0, 0, 1), normal_ned=(0, 0, -1), stiffness=0.0)
    with pytest.raises(WorldError, match="t_end"):
        Disturbance(t_start=2.0, t_end=1.0)
    with pytest.raises(WorldError, match="force_ned"):
        Disturbance(t_start=0.0, force_ned=(1.0, float("nan"), 0.0))
    with pytest.raises(WorldError, match="contact_planes"):
        World(contact_planes=((0, 0, 1),))
    with pytest.raises(WorldError, match="feet_frd"):
        Ground(feet_frd=[[0.0, 1.0]])
    with pytest.raises(WorldError, match="imu_rate_hz"):
        SensorConfig(imu_rate_hz=0.0)
    with pytest.raises(WorldError, match="gyro_noise"):
        SensorConfig(gyro_noise=-1.0)
    with pytest.raises(WorldError, match="gust_ned"):
        Wind(gust_ned=(0.0, 1.0))
    with pytest.raises(WorldError, match="seed"):
        World(seed=-1)
    d = Disturbance(t_start=1.0, t_end=2.0, force_ned=(1, 0, 0))
    assert not d.active(0.999) and d.active(1.0) and d.active(1.999) and not d.active(2.0)
    assert Disturbance(t_start=1.0).active(1e6)
