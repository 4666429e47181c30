"""control/param_table: one declaration per parameter gives the dataclass defaults, the
loader's bounds, the MAVLink table and docs/parameters.md; each cross-rule is checked by the
loader, the self-validating dataclasses and the MAVLink PARAM_SET path."""

from __future__ import annotations

import dataclasses
import json
import math
import re

import numpy as np
import pytest

from uam_fc.config import ConfigError
from uam_fc.control.param_schema import Divides, Order, Param, declared
from uam_fc.control.param_table import CROSS_RULES, PARAMS, SECTIONS, param
from uam_fc.control.params import ControllerParams, controller_from_dict, load_controller
from uam_fc.gcs.params import PARAM_TABLE, SKIPPED_FIELDS, ParamStore
from uam_fc.params_doc import parameters_markdown

from helpers import REPO

PINNED = json.loads((REPO / "tests" / "data" / "params_4467adc.json").read_text())
# Declared after the pin (the ablation switches and the PID baseline's gain): everything
# else must still be the pinned table, in the pinned order.
ADDED_SINCE_PIN = {
    ("features", "position_integrator"): ["FEAT_POS_INT"],
    ("features", "wrist_sensor"): ["FEAT_WRIST_FT"],
    ("position", "k_i"): ["POS_KI_X", "POS_KI_Y", "POS_KI_Z"],
    ("arm", "joint_trim_rate"): ["MANIP_TRIM_RATE"],
    ("arm", "joint_trim_max"): ["MANIP_TRIM_MAX"],
    # issue 13: heading give-up, stiffness-scaled admittance, the contact guard
    ("attitude", "yaw_error_max"): ["ATT_YAW_ERR_MAX"],
    ("contact", "chatter_force"): ["CONT_CHATTER_F"],
    ("contact", "gain_scale_min"): ["CONT_GAIN_MIN"],
    ("contact", "max_force"): ["CONT_MAX_FORCE"],
    ("contact", "guard_ee_error"): ["CONT_GRD_EE_ERR"],
    ("contact", "guard_saturation_s"): ["CONT_GRD_SAT_T"],
    ("contact", "guard_tilt"): ["CONT_GRD_TILT"],
    ("contact", "guard_force_timeout"): ["CONT_GRD_F_TOUT"],
    ("contact", "guard_contact_lost_s"): ["CONT_GRD_LOST_T"],
    ("contact", "abort_ramp_s"): ["CONT_ABORT_RAMP"],
    ("contact", "yaw_slow_headroom"): ["CONT_YAW_SLOW"],
    # the friction measured while sliding and its yaw moment
    ("contact", "friction_yaw_share"): ["CONT_FR_YAW_SHR"],
    ("contact", "friction_force_min"): ["CONT_FR_F_MIN"],
    ("contact", "friction_trip_s"): ["CONT_FR_TRIP_T"],
    ("contact", "friction_min_speed"): ["CONT_FR_MIN_V"],
    # issue 15: wrist force sensor handling (a new section)
    ("wrist_ft", "compensate_tool"): ["WFT_COMP_TOOL"],
    ("wrist_ft", "tare"): ["WFT_TARE"],
    ("wrist_ft", "track_bias"): ["WFT_TRACK"],
    ("wrist_ft", "tare_window"): ["WFT_TARE_WIN"],
    ("wrist_ft", "tare_guard"): ["WFT_TARE_GUARD"],
    ("wrist_ft", "tare_max_joint_speed"): ["WFT_TARE_QDOT"],
    ("wrist_ft", "tare_max_spread"): ["WFT_TARE_SPREAD"],
    ("wrist_ft", "track_rate"): ["WFT_TRK_RATE"],
    ("wrist_ft", "track_max_rate"): ["WFT_TRK_MAXRATE"],
    ("wrist_ft", "track_max"): ["WFT_TRK_MAX"],
    # issue 15: the navigation filter's late odometry, biases, dead reckoning
    ("nav", "delay_compensation"): ["NAVF_DELAY_COMP"],
    ("nav", "bias_estimation"): ["NAVF_BIAS_EST"],
    ("nav", "attitude_noise"): ["NAVF_ATT_NOISE"],
    ("nav", "gyro_bias_noise"): ["NAVF_GB_NOISE"],
    ("nav", "accel_bias_noise"): ["NAVF_AB_NOISE"],
    ("nav", "history_s"): ["NAVF_HIST_T"],
    ("nav", "dead_reckoning_s"): ["NAVF_DR_HORIZON"],
    # the thrust-driven I&I estimator and the lead on the fed-forward force
    ("position", "estimator_rate_free"): ["POS_EST_RATE_F"],
    ("position", "estimator_thrust"): ["POS_EST_THRUST"],
    ("position", "ff_lead"): ["POS_FF_LEAD"],
    ("position", "ff_lead_tau"): ["POS_FF_LEAD_TAU"],
    ("position", "ff_lead_max"): ["POS_FF_LEAD_MAX"],
    # the touchdown law (uam_fc.control.touchdown)
    ("contact", "touch_filter_tau"): ["CONT_TOUCH_TAU"],
    ("contact", "touch_latency"): ["CONT_TOUCH_LAT"],
    ("contact", "servo_lag"): ["CONT_SERVO_LAG"],
    ("contact", "touch_sigmas"): ["CONT_TOUCH_NSIG"],
    ("contact", "touch_peak"): ["CONT_TOUCH_PEAK"],
}
_ADDED_NAMES = [n for names in ADDED_SINCE_PIN.values() for n in names]


