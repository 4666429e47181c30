"""uam_fc.config: the default vehicle file loads; every kind of bad file fails at load with a
ConfigError naming the file, the exact key path and the reason; results are immutable."""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest
import yaml
from tolerances import ulps

from uam_fc.config import ConfigError, default_vehicle_path, load_vehicle


# ---------------------------------------------------------------------------------------
# The default file
# ---------------------------------------------------------------------------------------
def test_default_file_loads(vehicle, vehicle_path):
    vp = vehicle
    assert vp.source == str(vehicle_path)
    assert vp.name == "f450-arm3"
    assert vp.mass == 1.5
    np.testing.assert_array_equal(vp.inertia, np.diag([0.029, 0.029, 0.055]))
    assert len(vp.rotors) == 4
    assert [r.spin for r in vp.rotors] == [1, 1, -1, -1]  # ccw, ccw, cw, cw (PX4 quad X)
    np.testing.assert_array_equal(vp.rotors[2].position_frd, [0.159, -0.159, 0.0])
    assert vp.motor.thrust_coefficient == 8.5e-6
    assert vp.motor.max_thrust == 8.5e-6 * 1100.0**2  # the property evaluates this same expression: exact
    assert vp.motor.min_thrust == 0.0
    assert len(vp.arm.joints) == 3 and len(vp.arm.links) == 3
    assert vp.arm.joints[1].limits == (-2.6, 1.2)
    assert vp.arm.joints[1].alpha == math.pi / 2  # the file holds repr(pi / 2), parsed back exactly
    # sums of parsed decimals: each decimal rounds once, each addition once (<= 4 roundings)
    assert vp.arm.mass == pytest.approx(0.35, abs=ulps(4, 0.35))
    assert vp.total_mass == pytest.approx(1.85, abs=ulps(4, 1.85))
    np.testing.assert_array_equal(vp.arm.tool, [0.15, 0.0, 0.0])
    np.testing.assert_array_equal(vp.arm.R_frd_0, np.eye(3))  # zero mount angles: cos 0 = 1, sin 0 = 0 exactly
    np.testing.assert_array_equal(vp.arm.links[1].inertia, np.diag([1.5e-5, 2.6e-4, 2.6e-4]))
    assert vp.servos.armature == 2.0e-4
    assert vp.gravity == 9.81
    np.testing.assert_array_equal(vp.g_ned, [0.0, 0.0, 9.81])


def test_default_vehicle_path_is_the_repo_file(vehicle_path):
    assert default_vehicle_path() == vehicle_path.resolve()


def test_full_3x3_inertia_and_off_diagonal_link_inertia_accepted(vehicle_path, tmp_path):
    doc = yaml.safe_load(vehicle_path.read_text())
    doc["vehicle"]["inertia"] = [[0.03, 0.001, 0.0], [0.001, 0.03, 0.0], [0.0, 0.0, 0.05]]
    doc["arm"]["links"][2]["inertia"] = [1.0e-5, 2.1e-4, 2.1e-4, 0.0, 1.0e-6, 0.0]  # ixx iyy izz ixy ixz iyz
    path = tmp_path / "vehicle.yaml"
    path.write_text(yaml.safe_dump(doc))
    vp = load_vehicle(path)
    np.testing.assert_array_equal(vp.inertia, doc["vehicle"]["inertia"])
    I3 = vp.arm.links[2].inertia
    assert I3[0, 2] == I3[2, 0] == 1.0e-6 and I3[0, 1] == 0.0 and I3[1, 2] == 0.0


# ---------------------------------------------------------------------------------------
# Every class of error: (key path in the message, reason fragment, mutation of the document)
# ---------------------------------------------------------------------------------------
def _set(path, value):
    """Mutation setting doc[path...] = value (path: tuple of keys and list indices)."""

    def mutate(doc):
        node = doc
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value

    return mutate


def _delete(path):
    def mutate(doc):
        node = doc
        for k in path[:-1]:
            node = node[k]
        del node[path[-1]]

    return mutate


def _pop_list(path):
    def mutate(doc):
        node = doc
        for k in path:
            node = node[k]
        node.pop()

    return mutate


