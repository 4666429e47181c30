"""MAVLink parameter table, store, wire encoding, YAML overlay, and hot apply to the controller."""

from __future__ import annotations

import dataclasses
import math
import random
import struct

import numpy as np
import pytest
import yaml
from pymavlink.dialects.v20 import common as mavlink

from uam_fc.config import ConfigError
from uam_fc.control.attitude import AttitudeParams
from uam_fc.control.params import ControllerParams, controller_from_dict, default_controller_path
from uam_fc.control.torque_kf import TorqueKalmanFilter, TorqueKFParams
from uam_fc.flight_controller import FlightController, Setpoints
from uam_fc.gcs.params import (
    MAV_PARAM_TYPE,
    PARAM_TABLE,
    SKIPPED_FIELDS,
    ParamStore,
    controller_to_dict,
    decode_value,
    encode_value,
    load_overlay,
    parse_wire_name,
    save_overlay,
    wire_name,
    wire_name_bytes,
)
from uam_fc.messages import ArmState, ImuSample, PositionSetpoint, VehicleState

SKIPPED = {("source",), ("position", "mass"), ("position", "gravity")}
CROSS = {  # parameters tied to others by a loader rule
    "RATE_INNER_HZ",
    "RATE_OUTER_HZ",
    "RATE_ARM_HZ",
    "RATE_DT_MIN",
    "RATE_DT_MAX",
    "ATT_M1_R",
    "ATT_M1_P",
    "ATT_M1_Y",
    "ATT_M2_R",
    "ATT_M2_P",
    "ATT_M2_Y",
    "POS_THR_MIN",
    "POS_THR_MAX",
}


@pytest.fixture()
def store(cp) -> ParamStore:
    return ParamStore(cp)


def _leaves(cp: ControllerParams) -> dict[tuple, object]:
    """Every scalar leaf of ``cp`` by path (vector elements with their index)."""
    out = {}
    for f in dataclasses.fields(cp):
        sec = getattr(cp, f.name)
        if not dataclasses.is_dataclass(sec):
            out[(f.name,)] = sec
            continue
        for sf in dataclasses.fields(sec):
            x = getattr(sec, sf.name)
            if isinstance(x, (tuple, list, np.ndarray)):
                for i, v in enumerate(list(x)):
                    out[(f.name, sf.name, i)] = v
            else:
                out[(f.name, sf.name)] = x
    return out


def _assert_same(a: ControllerParams, b: ControllerParams, *, source: bool = False) -> None:
    la, lb = _leaves(a), _leaves(b)
    if not source:
        la.pop(("source",))
        lb.pop(("source",))
    assert la.keys() == lb.keys()
    for k in la:
        assert type(la[k]) is type(lb[k]) and la[k] == lb[k], (k, la[k], lb[k])
    for f in dataclasses.fields(a):  # vectors keep their container type, dtype and read-only flag
        for sf in dataclasses.fields(getattr(a, f.name)) if dataclasses.is_dataclass(getattr(a, f.name)) else ():
            x, y = getattr(getattr(a, f.name), sf.name), getattr(getattr(b, f.name), sf.name)
            assert type(x) is type(y), (f.name, sf.name)
            if isinstance(x, np.ndarray):
                assert x.dtype == y.dtype and x.flags.writeable == y.flags.writeable


# -- the table ---------------------------------------------------------------------------
def test_names_are_unique_upper_case_and_fit_the_wire():
    names = [d.name for d in PARAM_TABLE]
    assert len(names) == len(set(names))
    for n in names:
        assert len(n) <= 16 and n == n.upper() and n.isascii(), n
    for px4 in (
        "MIS_TAKEOFF_ALT",
        "MPC_LAND_SPEED",
        "MPC_Z_VEL_MAX_UP",
        "MPC_XY_CRUISE",
        "RTL_RETURN_ALT",
        "NAV_ACC_RAD",
        "COM_OF_LOSS_T",
        "COM_DISARM_LAND",
        "COM_DISARM_PRFLT",
    ):
        assert px4 in names
    assert {d.ptype for d in PARAM_TABLE} == {"FLOAT", "INT32"}
    assert MAV_PARAM_TYPE == {"FLOAT": 9, "INT32": 6}