def _leaf(x):
    """A field value as the fixture writes it (floats bit-exact as hex)."""
    if isinstance(x, (bool, np.bool_)):
        return ["bool", bool(x)]
    if isinstance(x, str):
        return ["str", x]
    if isinstance(x, float):
        return ["float", x.hex()]
    if isinstance(x, np.ndarray):
        return ["ndarray", str(x.dtype), x.flags.writeable, [_leaf(float(v)) for v in x]]
    if isinstance(x, tuple):
        return ["tuple", [_leaf(v) for v in x]]
    raise TypeError(repr(x))


# -- the same as before the declarations ------------------------------------------------
def test_mavlink_table_is_the_pinned_one():
    got = [
        dict(
            name=d.name,
            ptype=d.ptype,
            path=list(d.path),
            min=d.min,
            max=d.max,
            min_exclusive=d.min_exclusive,
            max_exclusive=d.max_exclusive,
            unit=d.unit,
            description=d.description,
            reboot_required=d.reboot_required,
            enum=None if d.enum is None else {str(k): v for k, v in d.enum.items()},
            convert=d.convert,
        )
        for d in PARAM_TABLE
        if d.name not in _ADDED_NAMES
    ]
    assert sorted(d.name for d in PARAM_TABLE if d.name in _ADDED_NAMES) == sorted(_ADDED_NAMES)
    assert [d["name"] for d in got] == [d["name"] for d in PINNED["mavlink_table"]]
    for g, want in zip(got, PINNED["mavlink_table"]):
        assert g == want, g["name"]
    assert {json.dumps(list(k)): v for k, v in SKIPPED_FIELDS.items()} == PINNED["skipped_fields"]


def test_loader_defaults_are_the_pinned_ones_bit_for_bit():
    cp = controller_from_dict({})
    got = {
        s: {
            f.name: _leaf(getattr(getattr(cp, s), f.name))
            for f in dataclasses.fields(getattr(cp, s))
            if (s, f.name) not in ADDED_SINCE_PIN
        }
        for s in SECTIONS
        if any((s, p.field) not in ADDED_SINCE_PIN for p in PARAMS if p.section == s)
    }
    assert got == PINNED["loader_defaults"]


# -- one declaration feeds the dataclasses and the loader -------------------------------
def _section_classes() -> dict[str, type]:
    cp = controller_from_dict({})
    return {f.name: type(getattr(cp, f.name)) for f in dataclasses.fields(ControllerParams) if f.name != "source"}


def test_dataclass_defaults_and_fields_come_from_the_declarations():
    classes = _section_classes()
    assert tuple(classes) == SECTIONS
    for section, cls in classes.items():
        obj = cls()
        assert [f.name for f in dataclasses.fields(cls)] == [p.field for p in PARAMS if p.section == section]
        for p in PARAMS:
            if p.section != section:
                continue
            value = getattr(obj, p.field)
            if p.array:
                assert isinstance(value, np.ndarray) and not value.flags.writeable
                assert tuple(value.tolist()) == p.default
            elif p.deg:
                assert value == math.radians(p.default)
            else:
                assert value == p.default and type(value) is type(p.default), (section, p.field)


def _doc(p: Param, value) -> dict:
    if p.is_vector:
        vec = list(p.default)
        vec[1] = value
        value = vec
    return {p.section: {p.yaml_key: value}}


@pytest.mark.parametrize(
    "p", [p for p in PARAMS if not isinstance(p.default, (bool, str))], ids=lambda p: f"{p.section}.{p.field}"
)
def test_loader_enforces_each_declared_bound(p):
    for bound, exclusive, outward in ((*p.lower, -1.0), (*p.upper, +1.0)):
        if bound is None:
            continue
        rules = [r for r in CROSS_RULES if r.section == p.section and p.field in r.fields]
        key = f"{p.section}.{p.yaml_key}" + ("[1]" if p.is_vector else "")
        op = (">" if exclusive else ">=") if outward < 0 else ("<" if exclusive else "<=")
        step = max(1e-6, abs(bound) * 1e-6)
        with pytest.raises(ConfigError, match=rf"<dict>: {re.escape(key)}: must be {op} {bound}"):
            controller_from_dict(_doc(p, bound + outward * step))
        if not rules:  # a value inside the bound loads (unless another field's rule objects)
            controller_from_dict(_doc(p, bound - outward * step))
            if exclusive:
                with pytest.raises(ConfigError, match=re.escape(key)):
                    controller_from_dict(_doc(p, bound))
            else:
                controller_from_dict(_doc(p, bound))