def _dup_last(path):
    def mutate(doc):
        node = doc
        for k in path:
            node = node[k]
        node.append(copy.deepcopy(node[-1]))

    return mutate


NAN, INF = float("nan"), float("inf")

ERROR_CASES = [
    # missing keys
    ("missing-vehicle-mass", _delete(("vehicle", "mass")), "vehicle.mass", "missing key"),
    ("missing-link-mass", _delete(("arm", "links", 1, "mass")), "arm.links[1].mass", "missing key"),
    ("missing-joint-alpha", _delete(("arm", "joints", 2, "alpha")), "arm.joints[2].alpha", "missing key"),
    ("missing-motor-key", _delete(("vehicle", "motor", "max_speed")), "vehicle.motor.max_speed", "missing key"),
    ("missing-section", _delete(("servos",)), "servos", "missing key"),
    ("missing-rotor-spin", _delete(("vehicle", "rotors", 3, "spin")), "vehicle.rotors[3].spin", "missing key"),
    # unknown keys, top level and nested
    ("unknown-top", _set(("colour",), "red"), "<top>", "unknown key(s): colour"),
    ("unknown-vehicle", _set(("vehicle", "wingspan"), 1.0), "vehicle", "unknown key(s): wingspan"),
    ("unknown-link", _set(("arm", "links", 1, "colour"), "red"), "arm.links[1]", "unknown key(s): colour"),
    ("unknown-joint", _set(("arm", "joints", 0, "gear"), 2), "arm.joints[0]", "unknown key(s): gear"),
    ("unknown-servo", _set(("servos", "ki"), 0.1), "servos", "unknown key(s): ki"),
    ("unknown-motor", _set(("vehicle", "motor", "kv"), 920), "vehicle.motor", "unknown key(s): kv"),
    # wrong vector length
    ("short-mount", _set(("arm", "mount_position"), [0.0, 0.0]), "arm.mount_position", "must be a list of 3 numbers"),
    ("long-tool", _set(("arm", "tool"), [0.15, 0.0, 0.0, 1.0]), "arm.tool", "must be a list of 3 numbers"),
    (
        "short-link-inertia",
        _set(("arm", "links", 2, "inertia"), [1e-5, 2e-4, 2e-4, 0.0, 0.0]),
        "arm.links[2].inertia",
        "must be a list of 6 numbers",
    ),
    (
        "long-limits",
        _set(("arm", "joints", 0, "limits"), [-1.0, 0.0, 1.0]),
        "arm.joints[0].limits",
        "must be a list of 2 numbers",
    ),
    (
        "short-rotor-pos",
        _set(("vehicle", "rotors", 0, "position"), [0.1, 0.1]),
        "vehicle.rotors[0].position",
        "must be a list of 3 numbers",
    ),
    (
        "vehicle-inertia-4",
        _set(("vehicle", "inertia"), [0.029, 0.029, 0.055, 0.0]),
        "vehicle.inertia",
        "must be 3 numbers (diagonal) or a 3x3 nested list",
    ),
    (
        "vehicle-inertia-bad-row",
        _set(("vehicle", "inertia"), [[0.029, 0.0], [0.0, 0.029, 0.0], [0.0, 0.0, 0.055]]),
        "vehicle.inertia",
        "must be 3 numbers (diagonal) or a 3x3 nested list",
    ),
    # non-numbers (a YAML boolean is not a number either)
    ("string-link-mass", _set(("arm", "links", 1, "mass"), "heavy"), "arm.links[1].mass", "must be a number"),
    ("bool-gravity", _set(("gravity",), True), "gravity", "must be a number"),
    ("string-in-vector", _set(("arm", "tool"), [0.15, "x", 0.0]), "arm.tool[1]", "must be a number"),
    ("null-kp", _set(("servos", "kp"), None), "servos.kp", "must be a number"),
    ("string-in-inertia", _set(("vehicle", "inertia"), [0.029, "big", 0.055]), "vehicle.inertia", "must be a number"),
    # non-finite (.nan / .inf in the YAML text)
    ("nan-vehicle-mass", _set(("vehicle", "mass"), NAN), "vehicle.mass", "must be finite"),
    ("inf-link-com", _set(("arm", "links", 2, "com"), [INF, 0.0, 0.0]), "arm.links[2].com[0]", "must be finite"),
    ("neg-inf-joint-d", _set(("arm", "joints", 0, "d"), -INF), "arm.joints[0].d", "must be finite"),
    ("nan-limits", _set(("arm", "joints", 1, "limits"), [-2.6, NAN]), "arm.joints[1].limits[1]", "must be finite"),
    ("inf-vehicle-inertia", _set(("vehicle", "inertia"), [0.029, INF, 0.055]), "vehicle.inertia", "must be finite"),
    # non-positive masses
    ("zero-vehicle-mass", _set(("vehicle", "mass"), 0.0), "vehicle.mass", "must be > 0.0, got 0.0"),
    ("neg-vehicle-mass", _set(("vehicle", "mass"), -1.5), "vehicle.mass", "must be > 0.0, got -1.5"),
    ("neg-link-mass", _set(("arm", "links", 1, "mass"), -0.1), "arm.links[1].mass", "must be > 0.0, got -0.1"),
    ("zero-link-mass", _set(("arm", "links", 0, "mass"), 0), "arm.links[0].mass", "must be > 0.0, got 0.0"),
    # other ranges
    ("speed-order", _set(("vehicle", "motor", "max_speed"), 0.0), "vehicle.motor.max_speed", "must be > 0.0"),
    ("neg-gravity", _set(("gravity",), -9.81), "gravity", "must be >= 0.0"),
    (
        "bad-spin",
        _set(("vehicle", "rotors", 1, "spin"), "sideways"),
        "vehicle.rotors[1].spin",
        "must be one of ccw, cw",
    ),
    # inertia tensors no rigid body can have
    (
        "vehicle-inertia-asym",
        _set(("vehicle", "inertia"), [[0.029, 0.001, 0.0], [0.0, 0.029, 0.0], [0.0, 0.0, 0.055]]),
        "vehicle.inertia",
        "inertia must be symmetric",
    ),
    (
        "vehicle-inertia-not-pd",
        _set(("vehicle", "inertia"), [0.029, 0.029, -0.055]),
        "vehicle.inertia",
        "inertia must be positive definite",
    ),
    (
        "vehicle-inertia-zero",
        _set(("vehicle", "inertia"), [0.0, 0.0, 0.0]),
        "vehicle.inertia",
        "inertia must be positive definite",
    ),
    (
        "link-inertia-not-pd",
        _set(("arm", "links", 0, "inertia"), [4e-5, 4e-5, 3e-5, 5e-5, 0.0, 0.0]),
        "arm.links[0].inertia",
        "inertia must be positive definite",
    ),
    (
        "link-inertia-triangle",
        _set(("arm", "links", 1, "inertia"), [1e-5, 1e-5, 1e-3, 0.0, 0.0, 0.0]),
        "arm.links[1].inertia",
        "inertia violates the triangle inequality",
    ),
    (
        "vehicle-inertia-triangle",
        _set(("vehicle", "inertia"), [0.01, 0.01, 0.05]),
        "vehicle.inertia",
        "inertia violates the triangle inequality",
    ),
    # joint limits out of order
    (
        "limits-reversed",
        _set(("arm", "joints", 1, "limits"), [1.2, -2.6]),
        "arm.joints[1].limits",
        "must be [lower, upper] with lower < upper",
    ),
    (
        "limits-equal",
        _set(("arm", "joints", 2, "limits"), [0.5, 0.5]),
        "arm.joints[2].limits",
        "must be [lower, upper] with lower < upper",
    ),
    # wrong number of joints, links, rotors
    ("two-joints", _pop_list(("arm", "joints")), "arm.joints", "must have exactly 3 entries, got 2"),
    ("four-links", _dup_last(("arm", "links")), "arm.links", "must have exactly 3 entries, got 4"),
    ("three-rotors", _pop_list(("vehicle", "rotors")), "vehicle.rotors", "must have 4..8 entries, got 3"),
    ("joints-not-list", _set(("arm", "joints"), {"alpha": 0.0}), "arm.joints", "must be a list"),
    ("link-not-mapping", _set(("arm", "links", 1), [0.13, 0.0]), "arm.links[1]", "must be a mapping"),
]


