"""uam_fc.mission: the shipped missions load and make sense for the default vehicle (and their
worlds, read by uam_sitl.world, fit them); every kind of bad mission file fails at load with a
ConfigError naming the file, the step (index and type) and the key; normals are normalized and
in-plane axes follow the documented rule. The world section's own tests are test_world.py."""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest
import yaml
from tolerances import ulps

from uam_fc.config import ConfigError, load_vehicle
from uam_fc.mission import (
    DEFAULTS,
    ArcSegment,
    ArmMoveStep,
    EePathStep,
    GotoStep,
    HoldStep,
    LandStep,
    LineSegment,
    TakeoffStep,
    load_mission,
    mission_from_dict,
    plane_axes,
)
from uam_fc.model.arm import Arm
from uam_fc.trajectory import MissionSequencer, StartState
from uam_sitl.world import load_world

from helpers import REPO

MISSIONS = REPO / "config" / "missions"

BASE = {
    "mission": {
        "name": "unit",
        "steps": [
            {"type": "takeoff", "altitude": 1.0},
            {"type": "goto", "position": [1.0, 0.0, -1.0]},
            {"type": "hold", "duration": 1.0},
            {"type": "arm_move", "target_frd": [0.15, 0.0, 0.25]},
            {
                "type": "ee_path",
                "plane": {"point": [1.15, 0.0, -0.74], "normal": [0.0, 0.0, -1.0]},
                "speed": 0.1,
                "force": 2.0,
                "segments": [{"line": {"by": [0.1, 0.0]}}, {"arc": {"center_by": [0.0, 0.05], "angle": 3.14}}],
            },
            {"type": "land"},
        ],
    },
    "world": {
        "seed": 3,
        "contact_planes": [
            {"point": [1.15, 0.0, -0.74], "normal": [0.0, 0.0, -1.0], "stiffness": 3000, "damping": 20, "friction": 0.3}
        ],
        "disturbances": [{"t_start": 5.0, "t_end": 6.0, "torque_ned": [0.3, 0.0, 0.0]}],
    },
}