def test_every_entry_resolves_to_a_field_and_defaults_to_controller_yaml(cp, store):
    raw = yaml.safe_load(default_controller_path().read_text())
    leaves = _leaves(cp)
    for d in PARAM_TABLE:
        assert d.path in leaves, d.name
        section, field = d.path[0], d.path[1]
        key = "tilt_max_deg" if (section, field) == ("position", "tilt_max") else field
        if key in raw.get(section, {}):
            expected = raw[section][key]
            if len(d.path) == 3:
                expected = expected[d.path[2]]
        else:  # a key the file leaves out takes the dataclass default
            expected = leaves[d.path] if key != "tilt_max_deg" else math.degrees(leaves[d.path])
        if isinstance(expected, bool):
            expected = int(expected)
        if d.enum is not None:
            expected = {v: k for k, v in d.enum.items()}[expected]
        got = store.get(d.name)
        assert got == expected, (d.name, got, expected)
        assert type(got) is (int if d.ptype == "INT32" else float), d.name


def test_every_numeric_field_is_a_parameter_unless_skipped(cp):
    leaves = set(_leaves(cp))
    paths = [d.path for d in PARAM_TABLE]
    assert len(paths) == len(set(paths))
    assert set(paths) == leaves - SKIPPED
    assert set(SKIPPED_FIELDS) == SKIPPED


def test_reboot_required_and_kinds():
    by = {d.name: d for d in PARAM_TABLE}
    reboot = {d.name for d in PARAM_TABLE if d.reboot_required}
    # NAVF_HIST_T sizes the navigation filter's state history (issue 15)
    assert reboot == {"RATE_INNER_HZ", "RATE_OUTER_HZ", "RATE_ARM_HZ", "TKF_BACKEND", "NAVF_ODOM_RATE", "NAVF_HIST_T"}
    assert dict(by["TKF_BACKEND"].enum) == {0: "numpy", 1: "filterpy"}
    assert len(set(PARAM_TABLE)) == len(PARAM_TABLE)  # hashable
    for name in ("FEAT_TORQUE_EST", "FEAT_FORCE_EST", "FEAT_ARM_FF", "FEAT_CONTACT_FF", "POS_JUMP_COMP"):
        assert by[name].ptype == "INT32" and (by[name].min, by[name].max) == (0, 1)
    assert [by[f"ATT_LAM_{c}"].path for c in "RPY"] == [("attitude", "lam", i) for i in range(3)]
    assert [by[f"POS_KP_{c}"].path for c in "XYZ"] == [("position", "k_p", i) for i in range(3)]
    assert by["POS_TILT_MAX"].unit == "deg"


# -- store lookups -----------------------------------------------------------------------
def test_order_index_and_lookup(store):
    names = store.names()
    assert names == [d.name for d in PARAM_TABLE] and store.count == len(PARAM_TABLE)
    for i, n in enumerate(names):
        assert store.index(n) == i
        assert store.get_by_index(i) == (n, store.get(n))
        assert store.ptype(n) == PARAM_TABLE[i].ptype
    with pytest.raises(KeyError, match="NOPE"):
        store.get("NOPE")
    with pytest.raises(KeyError):
        store.index("att_lam_r")
    with pytest.raises(IndexError, match=str(store.count - 1)):
        store.get_by_index(store.count)
    with pytest.raises(IndexError):
        store.get_by_index(-1)
    assert store.controller_params() is store.base  # nothing changed yet


# -- set / refuse ------------------------------------------------------------------------
def test_bounds_inclusive_and_exclusive_for_every_independent_parameter(cp):
    for d in PARAM_TABLE:
        if d.name in CROSS or d.enum is not None:
            continue
        for bound, exclusive, outward in ((d.min, d.min_exclusive, -1.0), (d.max, d.max_exclusive, +1.0)):
            if bound is None:
                continue
            s = ParamStore(cp)
            before = s.get(d.name)
            ok, msg = s.set(d.name, bound)
            assert ok == (not exclusive), (d.name, bound, msg)
            if exclusive:
                assert d.name in msg and d.range_text() in msg
                assert s.get(d.name) == before
            step = 1 if d.ptype == "INT32" else max(1e-6, abs(bound) * 1e-6)
            ok, msg = s.set(d.name, bound + outward * step)
            assert not ok and d.name in msg and "allowed" in msg, (d.name, msg)
            inside = bound - outward * step
            assert s.set(d.name, inside) == (True, None), d.name