@pytest.mark.parametrize("mutate, key_path, reason", [c[1:] for c in ERROR_CASES], ids=[c[0] for c in ERROR_CASES])
def test_invalid_file_names_file_key_and_reason(vehicle_path, tmp_path, mutate, key_path, reason):
    doc = yaml.safe_load(vehicle_path.read_text())
    mutate(doc)
    path = tmp_path / "bad_vehicle.yaml"
    text = yaml.safe_dump(doc, sort_keys=False)
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_vehicle(path)
    msg = str(info.value)
    # "<file>: <key.path>: <reason>"
    assert msg.startswith(f"{path}: {key_path}: "), msg
    assert reason in msg, msg


def test_non_finite_cases_are_written_as_yaml_nan_and_inf(vehicle_path, tmp_path):
    """The .nan / .inf cases above really go through YAML's own spellings."""
    text = vehicle_path.read_text()
    assert "mass: 1.5 " in text
    for literal in (".nan", ".inf", "-.inf", ".NaN", ".Inf"):
        path = tmp_path / "v.yaml"
        path.write_text(text.replace("mass: 1.5 ", f"mass: {literal} ", 1))
        with pytest.raises(ConfigError, match=r"vehicle\.mass: must be finite") as info:
            load_vehicle(path)
        assert str(info.value).startswith(f"{path}: ")