def write(tmp_path, doc, name="m.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def load_doc(tmp_path, doc):
    return load_mission(write(tmp_path, doc))


def fails(tmp_path, doc, key_path, fragment):
    """Loading ``doc`` raises ConfigError '<file>: <key_path>: ...fragment...'."""
    path = write(tmp_path, doc)
    with pytest.raises(ConfigError) as exc:
        load_mission(path)
    msg = str(exc.value)
    assert msg.startswith(f"{path}: {key_path}: "), msg
    assert fragment in msg, msg
    return msg


def steps(doc):
    return doc["mission"]["steps"]


@pytest.fixture
def doc():
    return copy.deepcopy(BASE)


# ---------------------------------------------------------------------------------------
# The shipped missions
# ---------------------------------------------------------------------------------------
def test_mission1_loads_and_matches_the_thesis_scenario():
    mf = load_mission(MISSIONS / "mission1.yaml")
    assert mf.source == str(MISSIONS / "mission1.yaml")
    plan = mf.mission
    assert plan.name == "mission1" and plan.start == "ground"
    assert plan.vehicle_path == (REPO / "config" / "vehicle.yaml").resolve()
    assert [s.type for s in plan.steps] == ["takeoff", "goto", "hold", "arm_move", "hold"]
    goto = plan.steps[1]
    np.testing.assert_array_equal(goto.position_ned, [1.0, 0.0, -1.5])
    arm_move = plan.steps[3]
    np.testing.assert_array_equal(arm_move.target_frd, [0.2, 0.0, 0.25])
    assert arm_move.target_ned is None


def test_mission1_target_is_reachable_and_the_torque_step_falls_in_a_long_hold():
    mf = load_mission(MISSIONS / "mission1.yaml")
    vp = load_vehicle(mf.mission.vehicle_path)
    arm = Arm(vp.arm)
    target = mf.mission.steps[3].target_frd
    shoulder = vp.arm.mount_position + np.array([0.0, 0.0, vp.arm.joints[0].d])
    np.testing.assert_allclose(shoulder, [0.0, 0.0, 0.11], atol=ulps(4, 0.11))  # 0.08 + 0.03: one rounding
    assert np.linalg.norm(target - shoulder) <= 0.28
    q = arm.inverse_kinematics(target)
    np.testing.assert_allclose(arm.forward_kinematics(q), target, atol=1e-12)
    # The step schedule (time-based) from the sequencer: torque 3 s into the final hold, >= 6 s before the end.
    start = StartState(np.zeros(3), 0.0, arm.forward_kinematics(np.zeros(3)))
    seq = MissionSequencer(mf.mission, start)
    starts = {}
    for k in range(0, 40001):
        ref = seq.reference(k * 1e-3)
        starts.setdefault(ref.step_index, seq.status().step_start_s)
        if ref.done:
            end = seq.status().step_start_s
            break
    # sums of durations given in whole seconds: exact
    assert starts == {0: 0.0, 1: 6.0, 2: 10.0, 3: 12.0, 4: 14.0}
    assert end == 26.0
    t_torque = load_world(MISSIONS / "mission1.yaml").disturbances[0].t_start
    assert starts[4] + 2.0 <= t_torque and end - t_torque >= 6.0


def test_mission2_loads_with_a_square_and_a_circle_on_the_contact_plane():
    mf = load_mission(MISSIONS / "mission2.yaml")
    plan = mf.mission
    (ee,) = [s for s in plan.steps if isinstance(s, EePathStep)]
    assert ee.speed == 0.1 and ee.force == 2.0 and ee.approach_speed == 0.02
    np.testing.assert_array_equal(ee.plane.normal_ned, [0.0, 0.0, -1.0])
    np.testing.assert_array_equal(ee.plane.u_ned, [1.0, 0.0, 0.0])  # north
    np.testing.assert_array_equal(ee.plane.v_ned, [0.0, 1.0, 0.0])  # east
    lines = [s for s in ee.segments if isinstance(s, LineSegment)]
    arcs = [s for s in ee.segments if isinstance(s, ArcSegment)]
    assert len(lines) == 5 and len(arcs) == 1
    assert arcs[0].radius == pytest.approx(0.1, abs=ulps(4, 0.1))  # hypot of differences of parsed points
    assert abs(arcs[0].angle) == 2 * math.pi  # the file holds repr(-2 pi), parsed back exactly
    # Square of side 0.2 (perimeter 0.8) plus the circle, closing at the start point.
    assert ee.length == pytest.approx(0.8 + 2 * math.pi * 0.1, abs=1e-12)
    # the end angle (start angle + 2 pi, about 3 pi) is a few ulp off; the end point by that times r
    np.testing.assert_allclose(ee.segments[-1].end_uv, [0.0, 0.0], atol=ulps(8, 3 * math.pi * 0.1))
    # The world's surface is where the mission presses, and covers the whole path.
    world = load_world(MISSIONS / "mission2.yaml")
    (cp,) = world.contact_planes
    np.testing.assert_array_equal(cp.point_ned, ee.plane.point_ned)
    np.testing.assert_array_equal(cp.normal_ned, ee.plane.normal_ned)
    assert 2000 <= cp.stiffness <= 5000 and 0.2 <= cp.friction <= 0.3 and cp.damping > 0
    half = np.array(cp.size) / 2
    for seg in ee.segments:
        for pt in (seg.start_uv, seg.end_uv):
            assert np.all(np.abs(pt + ee.start_uv) < half)
    assert world.disturbances == ()
    # The posture is comfortable for the default arm and the vehicle hovers ~0.25 m above the plane.
    vp = load_vehicle(plan.vehicle_path)
    arm = Arm(vp.arm)
    posture = ee.posture_frd
    assert 0.2 <= posture[2] <= 0.25
    assert np.linalg.norm(posture - [0.0, 0.0, 0.11]) <= 0.25
    q = arm.inverse_kinematics(posture)
    np.testing.assert_allclose(arm.forward_kinematics(q), posture, atol=1e-12)
    # The tool stays above the table whenever it flies with the hanging arm (takeoff altitude).
    takeoff = plan.steps[0]
    hanging = arm.forward_kinematics(np.zeros(3))
    assert -takeoff.altitude + hanging[2] < cp.point_ned[2]


# ---------------------------------------------------------------------------------------
# A valid document: values, defaults, immutability
# ---------------------------------------------------------------------------------------
def test_base_document_values_and_defaults(tmp_path, doc):
    mf = load_doc(tmp_path, doc)
    s = mf.mission.steps
    assert isinstance(s[0], TakeoffStep) and s[0].altitude == 1.0
    assert s[0].speed == DEFAULTS["takeoff.speed"] and s[0].duration is None and s[0].tolerance is None
    assert isinstance(s[1], GotoStep) and s[1].yaw is None and s[1].speed == DEFAULTS["goto.speed"]
    assert s[1].accel == DEFAULTS["vehicle.accel"] and s[1].yaw_rate == DEFAULTS["goto.yaw_rate"]
    assert isinstance(s[2], HoldStep) and s[2].duration == 1.0
    assert isinstance(s[3], ArmMoveStep) and s[3].speed == DEFAULTS["arm_move.speed"]
    ee = s[4]
    assert isinstance(ee, EePathStep) and ee.start_uv is None and ee.posture_frd is None
    assert ee.standoff == DEFAULTS["ee_path.standoff"] and ee.retract == ee.standoff
    assert ee.search_depth == DEFAULTS["ee_path.search_depth"] and ee.settle == DEFAULTS["ee_path.settle"]
    assert isinstance(s[5], LandStep) and s[5].ground_z is None and s[5].speed == DEFAULTS["land.speed"]
    np.testing.assert_array_equal(ee.segments[0].start_uv, [0.0, 0.0])
    np.testing.assert_array_equal(ee.segments[0].end_uv, [0.1, 0.0])
    np.testing.assert_array_equal(ee.segments[1].center_uv, [0.1, 0.05])
    assert ee.segments[1].radius == 0.05
    assert not hasattr(mf, "world")  # the controller's loader keeps no world values


def test_results_are_immutable(tmp_path, doc):
    mf = load_doc(tmp_path, doc)
    with pytest.raises(dataclasses.FrozenInstanceError):
        mf.mission.steps[0].altitude = 2.0
    with pytest.raises(ValueError):
        mf.mission.steps[1].position_ned[0] = 5.0
    with pytest.raises(ValueError):
        mf.mission.steps[4].plane.normal_ned[2] = 1.0


def test_world_is_optional_and_never_read_here(tmp_path, doc):
    del doc["world"]
    assert load_doc(tmp_path, doc).mission.name == "unit"
    # An invalid world is the plant's to reject (uam_sitl.world), not the controller's loader's.
    doc["world"] = {"gravity": 9.81, "contact_planes": [{"stiffness": -1.0}]}
    assert load_doc(tmp_path, doc).mission.name == "unit"


def test_relative_and_absolute_segment_coordinates_agree(tmp_path, doc):
    ee = steps(doc)[4]
    ee["start"] = [0.2, -0.1]
    rel = load_doc(tmp_path, doc).mission.steps[4].segments
    ee["segments"] = [{"line": {"to": [0.3, -0.1]}}, {"arc": {"center": [0.3, -0.05], "angle": 3.14}}]
    absolute = load_doc(tmp_path, doc).mission.steps[4].segments
    for a, b in zip(rel, absolute):
        assert type(a) is type(b)
        # sums of parsed coordinates (<= 0.3 m) against literals, and the arc's end point: a few ulp
        np.testing.assert_allclose(a.start_uv, b.start_uv, atol=ulps(16, 0.3))
        np.testing.assert_allclose(a.end_uv, b.end_uv, atol=ulps(16, 0.3))


def test_non_unit_normal_is_normalized(tmp_path, doc):
    steps(doc)[4]["plane"]["normal"] = [0.0, 0.0, -2.0]
    mf = load_doc(tmp_path, doc)
    np.testing.assert_array_equal(mf.mission.steps[4].plane.normal_ned, [0.0, 0.0, -1.0])


@pytest.mark.parametrize(
    "normal",
    [[0.0, 0.0, -1.0], [0.0, 0.0, 1.0], [0.3, -0.2, -0.9], [1.0, 0.0, 0.0], [-0.999, 0.01, 0.02], [0.0, 1.0, 0.0]],
)
def test_plane_axes_are_orthonormal_and_u_v_minus_n_right_handed(normal):
    n, u, v = plane_axes(normal)
    # unit vectors from a normalisation, a projection and a cross product: each a few
    # roundings of 1, and so are their dot and cross products
    unit = ulps(16)
    np.testing.assert_allclose(n, np.asarray(normal) / np.linalg.norm(normal), atol=unit)
    np.testing.assert_allclose([u @ u, v @ v, n @ n], [1.0, 1.0, 1.0], atol=unit)
    np.testing.assert_allclose([u @ v, u @ n, v @ n], [0.0, 0.0, 0.0], atol=unit)
    np.testing.assert_allclose(np.cross(u, v), -n, atol=unit)
    north = np.array([1.0, 0.0, 0.0])
    expected_hint = north if abs(n[0]) <= 0.995 else np.array([0.0, 1.0, 0.0])
    proj = expected_hint - (expected_hint @ n) * n
    np.testing.assert_allclose(u, proj / np.linalg.norm(proj), atol=unit)


def test_plane_axes_of_a_floor_are_north_east_and_u_axis_overrides():
    n, u, v = plane_axes([0.0, 0.0, -1.0])
    np.testing.assert_array_equal(u, [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(v, [0.0, 1.0, 0.0])
    n, u, v = plane_axes([0.0, 0.0, -1.0], u_hint=[0.0, 2.0, 0.5])  # projected, normalized
    np.testing.assert_allclose(u, [0.0, 1.0, 0.0], atol=ulps(16))  # normalised twice: a few roundings of 1
    np.testing.assert_allclose(v, [-1.0, 0.0, 0.0], atol=ulps(16))


def test_vehicle_path_is_resolved_relative_to_the_mission_file(tmp_path, doc, vehicle_path):
    sub = tmp_path / "missions"
    sub.mkdir()
    (tmp_path / "v.yaml").write_text(vehicle_path.read_text())
    doc["mission"]["vehicle"] = "../v.yaml"
    mf = load_mission(write(sub, doc))
    assert mf.mission.vehicle_path == (tmp_path / "v.yaml").resolve()


def test_mission_from_dict_names_its_source():
    with pytest.raises(ConfigError, match=r"^<dict>: mission: missing key$"):
        mission_from_dict({"world": {}})


# ---------------------------------------------------------------------------------------
# Every kind of error: file, step and key named
# ---------------------------------------------------------------------------------------
def _set(path, value):
    def mutate(d):
        node = d
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value

    return mutate


def _delete(path):
    def mutate(d):
        node = d
        for k in path[:-1]:
            node = node[k]
        del node[path[-1]]

    return mutate


S = ("mission", "steps")
CASES = [
    # missing / unknown keys
    ("missing altitude", _delete(S + (0, "altitude")), "mission.steps[0] (takeoff).altitude", "missing key"),
    ("missing position", _delete(S + (1, "position")), "mission.steps[1] (goto).position", "missing key"),
    ("unknown step key", _set(S + (2, "colour"), "red"), "mission.steps[2] (hold)", "unknown key(s): colour"),
    (
        "unknown plane key",
        _set(S + (4, "plane", "pont"), [0, 0, 0]),
        "mission.steps[4] (ee_path).plane",
        "unknown key(s): pont",
    ),
    (
        "unknown segment key",
        _set(S + (4, "segments", 1, "arc", "radius"), 0.1),
        "mission.steps[4] (ee_path).segments[1].arc",
        "unknown key(s): radius",
    ),
    ("unknown mission key", _set(("mission", "speed"), 1.0), "mission", "unknown key(s): speed"),
    ("unknown top key", _set(("extra",), 1), "<top>", "unknown key(s): extra"),
    ("missing steps", _delete(("mission", "steps")), "mission.steps", "missing key"),
    ("missing type", _delete(S + (2, "type")), "mission.steps[2].type", "missing key"),
    # step types and structure
    ("unknown step type", _set(S + (2, "type"), "fly"), "mission.steps[2].type", "must be one of takeoff, goto, hold"),
    ("step not a mapping", _set(S + (2,), "hold"), "mission.steps[2]", "must be a mapping"),
    ("empty steps", _set(("mission", "steps"), []), "mission.steps", "at least one step"),
    ("steps not a list", _set(("mission", "steps"), {"a": 1}), "mission.steps", "must be a list"),
    # vectors and numbers
    (
        "position length",
        _set(S + (1, "position"), [1.0, 0.0]),
        "mission.steps[1] (goto).position",
        "must be a list of 3 numbers",
    ),
    (
        "target length",
        _set(S + (3, "target_frd"), [0.1, 0.0, 0.2, 0.0]),
        "mission.steps[3] (arm_move).target_frd",
        "must be a list of 3 numbers",
    ),
    (
        "uv length",
        _set(S + (4, "segments", 0, "line", "by"), [0.1, 0.0, 0.0]),
        "mission.steps[4] (ee_path).segments[0].line.by",
        "must be a list of 2 numbers",
    ),
    (
        "nan position",
        _set(S + (1, "position"), [1.0, float("nan"), 0.0]),
        "mission.steps[1] (goto).position[1]",
        "must be finite",
    ),
    (
        "inf duration",
        _set(S + (2, "duration"), float("inf")),
        "mission.steps[2] (hold).duration",
        "must be finite, got inf",
    ),
    (
        "nan angle",
        _set(S + (4, "segments", 1, "arc", "angle"), float("nan")),
        "mission.steps[4] (ee_path).segments[1].arc.angle",
        "must be finite",
    ),
    ("bool speed", _set(S + (1, "speed"), True), "mission.steps[1] (goto).speed", "must be a number"),
    ("string altitude", _set(S + (0, "altitude"), "high"), "mission.steps[0] (takeoff).altitude", "must be a number"),
    # signs
    ("negative hold", _set(S + (2, "duration"), -1.0), "mission.steps[2] (hold).duration", "must be >= 0.0, got -1.0"),
    ("negative speed", _set(S + (1, "speed"), -0.5), "mission.steps[1] (goto).speed", "must be > 0.0, got -0.5"),
    ("zero takeoff speed", _set(S + (0, "speed"), 0.0), "mission.steps[0] (takeoff).speed", "must be > 0.0"),
    ("negative altitude", _set(S + (0, "altitude"), -1.0), "mission.steps[0] (takeoff).altitude", "must be > 0.0"),
    ("zero arm duration", _set(S + (3, "duration"), 0.0), "mission.steps[3] (arm_move).duration", "must be > 0.0"),
    ("negative path speed", _set(S + (4, "speed"), -0.1), "mission.steps[4] (ee_path).speed", "must be > 0.0"),
    (
        "negative approach",
        _set(S + (4, "approach_speed"), -0.02),
        "mission.steps[4] (ee_path).approach_speed",
        "must be > 0.0",
    ),
    ("negative force", _set(S + (4, "force"), -1.0), "mission.steps[4] (ee_path).force", "must be >= 0.0, got -1.0"),
    ("negative standoff", _set(S + (4, "standoff"), -0.01), "mission.steps[4] (ee_path).standoff", "must be >= 0.0"),
    ("negative tolerance", _set(S + (1, "tolerance"), -0.1), "mission.steps[1] (goto).tolerance", "must be > 0.0"),
    ("negative land speed", _set(S + (5, "speed"), -0.3), "mission.steps[5] (land).speed", "must be > 0.0"),
    # ee_path geometry
    (
        "zero normal",
        _set(S + (4, "plane", "normal"), [0.0, 0.0, 0.0]),
        "mission.steps[4] (ee_path).plane.normal",
        "must be a non-zero vector",
    ),
    (
        "u_axis parallel",
        _set(S + (4, "plane", "u_axis"), [0.0, 0.0, 1.0]),
        "mission.steps[4] (ee_path).plane.u_axis",
        "parallel to the normal",
    ),
    ("missing plane", _delete(S + (4, "plane")), "mission.steps[4] (ee_path).plane", "missing key"),
    ("missing force", _delete(S + (4, "force")), "mission.steps[4] (ee_path).force", "missing key"),
    ("missing segments", _delete(S + (4, "segments")), "mission.steps[4] (ee_path).segments", "missing key"),
    (
        "no segments",
        _set(S + (4, "segments"), []),
        "mission.steps[4] (ee_path).segments",
        "must have at least one segment",
    ),
    (
        "arc zero radius",
        _set(S + (4, "segments", 1, "arc", "center_by"), [0.0, 0.0]),
        "mission.steps[4] (ee_path).segments[1].arc",
        "arc has zero radius",
    ),
    (
        "arc zero angle",
        _set(S + (4, "segments", 1, "arc", "angle"), 0.0),
        "mission.steps[4] (ee_path).segments[1].arc.angle",
        "must be non-zero",
    ),
    (
        "zero length line",
        _set(S + (4, "segments", 0, "line", "by"), [0.0, 0.0]),
        "mission.steps[4] (ee_path).segments[0].line",
        "line has zero length",
    ),
    (
        "line and arc",
        _set(S + (4, "segments", 0, "arc"), {"center_by": [0, 1], "angle": 1}),
        "mission.steps[4] (ee_path).segments[0]",
        "exactly one key: line or arc",
    ),
    (
        "neither line nor arc",
        _set(S + (4, "segments", 0), {"curve": {}}),
        "mission.steps[4] (ee_path).segments[0]",
        "exactly one key: line or arc",
    ),
    (
        "absolute without start",
        _set(S + (4, "segments", 0, "line"), {"to": [0.1, 0.0]}),
        "mission.steps[4] (ee_path).segments[0].line.to",
        "absolute coordinates need an explicit start",
    ),
    (
        "to and by",
        _set(S + (4, "segments", 0, "line", "to"), [0.1, 0.0]),
        "mission.steps[4] (ee_path).segments[0].line",
        "give exactly one of to (plane coordinates) or by",
    ),
    # arm_move targets and timing
    (
        "two targets",
        _set(S + (3, "target_ned"), [1.0, 0.0, -0.8]),
        "mission.steps[3] (arm_move)",
        "give exactly one of target_frd",
    ),
    ("no target", _delete(S + (3, "target_frd")), "mission.steps[3] (arm_move)", "give exactly one of target_frd"),
    (
        "speed and duration",
        lambda d: d["mission"]["steps"][1].update(duration=3.0, speed=0.5),
        "mission.steps[1] (goto).duration",
        "give either duration or speed",
    ),
    # flight-state rules
    (
        "first not takeoff",
        lambda d: d["mission"]["steps"].pop(0),
        "mission.steps[0] (goto)",
        "on the ground at the start (mission.start: ground): this step must be takeoff",
    ),
    (
        "takeoff while airborne",
        _set(S + (2,), {"type": "takeoff", "altitude": 1.0}),
        "mission.steps[2] (takeoff)",
        "already airborne",
    ),
    (
        "step after land",
        lambda d: d["mission"]["steps"].append({"type": "hold", "duration": 1.0}),
        "mission.steps[6] (hold)",
        "on the ground after a land step",
    ),
    ("start value", _set(("mission", "start"), "water"), "mission.start", "must be one of ground, air"),
    (
        "land without ground",
        lambda d: (d["mission"].__setitem__("start", "air"), d["mission"]["steps"].pop(0)),
        "mission.steps[4] (land)",
        "give ground_z",
    ),
    ("vehicle missing", _set(("mission", "vehicle"), "nope/vehicle.yaml"), "mission.vehicle", "vehicle file not found"),
]


@pytest.mark.parametrize("name, mutate, key_path, fragment", CASES, ids=[c[0] for c in CASES])
def test_invalid_mission_is_rejected_with_file_step_and_key(tmp_path, doc, name, mutate, key_path, fragment):
    mutate(doc)
    fails(tmp_path, doc, key_path, fragment)


def test_absolute_coordinates_with_start_and_zero_radius_arc_named_by_index(tmp_path, doc):
    ee = steps(doc)[4]
    ee["start"] = [0.0, 0.0]
    ee["segments"] = [{"line": {"to": [0.1, 0.0]}}, {"arc": {"center": [0.1, 0.0], "angle": 1.0}}]
    msg = fails(tmp_path, doc, "mission.steps[4] (ee_path).segments[1].arc", "arc has zero radius")
    assert "[0.1, 0.0]" in msg  # where the degenerate arc starts, in plane coordinates


def test_invalid_yaml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("mission: [unclosed\n")
    with pytest.raises(ConfigError, match=rf"^{bad}: invalid YAML at line"):
        load_mission(bad)
    with pytest.raises(ConfigError, match=r"cannot read"):
        load_mission(tmp_path / "absent.yaml")


def test_start_air_allows_goto_first_and_land_with_ground_z(tmp_path, doc):
    doc["mission"]["start"] = "air"
    steps(doc).pop(0)
    steps(doc)[-1]["ground_z"] = 0.0
    plan = load_doc(tmp_path, doc).mission
    assert plan.start == "air" and plan.steps[-1].ground_z == 0.0


def test_takeoff_after_land_is_allowed(tmp_path, doc):
    steps(doc).extend([{"type": "takeoff", "altitude": 0.5}, {"type": "land", "speed": 0.2}])
    plan = load_doc(tmp_path, doc).mission
    assert [s.type for s in plan.steps][-3:] == ["land", "takeoff", "land"]


def test_nullable_keys_accept_null(tmp_path, doc):
    steps(doc)[1]["yaw"] = None
    steps(doc)[1]["tolerance"] = None
    mf = load_doc(tmp_path, doc)
    assert mf.mission.steps[1].yaw is None and mf.mission.steps[1].tolerance is None