def test_specific_bounds_and_messages(store):
    assert store.check("ATT_LAM_R", 0.0) == "ATT_LAM_R = 0 N m s/rad refused: must be > 0 (allowed (0, +inf))"
    assert store.check("ATT_LAM_R", 1e-12) is None
    assert store.check("FEAT_AIRBORNE_H", 0.0) is None
    assert "must be >= 0" in store.check("FEAT_AIRBORNE_H", -1e-9)
    assert store.check("TKF_ACT_TAU", 1.0) is None and store.check("TKF_ACT_TAU", 1.0000001) is not None
    assert store.check("MANIP_WS_MARGIN", 0.5) is not None and store.check("MANIP_WS_MARGIN", 0.4999) is None
    assert store.check("RTL_RETURN_ALT", 0.5) is None and store.check("RTL_RETURN_ALT", 0.4999) is not None
    assert "allowed (0, 90)" in store.check("POS_TILT_MAX", 90.0)
    assert store.set("POS_TILT_MAX", 30.0) == (True, None)
    assert store.controller_params().position.tilt_max == math.radians(30.0)


@pytest.mark.parametrize(
    "name,value,words",
    [
        ("ATT_RHO_P", float("nan"), "finite"),
        ("ATT_RHO_P", float("inf"), "finite"),
        ("MANIP_YAW", -float("inf"), "finite"),
        ("MANIP_YAW", 1e39, "float32"),
        ("FEAT_ARM_FF", 0.5, "integer"),
        ("FEAT_ARM_FF", 2, "allowed [0, 1]"),
        ("FEAT_ARM_FF", -1, ">= 0"),
        ("FEAT_ARM_FF", float("nan"), "finite"),
        ("TKF_BACKEND", 2, "0 (numpy), 1 (filterpy)"),
        ("TKF_BACKEND", 1.5, "integer"),
        ("ATT_LAM_Y", "1.0", "number"),
        ("ATT_LAM_Y", None, "number"),
    ],
)
def test_invalid_values_are_refused_and_leave_the_value(store, name, value, words):
    before = store.get(name)
    ok, msg = store.set(name, value)
    assert not ok and name in msg and words in msg, msg
    assert store.check(name, value) == msg
    assert store.get(name) == before and store.changed_since_start() == {}
    assert store.controller_params() is store.base


def test_unknown_name_is_refused(store):
    ok, msg = store.set("ATT_LAMBDA_R", 1.0)
    assert not ok and "ATT_LAMBDA_R" in msg


def test_integral_values_and_bools_are_accepted_for_int32(store):
    assert store.set("FEAT_ARM_FF", 0.0) == (True, None) and store.get("FEAT_ARM_FF") == 0
    assert type(store.get("FEAT_ARM_FF")) is int
    assert store.controller_params().features.arm_feedforward is False
    assert store.set("FEAT_ARM_FF", True) == (True, None) and store.get("FEAT_ARM_FF") == 1
    assert store.set("TKF_BACKEND", np.int32(1)) == (True, None)
    assert store.controller_params().torque_kf.backend == "filterpy"
    assert store.set("ATT_LAM_R", 2) == (True, None) and type(store.get("ATT_LAM_R")) is float


def test_cross_field_rules(store):
    # rates divide inner_hz and are <= it
    ok, msg = store.set("RATE_INNER_HZ", 250.0)
    assert not ok and "RATE_OUTER_HZ (100) must divide RATE_INNER_HZ (250)" in msg
    assert not store.set("RATE_OUTER_HZ", 300.0)[0]
    ok, msg = store.set("RATE_ARM_HZ", 1000.0)
    assert not ok and "must be <= RATE_INNER_HZ (500)" in msg
    assert store.set("RATE_OUTER_HZ", 250.0) == (True, None)
    assert not store.set("RATE_INNER_HZ", 600.0)[0]  # 600 / 250 is not whole
    assert store.set("RATE_INNER_HZ", 1000.0) == (True, None)
    # dt_min < dt_max
    assert "RATE_DT_MIN (0.02) must be < RATE_DT_MAX (0.02)" in store.set("RATE_DT_MIN", 0.02)[1]
    assert not store.set("RATE_DT_MAX", store.get("RATE_DT_MIN"))[0]
    # m1 <= m2 per axis (equal allowed), in either order of change
    assert store.set("ATT_M1_R", 3.0) == (True, None)
    ok, msg = store.set("ATT_M2_R", 2.9)
    assert not ok and "ATT_M1_R (3) must be <= ATT_M2_R (2.9)" in msg
    assert not store.set("ATT_M1_Y", 0.31)[0]
    assert store.set("ATT_M2_Y", 0.5) == (True, None) and store.set("ATT_M1_Y", 0.31) == (True, None)
    # thrust_min < thrust_max
    assert not store.set("POS_THR_MIN", 37.0)[0]
    assert not store.set("POS_THR_MAX", 4.1)[0]
    assert store.set("POS_THR_MAX", 40.0) == (True, None) and store.set("POS_THR_MIN", 37.0) == (True, None)
    cp = store.controller_params()
    assert cp.rates.outer_hz == 250.0 and cp.attitude.m1[0] == 3.0 and cp.position.thrust_min == 37.0


