"""world/sensor_table: one declaration per world.sensors key gives SensorConfig's rules, the
loader's keys, the campaign generator's keys and the tables of docs/sensors.md; each rule is
checked where SensorConfig is built, and the loader names the file's key."""

from __future__ import annotations

import dataclasses
import math

import pytest

from uam_fc.config import ConfigError
from uam_sitl.campaign.generators import NOISE_KEYS, SENSOR_KEYS
from uam_sitl.sensor_presets import PRESETS
from uam_sitl.world import SensorConfig, WorldError, world_from_document
from uam_sitl.world.sensor_table import SENSOR_TABLE, sensor_key
from uam_sitl.world.sensors_doc import PAGE, sensors_page

NUMBERS = [k for k in SENSOR_TABLE if k.kind == "number"]


def test_docs_sensors_md_is_generated_from_the_table():
    """Regenerate with `python -m uam_sitl.world.sensors_doc`."""
    text = PAGE.read_text()
    assert sensors_page(text) == text


def test_every_field_but_the_joint_rate_noise_has_a_key():
    fields = {f.name for f in dataclasses.fields(SensorConfig)}
    assert {k.field for k in SENSOR_TABLE} == fields - {"joint_rate_noise"}


def test_every_preset_key_is_declared():
    for name, preset in PRESETS.items():
        for key in preset:
            assert sensor_key(key).kind in ("number", "flag"), (name, key)


def test_the_generator_sets_the_rate_and_noise_keys_in_their_draw_order():
    assert list(SENSOR_KEYS) == [
        "odometry_rate",
        "position_noise",
        "velocity_noise",
        "attitude_noise_deg",
        "gyro_rate",
        "gyro_noise",
        "accel_noise",
        "arm_rate",
        "joint_noise",
        "force_noise",
    ]
    assert SENSOR_KEYS["attitude_noise_deg"] == math.degrees(SensorConfig().attitude_noise)
    assert SENSOR_KEYS["odometry_rate"] == SensorConfig().odometry_rate_hz
    assert NOISE_KEYS == tuple(k for k in SENSOR_KEYS if "noise" in k)


def _bounds(k):
    """(value just outside, the message's rule, a value at the bound that holds) per bound."""
    out = []
    for bound, op, outside in (
        (k.gt, ">", lambda b: b),
        (k.ge, ">=", lambda b: b - 0.5),
        (k.lt, "<", lambda b: b),
        (k.le, "<=", lambda b: b + 0.5),
    ):
        if bound is not None:
            out.append((outside(bound), f"must be {op} {bound}"))
    return out


@pytest.mark.parametrize("k", NUMBERS, ids=[k.key for k in NUMBERS])
def test_the_loader_reads_each_number_key_into_its_field(k):
    value = 0.25 if k.le is None else 0.5 * (k.ge + k.le)
    sensors = {"odometry_dropout_mean_s": 0.1, k.key: value}  # a dropout probability needs a mean burst
    s = world_from_document({"world": {"sensors": sensors}}, "m.yaml").sensors
    assert getattr(s, k.field) == k.to_field(value)


@pytest.mark.parametrize(
    "k, outside, rule",
    [(k, v, r) for k in NUMBERS for v, r in _bounds(k)],
    ids=[f"{k.key}{r.split()[2]}" for k in NUMBERS for _, r in _bounds(k)],
)
def test_each_bound_is_the_schemas_and_the_loader_names_the_key(k, outside, rule):
    with pytest.raises(WorldError) as exc:
        SensorConfig(**{k.field: k.to_field(outside)})
    assert str(exc.value).startswith(f"sensors.{k.field}: {rule}, got ")
    with pytest.raises(ConfigError) as exc:
        world_from_document({"world": {"sensors": {k.key: outside}}}, "m.yaml")
    assert str(exc.value) == f"m.yaml: world.sensors.{k.key}: {rule}, got {float(outside)}"  # the file's value