def test_enum_and_switch_keys():
    backend = param("torque_kf", "backend")
    with pytest.raises(ConfigError, match="torque_kf.backend: must be one of filterpy, numpy"):
        controller_from_dict({"torque_kf": {"backend": "scipy"}})
    assert {v: k for k, v in next(d for d in PARAM_TABLE if d.name == backend.mavlink).enum.items()} == {
        c: i for i, c in enumerate(backend.choices)
    }
    with pytest.raises(ConfigError, match="features.arm_feedforward: must be true or false"):
        controller_from_dict({"features": {"arm_feedforward": 1}})


# -- each cross-rule, written once, is checked on all three paths ----------------------
def _breaking_values(rule, cp: ControllerParams):
    """(lo, hi) field values of ``cp`` changed so that ``rule`` fails on element 0."""
    sec = getattr(cp, rule.section)
    lo, hi = getattr(sec, rule.lo), getattr(sec, rule.hi)
    if isinstance(rule, Divides):
        return 0.7 * hi, hi
    if isinstance(lo, tuple):
        return (hi[0] * 1.5, *lo[1:]), hi
    return (hi if rule.strict else hi * 1.5), hi


@pytest.mark.parametrize("rule", CROSS_RULES, ids=lambda r: r.name)
def test_each_cross_rule_is_checked_by_loader_and_mavlink(rule):
    cp = load_controller()
    lo, hi = _breaking_values(rule, cp)
    doc = {rule.section: {rule.lo: list(lo) if isinstance(lo, tuple) else lo}}
    with pytest.raises(ConfigError, match=rf"<dict>: {rule.section}\.{rule.lo}: must "):
        controller_from_dict(doc)
    store = ParamStore(cp)
    name = next(d.name for d in PARAM_TABLE if d.path[:2] == (rule.section, rule.lo))
    value = lo[0] if isinstance(lo, tuple) else lo
    ok, msg = store.set(name, value)
    assert not ok and msg.startswith(f"{name} = ") and "must" in msg, msg
    assert store.get(name) != value


@pytest.mark.parametrize(
    "rule", [r for r in CROSS_RULES if r.section in ("attitude", "position")], ids=lambda r: r.name
)
def test_self_validating_dataclasses_check_their_rules(rule):
    cp = load_controller()
    lo, _ = _breaking_values(rule, cp)
    with pytest.raises(ValueError, match=rf"^{rule.lo} must be"):
        dataclasses.replace(getattr(cp, rule.section), **{rule.lo: lo})


def test_rule_messages():
    m = Order("x", "attitude", "m1", "m2", strict=False)
    assert (
        m.violation((4.0, 2.0, 0.2), (3.0, 3.0, 0.3))
        == "must be <= m2 per axis, got m1=[4.0, 2.0, 0.2], m2=[3.0, 3.0, 0.3]"
    )
    assert m.violation((3.0, 3.0, 0.3), (3.0, 3.0, 0.3)) is None
    t = Order("y", "position", "thrust_min", "thrust_max", strict=True)
    assert t.violation(40.0, 37.0) == "must be < 37.0 (thrust_max), got 40.0"
    assert t.wire_violation("POS_THR_MIN", 37.0, "POS_THR_MAX", 37.0) == "POS_THR_MIN (37) must be < POS_THR_MAX (37)"
    d = Divides("z", "rates", "outer_hz", "inner_hz")
    assert d.violation(300.0, 500.0) == "must divide inner_hz (500) by a whole number, got 300"
    assert d.violation(1000.0, 500.0) == "must be <= 500.0 (inner_hz), got 1000.0"
    assert d.violation(250.0, 500.0) is None
    assert d.wire_violation("RATE_OUTER_HZ", 100.0, "RATE_INNER_HZ", 250.0) == (
        "RATE_OUTER_HZ (100) must divide RATE_INNER_HZ (250) by a whole number"
    )


# -- declarations refuse what they cannot mean -----------------------------------------
def test_bad_declarations_are_refused():
    with pytest.raises(ValueError, match="lower"):
        Param("s", "f", 1.0, gt=0.0, ge=0.0, mavlink="F")
    with pytest.raises(ValueError, match="MAVLink"):
        Param("s", "f", 1.0)
    with pytest.raises(ValueError, match="vector"):
        Param("s", "f", (1.0, 2.0), mavlink="F_", axes="RPY")
    with pytest.raises(ValueError, match="choices"):
        Param("s", "f", "c", choices=("a", "b"), mavlink="F")


def test_declared_refuses_a_class_that_differs_from_the_table():
    with pytest.raises(TypeError, match="differ"):

        @dataclasses.dataclass(frozen=True)
        @declared(PARAMS, "nav")
        class Nav:  # noqa: F841 - a field is missing
            accel_noise: float


# -- the generated reference ------------------------------------------------------------
def test_docs_parameters_md_is_generated_from_the_table():
    """Regenerate with `python -m uam_fc.params_doc > docs/parameters.md`."""
    assert (REPO / "docs" / "parameters.md").read_text() == parameters_markdown()
    text = parameters_markdown()
    for p in PARAMS:
        assert f"| `{p.yaml_key}` |" in text
    for r in CROSS_RULES:
        assert r.name in text