def test_random_sets_never_produce_a_configuration_that_fails_to_load(cp):
    rng = random.Random(1234)
    store = ParamStore(cp)
    accepted = refused = 0
    for _ in range(600):
        d = rng.choice(PARAM_TABLE)
        cur = store.get(d.name)
        if d.ptype == "INT32":
            value = rng.choice((-1, 0, 1, 2, 0.5))
        else:
            value = rng.choice((0.0, -cur, cur * rng.uniform(0.3, 3.0), rng.uniform(0.0, 2.0 * (d.max or 10.0))))
        ok, msg = store.set(d.name, value)
        accepted += ok
        refused += not ok
        assert (msg is None) == ok
        got = store.controller_params()
        _assert_same(controller_from_dict(controller_to_dict(got), got.source), got, source=True)
    assert accepted > 100 and refused > 100


def test_changed_since_start_and_pending_reboot(store):
    assert store.set("ATT_LAM_R", 1.0) == (True, None)
    assert store.set("RATE_INNER_HZ", 1000.0) == (True, None)
    assert store.set("TKF_BACKEND", 1) == (True, None)
    assert store.changed_since_start() == {"RATE_INNER_HZ": 1000.0, "ATT_LAM_R": 1.0, "TKF_BACKEND": 1}
    assert store.pending_reboot() == ["RATE_INNER_HZ", "TKF_BACKEND"]
    assert store.set("RATE_INNER_HZ", 500.0) == (True, None)  # back to the start value
    assert store.pending_reboot() == ["TKF_BACKEND"]


def test_controller_params_rebuilds_vectors_like_the_loader(store):
    assert store.set("MANIP_COMFORT_Y", 0.05) == (True, None)
    assert store.set("ATT_RHO_Y", 6.0) == (True, None)
    cp = store.controller_params()
    assert isinstance(cp.arm.comfort_frd, np.ndarray) and not cp.arm.comfort_frd.flags.writeable
    assert cp.arm.comfort_frd.tolist() == [0.15, 0.05, 0.25]
    assert cp.attitude.rho == (20.0, 20.0, 6.0) and isinstance(cp.attitude.rho, tuple)
    assert cp.position.mass == store.base.position.mass and cp.source == store.base.source
    assert store.controller_params() is cp  # cached until the next set


# -- wire encoding -----------------------------------------------------------------------
@pytest.mark.parametrize("value", [0, 1, -1, -100, 42, 2**31 - 1, -(2**31), 2**24 + 3])
def test_int32_bytewise_round_trip_through_pymavlink(value):
    f = encode_value("INT32", value)
    assert struct.pack("<f", f) == struct.pack("<i", value)  # the int's bytes, read as a float32
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    msg = mavlink.MAVLink_param_value_message(wire_name_bytes("TKF_BACKEND"), f, MAV_PARAM_TYPE["INT32"], 74, 3)
    back = mav.decode(bytearray(msg.pack(mav)))
    assert decode_value("INT32", back.param_value) == value


def test_encoding_details():
    assert encode_value("INT32", 1) == struct.unpack("<f", b"\x01\x00\x00\x00")[0]
    assert encode_value("INT32", 3.0) == encode_value("INT32", 3)
    assert encode_value("FLOAT", 0.75) == 0.75 and decode_value("FLOAT", 0.75) == 0.75
    assert decode_value("INT32", encode_value("INT32", -7)) == -7
    for bad in (0.5, 2**31, -(2**31) - 1, float("nan"), -8388607):  # last: a signalling-NaN pattern
        with pytest.raises(ValueError):
            encode_value("INT32", bad)
    with pytest.raises(ValueError, match="float32"):
        encode_value("FLOAT", 1e39)
    with pytest.raises(ValueError):
        encode_value("UINT8", 1)
    with pytest.raises(ValueError):
        decode_value("REAL64", 1.0)