def test_invalid_yaml_syntax(vehicle_path, tmp_path):
    text = vehicle_path.read_text()
    path = tmp_path / "broken.yaml"
    path.write_text(text.replace("tool: [0.15, 0.0, 0.0]", "tool: [0.15, 0.0, 0.0", 1))
    with pytest.raises(ConfigError) as info:
        load_vehicle(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: invalid YAML"), msg
    assert "line" in msg


def test_tab_indentation_is_invalid_yaml(tmp_path):
    path = tmp_path / "tabs.yaml"
    path.write_text("vehicle:\n\tmass: 1.5\n")
    with pytest.raises(ConfigError, match="invalid YAML"):
        load_vehicle(path)


def test_missing_file(tmp_path):
    path = tmp_path / "does_not_exist.yaml"
    with pytest.raises(ConfigError) as info:
        load_vehicle(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: cannot read"), msg


def test_empty_and_non_mapping_documents(tmp_path):
    for name, text in (("empty.yaml", ""), ("list.yaml", "- 1\n- 2\n")):
        path = tmp_path / name
        path.write_text(text)
        with pytest.raises(ConfigError) as info:
            load_vehicle(path)
        assert str(info.value).startswith(f"{path}: <top>: must be a mapping"), str(info.value)


def test_config_error_is_value_error():
    assert issubclass(ConfigError, ValueError)


# ---------------------------------------------------------------------------------------
# Immutability
# ---------------------------------------------------------------------------------------
def test_dataclasses_are_frozen(vehicle):
    vp = vehicle
    cases = [
        (vp, "mass", 2.0),
        (vp, "gravity", 1.0),
        (vp.motor, "thrust_coefficient", 1.0),
        (vp.rotors[0], "spin", -1),
        (vp.arm, "tool", np.zeros(3)),
        (vp.arm.joints[1], "limits", (-10.0, 10.0)),
        (vp.arm.links[2], "mass", 1.0),
        (vp.servos, "kp", 100.0),
    ]
    for obj, field, value in cases:
        before = getattr(obj, field)
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, field, value)
        assert getattr(obj, field) is before
    assert isinstance(vp.rotors, tuple) and isinstance(vp.arm.joints, tuple) and isinstance(vp.arm.links, tuple)


def test_arrays_are_read_only(vehicle):
    vp = vehicle
    arrays = [
        vp.inertia,
        vp.rotors[0].position_frd,
        vp.arm.mount_position,
        vp.arm.mount_rpy,
        vp.arm.tool,
        vp.arm.links[1].com,
        vp.arm.links[1].inertia,
    ]
    for a in arrays:
        assert not a.flags.writeable
        before = a.copy()
        with pytest.raises(ValueError):
            a.flat[0] = 123.0
        np.testing.assert_array_equal(a, before)