def test_every_store_value_survives_encode_decode(store):
    for name in store.names():
        v = store.get(name)
        assert decode_value(store.ptype(name), encode_value(store.ptype(name), v)) == v


def test_wire_names():
    assert wire_name("ATT_LAM_R") == "ATT_LAM_R" + "\0" * 7
    assert wire_name("MPC_Z_VEL_MAX_UP") == "MPC_Z_VEL_MAX_UP"  # 16: no terminator
    assert wire_name_bytes("NAV_ACC_RAD") == b"NAV_ACC_RAD" + b"\0" * 5
    for bad in ("", "A" * 17, "ATT\x01", "TILT_\u00b0"):
        with pytest.raises(ValueError):
            wire_name(bad)
    assert parse_wire_name(b"ATT_LAM_R\0\0\0\0\0\0\0") == "ATT_LAM_R"
    assert parse_wire_name("ATT_LAM_R\0\0") == "ATT_LAM_R"
    assert parse_wire_name(b"MPC_Z_VEL_MAX_UP") == "MPC_Z_VEL_MAX_UP"
    assert parse_wire_name(b"AB\0junk") == "AB"
    for bad in (b"", b"\0" * 16, b"\xffABC", b"AB\x07C", "AB\tC", b"A" * 17, 42):
        with pytest.raises(ValueError):
            parse_wire_name(bad)


def test_names_round_trip_through_pymavlink(store):
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    for name in store.names():
        msg = mavlink.MAVLink_param_set_message(1, 1, wire_name_bytes(name), 0.0, MAV_PARAM_TYPE[store.ptype(name)])
        got = mav.decode(bytearray(msg.pack(mav)))
        assert parse_wire_name(got.param_id) == name
        assert parse_wire_name(got._param_id_raw) == name


# -- YAML --------------------------------------------------------------------------------
def test_controller_to_dict_round_trip(cp, store):
    d = controller_to_dict(cp)
    yaml.safe_dump(d)  # plain types only
    assert d["position"]["tilt_max_deg"] == 35.0 and "tilt_max" not in d["position"]
    _assert_same(controller_from_dict(d, cp.source), cp, source=True)
    for name, value in (("POS_TILT_MAX", 33.3), ("MANIP_COMFORT_X", 0.123456789), ("RATE_DT_MIN", 1.7e-4)):
        assert store.set(name, value) == (True, None)
    got = store.controller_params()
    _assert_same(
        controller_from_dict(yaml.safe_load(yaml.safe_dump(controller_to_dict(got))), got.source), got, source=True
    )


def test_overlay_save_load_round_trip(cp, store, tmp_path):
    for name, value in (
        ("ATT_LAM_P", 0.8),
        ("POS_TILT_MAX", 30.0),
        ("RATE_INNER_HZ", 1000.0),
        ("FEAT_CONTACT_FF", 0),
        ("TKF_BACKEND", 1),
        ("MANIP_COMFORT_Z", 0.2),
        ("COM_OF_LOSS_T", 2.5),
    ):
        assert store.set(name, value) == (True, None)
    path = tmp_path / "params.yaml"
    save_overlay(store, path)
    text = path.read_text()
    assert text.startswith("# uam-fc parameter overlay")
    assert "RATE_INNER_HZ, TKF_BACKEND" in text
    assert yaml.safe_load(text) == {
        "rates": {"inner_hz": 1000.0},
        "features": {"contact_feedforward": False},
        "attitude": {"lam": [0.75, 0.8, 0.5]},
        "position": {"tilt_max_deg": 30.0},
        "torque_kf": {"backend": "filterpy"},
        "arm": {"comfort_frd": [0.15, 0.0, 0.2]},
        "commander": {"offboard_timeout": 2.5},
    }
    loaded = load_overlay(cp, path)
    _assert_same(loaded, store.controller_params())
    assert str(path) in loaded.source
    # a store started from the merged configuration sees exactly the changed values
    assert {n: ParamStore(loaded).get(n) for n in store.changed_since_start()} == store.changed_since_start()


def test_empty_overlay_gives_the_base(cp, store, tmp_path):
    path = tmp_path / "empty.yaml"
    save_overlay(store, path)
    assert yaml.safe_load(path.read_text()) is None
    _assert_same(load_overlay(cp, path), cp)


@pytest.mark.parametrize(
    "text,where",
    [
        ("attitude:\n  lamda: [1.0, 1.0, 1.0]\n", "attitude: unknown key(s): lamda"),
        ("gains:\n  kp: 1\n", "unknown key(s): gains"),
        ("rates:\n  outer_hz: 300\n", "rates.outer_hz"),
        ("attitude:\n  m1: [5.0, 2.0, 0.2]\n", "attitude.m1"),
        ("position:\n  tilt_max_deg: 95\n", "position.tilt_max_deg"),
        ("attitude: 3\n", "attitude"),
        ("- 1\n- 2\n", "<top>"),
    ],
)
def test_bad_overlay_names_file_and_key(cp, tmp_path, text, where):
    path = tmp_path / "bad_overlay.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as exc:
        load_overlay(cp, path)
    assert str(path) in str(exc.value) and where in str(exc.value), str(exc.value)


def test_missing_overlay_file_is_a_config_error(cp, tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_overlay(cp, tmp_path / "nope.yaml")


# -- hot apply ---------------------------------------------------------------------------
def _state(t, p, w=(0.0, 0.0, 0.0)):
    return VehicleState(t, np.array(p, float), np.zeros(3), np.array((1.0, 0.0, 0.0, 0.0)), np.array(w, float))


def _tick(fc, k, sp):
    """A climbed, slightly displaced vehicle with an unexplained roll rate: the torque KF and
    the I&I estimate both have something to estimate."""
    t = k * 0.002
    p = (0.0, 0.0, -1.0) if k < 5 else (0.3, -0.2, -1.3)
    w = (0.0, 0.0, 0.0) if k < 5 else (0.05, -0.02, 0.0)
    imu = ImuSample(t, np.array(w), np.array((0.0, 0.0, -9.81)))
    arm = ArmState(t, np.zeros(3), np.zeros(3), np.zeros(3))
    return fc.update(t, sp, odometry=_state(t, p, w), imu=imu, arm=arm)


SP = Setpoints(vehicle=PositionSetpoint(np.array((0.0, 0.0, -1.5))))


def _flown(vehicle, cp, n=120):
    fc = FlightController(vehicle, cp)
    for k in range(n):
        _tick(fc, k, SP)
    return fc


def _snapshot(fc):
    st, kf, pos = fc.status(), fc.torque_kf.status(), fc.position.status()
    return dict(
        tau_hat=kf.tau_hat_frd.tolist(),
        omega_hat=kf.omega_hat_frd.tolist(),
        tau_std=kf.tau_std_frd.tolist(),
        kf_updates=kf.updates,
        d_hat=st.d_hat_ned.tolist(),
        d_hat_raw=pos.d_hat_raw_ned.tolist(),
        nav_p=list(fc.nav.p_ned),
        nav_v=list(fc.nav.v_ned),
        nav_q=list(fc.nav.q_wxyz),
        tick=fc.tick,
        airborne=fc.airborne,
        q_sp=st.q_sp.tolist(),
        t_outer=fc.t_outer,
    )


def test_set_params_with_the_same_values_changes_nothing(vehicle, cp):
    fc, ref = _flown(vehicle, cp), _flown(vehicle, cp)
    fc.set_params(ParamStore(cp).controller_params())
    for k in range(120, 220):
        a, b = _tick(fc, k, SP), _tick(ref, k, SP)
        assert a.actuators.motors.tolist() == b.actuators.motors.tolist()
    assert _snapshot(fc) == _snapshot(ref)


def test_attitude_gain_changes_the_torque_but_keeps_estimator_state(vehicle, cp):
    # At the free-air estimator rate the force estimate of this short flight grows until the
    # mixer clips roll and pitch alike, and a roll gain could not show in the torque: one rate.
    cp = dataclasses.replace(cp, position=dataclasses.replace(cp.position, estimator_rate_free=0.0))
    fc, ref = _flown(vehicle, cp), _flown(vehicle, cp)
    before = _snapshot(fc)
    assert fc.airborne and max(map(abs, before["tau_hat"])) > 1e-3 and max(map(abs, before["d_hat"])) > 1e-2
    store = ParamStore(cp)
    assert store.set("ATT_LAM_R", 1.5) == (True, None)
    assert store.set("ATT_RHO_P", 30.0) == (True, None)
    fc.set_params(store.controller_params())
    assert _snapshot(fc) == before  # nothing reset
    assert fc.attitude.params.lam == (1.5, 0.75, 0.5) and fc.params.attitude.rho == (20.0, 30.0, 5.5)
    _tick(fc, 120, SP)
    _tick(ref, 120, SP)
    a, b = fc.status(), ref.status()
    # the KF ran on the same input (last tick's torque) from the same state: same estimate
    assert a.tau_hat_frd.tolist() == b.tau_hat_frd.tolist()
    assert abs(a.torque_cmd_frd[0] - b.torque_cmd_frd[0]) > 1e-4
    assert abs(a.torque_cmd_frd[1] - b.torque_cmd_frd[1]) > 1e-4


def test_position_gain_change_keeps_the_force_estimate_continuous(vehicle, cp):
    fc = _flown(vehicle, cp, n=125)  # tick 125: outer loop just ran at 120
    pos = fc.position.status()
    assert np.linalg.norm(pos.d_hat_raw_ned) > 1e-2
    store = ParamStore(cp)
    assert store.set("POS_EST_RATE", 0.75) == (True, None)
    assert store.set("POS_EST_RATE_F", 0.75) == (True, None)  # the rate in use in free air
    assert store.set("POS_LAM_X", 3.5) == (True, None)
    fc.set_params(store.controller_params())
    p = fc.position.params
    assert p.estimator_rate == 0.75 and p.lam[0] == 3.5 and p.mass == vehicle.total_mass
    # the last tick's errors give the same estimate (omega_hat + gamma r, omega_hat after
    # that tick's integration step) under the new gains
    e, r_old, lam_old = pos.e_ned, pos.r_ned, np.array(cp.position.lam)
    # the gain in use on that tick: the free-air rate only while the tool neither presses nor touches
    free_rate = cp.position.estimator_rate_free if fc.position._free else 0.0
    gamma_old = (free_rate or cp.position.estimator_rate) * vehicle.total_mass
    r_new = r_old + (np.array(p.lam) - lam_old) * e
    np.testing.assert_allclose(
        fc.position.status().omega_hat_ned + p.gamma * r_new, pos.omega_hat_ned + gamma_old * r_old, rtol=0, atol=1e-12
    )
    assert fc.status().d_hat_ned.tolist() == pos.d_hat_ned.tolist()
    ref = _flown(vehicle, cp, n=125)
    for k in range(125, 131):
        _tick(fc, k, SP)
        _tick(ref, k, SP)
    # next outer tick: the estimate follows the unchanged controller's to well within the
    # kick a plain gain swap would give (gamma_new r' - gamma_old r)
    kick = np.linalg.norm(p.gamma * r_new - gamma_old * r_old)
    assert kick > 0.5
    diff = np.linalg.norm(fc.position.status().d_hat_raw_ned - ref.position.status().d_hat_raw_ned)
    assert diff < 0.1 * kick


def test_features_and_arm_constants_are_hot(vehicle, cp):
    fc = _flown(vehicle, cp)
    store = ParamStore(cp)
    assert store.set("FEAT_ARM_FF", 0) == (True, None)
    assert store.set("MANIP_COMFORT_X", 0.05) == (True, None)
    assert store.set("RATE_DT_MAX", 0.01) == (True, None)
    fc.set_params(store.controller_params())
    assert fc.position.params.mass == vehicle.total_mass  # mass as in __init__
    assert not fc.params.features.arm_feedforward and fc.params.rates.dt_max == 0.01
    _tick(fc, 120, SP)
    assert fc.status().tau_ff_frd.tolist() == [0.0, 0.0, 0.0]
    ref = FlightController(vehicle, store.controller_params())
    # set_params evaluates __init__'s expression on the same parameters: bit-identical
    np.testing.assert_allclose(fc._comfort_ned, ref._comfort_ned, rtol=0, atol=0)


def test_reboot_required_fields_do_not_change_the_running_rates(vehicle, cp):
    fc = _flown(vehicle, cp)
    divs = (fc.outer_div, fc.arm_div, fc.dt_nominal)
    K = fc.nav.K.copy()
    store = ParamStore(cp)
    for name, value in (
        ("RATE_INNER_HZ", 1000.0),
        ("RATE_OUTER_HZ", 50.0),
        ("RATE_ARM_HZ", 200.0),
        ("TKF_BACKEND", 1),
        ("NAVF_ODOM_RATE", 100.0),
    ):
        assert store.set(name, value) == (True, None)
    assert store.pending_reboot() == ["RATE_INNER_HZ", "RATE_OUTER_HZ", "RATE_ARM_HZ", "TKF_BACKEND", "NAVF_ODOM_RATE"]
    before = _snapshot(fc)
    fc.set_params(store.controller_params())
    assert (fc.outer_div, fc.arm_div, fc.dt_nominal) == divs
    assert fc.params.rates == cp.rates
    assert fc.params.torque_kf.backend == "numpy" and fc.torque_kf.params.backend == "numpy"
    assert fc.params.nav.odometry_rate == 250.0 and fc.nav.params.odometry_rate == 250.0
    np.testing.assert_array_equal(fc.nav.K, K)
    assert _snapshot(fc) == before
    ticks = [fc.tick]
    thrusts = []
    for k in range(120, 140):
        _tick(fc, k, SP)
        thrusts.append(fc.thrust_n)
    changes = [i for i in range(1, len(thrusts)) if thrusts[i] != thrusts[i - 1]]
    assert changes and all((120 + i) % divs[0] == 0 for i in changes) and fc.tick == ticks[0] + 20


def test_nav_noise_change_recomputes_the_gain_and_keeps_the_state(vehicle, cp):
    fc = _flown(vehicle, cp)
    K, p, q = fc.nav.K.copy(), list(fc.nav.p_ned), fc.nav.q_wxyz
    store = ParamStore(cp)
    assert store.set("NAVF_POS_NOISE", 0.01) == (True, None)
    fc.set_params(store.controller_params())
    assert fc.nav.params.position_noise == 0.01
    assert not np.allclose(fc.nav.K, K) and fc.nav.p_ned == p and fc.nav.q_wxyz == q


def test_invalid_set_params_changes_nothing(vehicle, cp):
    fc = _flown(vehicle, cp)
    params = fc.params
    bad = dataclasses.replace(cp, rates=dataclasses.replace(cp.rates, dt_min=0.05))
    with pytest.raises(ValueError, match="dt_min"):
        fc.set_params(bad)
    assert fc.params is params
    with pytest.raises(TypeError):
        fc.set_params({"attitude": {}})


@pytest.mark.parametrize("backend", ["numpy", "filterpy"])
def test_torque_kf_set_params_keeps_x_and_p(backend):
    J = np.array((0.029, 0.029, 0.055))
    p = TorqueKFParams(backend=backend)
    kf, ref = TorqueKalmanFilter(p, J), TorqueKalmanFilter(p, J)
    rng = np.random.default_rng(3)
    for _ in range(50):
        w, t = rng.normal(0, 0.05, 3), rng.normal(0, 0.1, 3)
        kf.update(w, t, 0.002)
        ref.update(w, t, 0.002)
    s0 = kf.status()
    kf.set_params(
        dataclasses.replace(
            p, gyro_noise_std=0.02, torque_noise_density=0.1, backend="numpy" if backend == "filterpy" else "filterpy"
        )
    )
    s1 = kf.status()
    assert kf.params.backend == backend and kf.params.gyro_noise_std == 0.02
    for f in ("tau_hat_frd", "omega_hat_frd", "tau_std_frd", "omega_std_frd", "tau_rotor_frd"):
        assert getattr(s1, f).tolist() == getattr(s0, f).tolist()
    assert s1.updates == s0.updates
    w, t = rng.normal(0, 0.05, 3), rng.normal(0, 0.1, 3)
    a, b = kf.update(w, t, 0.002), ref.update(w, t, 0.002)
    assert not np.allclose(a.tau_hat_frd, b.tau_hat_frd, rtol=0, atol=1e-12)
    # the same as a filter built with the new noise model carrying the old state is not
    # observable from outside; check instead that the new Q and R are those of a fresh filter
    fresh = TorqueKalmanFilter(kf.params, J)
    fresh.update(w, t, 0.002)
    np.testing.assert_array_equal(kf._Q, fresh._Q)
    np.testing.assert_array_equal(kf._R, fresh._R)


def test_attitude_set_params_validates_type():
    from uam_fc.control.attitude import AttitudeController

    c = AttitudeController()
    with pytest.raises(TypeError):
        c.set_params({"lam": (1, 1, 1)})
    c.set_params(AttitudeParams(lam=(1.0, 1.0, 1.0)))
    assert c.params.lam == (1.0, 1.0, 1.0)
