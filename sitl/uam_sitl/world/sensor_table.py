"""Every key of ``world.sensors``, declared once: its field, unit, bounds and meaning.

The one place a sensor key is declared (as :mod:`uam_fc.control.param_table` declares the
controller's parameters). From :data:`SENSOR_TABLE` come

* the rules :class:`~.sensor_config.SensorConfig` checks, whether it is built in code or
  by the loader (the bounds in :meth:`SensorKey.check`, the one rule between two keys in
  :func:`check_dropout`);
* the loader's reading of ``world.sensors`` (:func:`uam_sitl.world.loader._read_sensors`:
  which keys, their types, the preset's and the dataclass's defaults, the unit conversion);
* the keys the campaign's ``sensors`` generator varies
  (:data:`uam_sitl.campaign.generators.SENSOR_KEYS`);
* the key table of ``docs/sensors.md`` (:mod:`.sensors_doc`).

Order matters: the rows go stream by stream (the preset, odometry, IMU, arm and wrist), and
the keys the generator varies keep the order in which it draws them. Bounds are in file
units; a key given in degrees (``deg``) has bounds that do not depend on the unit (0 or
none), so the field in radians is checked with the same ones. The defaults are the dataclass's
(:class:`~.sensor_config.SensorConfig`); the presets' values are
:data:`uam_sitl.sensor_presets.PRESETS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..sensor_presets import PRESET_NAMES
from .checks import choice, flag, invalid, number

__all__ = [
    "SensorKey",
    "SENSOR_TABLE",
    "ODOMETRY_RATE_RANGE_HZ",
    "STREAMS",
    "DELAY_FIELDS",
    "sensor_key",
    "check_dropout",
    "DROPOUT_RULE",
]

#: the odometry rate's range (Hz), both ends included
ODOMETRY_RATE_RANGE_HZ = (20.0, 250.0)
#: the streams the rows are grouped by, in order
STREAMS = ("preset", "odometry", "IMU", "arm and wrist sensor")


@dataclass(frozen=True, slots=True)
class SensorKey:
    """One key of ``world.sensors``.

    ``key``: the YAML key; ``field``: the :class:`~.sensor_config.SensorConfig` field it
    sets. ``kind``: ``number`` (a float within ``gt``/``ge``/``lt``/``le``), ``flag`` (true
    or false), ``choice`` (one of ``choices``) or ``fault`` (the ``force_fault`` mapping, read
    into a :class:`~.sensor_config.ForceFault`). ``unit`` and ``doc`` (what it is) for the
    documentation; ``stream``: one of :data:`STREAMS`. ``deg``: degrees in the file,
    radians in the field. ``alias``: an older key the loader also reads (a file gives one of
    the two). ``vary``: the campaign's ``sensors`` generator may set it.
    """

    key: str
    field: str
    unit: str
    doc: str
    stream: str
    kind: str = "number"
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple = ()
    deg: bool = False
    alias: str | None = None
    vary: bool = False

    def __post_init__(self):
        if self.stream not in STREAMS or self.kind not in ("number", "flag", "choice", "fault"):
            raise ValueError(f"sensors.{self.key}: stream {self.stream!r} or kind {self.kind!r} unknown")
        if self.deg and any(b not in (None, 0.0) for b in (self.gt, self.ge, self.lt, self.le)):
            raise ValueError(f"sensors.{self.key}: a key in degrees takes bounds of 0 only (the field is in rad)")

    @property
    def vary_key(self) -> str:
        """The key the campaign generator writes: the older name where there is one, as
        campaign files give it (``vary.sensors.odometry_rate``)."""
        return self.alias or self.key

    def to_field(self, file_value):
        """A file value in the field's unit."""
        return math.radians(file_value) if self.deg else file_value

    def to_file(self, field_value):
        """A field value in the file's unit."""
        return math.degrees(field_value) if self.deg else field_value

    def check(self, value) -> None:
        """:class:`~.checks.WorldError` naming ``sensors.<field>`` if the field value
        ``value`` breaks this key's rule (its type, bounds or choices)."""
        if self.kind == "number":
            number(value, "sensors", self.field, gt=self.gt, ge=self.ge, lt=self.lt, le=self.le)
        elif self.kind == "flag":
            flag(value, "sensors", self.field)
        elif self.kind == "choice":
            choice(value, "sensors", self.field, self.choices)


_K = SensorKey
_RATE = dict(gt=0.0)
_NONNEG = dict(ge=0.0)

SENSOR_TABLE: tuple[SensorKey, ...] = (
    _K(
        "preset",
        "preset",
        "-",
        "the defaults of every other key: `mocap`, `vio` or `degraded`",
        "preset",
        kind="choice",
        choices=PRESET_NAMES,
    ),
    # odometry
    _K(
        "odometry_rate_hz",
        "odometry_rate_hz",
        "Hz",
        "odometry rate, any value in the range (see Rates)",
        "odometry",
        ge=ODOMETRY_RATE_RANGE_HZ[0],
        le=ODOMETRY_RATE_RANGE_HZ[1],
        alias="odometry_rate",
        vary=True,
    ),
    _K("position_noise", "position_noise", "m", "odometry position, white, per axis", "odometry", **_NONNEG, vary=True),
    _K("velocity_noise", "velocity_noise", "m/s", "odometry velocity", "odometry", **_NONNEG, vary=True),
    _K(
        "attitude_noise_deg",
        "attitude_noise",
        "deg",
        "odometry attitude, small body-frame rotation per axis",
        "odometry",
        **_NONNEG,
        deg=True,
        vary=True,
    ),
    _K("odometry_latency_ms", "odometry_latency_ms", "ms", "odometry delay, constant", "odometry", **_NONNEG),
    _K(
        "odometry_jitter_ms",
        "odometry_jitter_ms",
        "ms",
        "odometry delay, uniform in [-jitter, +jitter] on top",
        "odometry",
        **_NONNEG,
    ),
    _K(
        "odometry_dropout_prob",
        "odometry_dropout_prob",
        "-",
        "probability per odometry sample that a burst starts",
        "odometry",
        ge=0.0,
        lt=1.0,
    ),
    _K(
        "odometry_dropout_mean_s",
        "odometry_dropout_mean_s",
        "s",
        "mean burst length (exponential); > 0 when the probability is",
        "odometry",
        **_NONNEG,
    ),
    # IMU
    _K("gyro_rate", "imu_rate_hz", "Hz", "IMU rate (nearest divisor of the plant rate)", "IMU", **_RATE, vary=True),
    _K("gyro_noise", "gyro_noise", "rad/s", "gyro and odometry body rate", "IMU", **_NONNEG, vary=True),
    _K("accel_noise", "accel_noise", "m/s^2", "accelerometer", "IMU", **_NONNEG, vary=True),
    _K("imu_latency_ms", "imu_latency_ms", "ms", "IMU delay, constant", "IMU", **_NONNEG),
    _K("imu_jitter_ms", "imu_jitter_ms", "ms", "IMU delay, uniform in [-jitter, +jitter] on top", "IMU", **_NONNEG),
    _K("gyro_bias", "gyro_bias", "rad/s", "std of the per-axis constant gyro bias, drawn per run", "IMU", **_NONNEG),
    _K("gyro_bias_walk", "gyro_bias_walk", "rad/s/sqrt(s)", "gyro bias random walk", "IMU", **_NONNEG),
    _K("accel_bias", "accel_bias", "m/s^2", "std of the constant accelerometer bias", "IMU", **_NONNEG),
    _K("accel_bias_walk", "accel_bias_walk", "m/s^2/sqrt(s)", "accelerometer bias random walk", "IMU", **_NONNEG),
    _K("gyro_scale_error", "gyro_scale_error", "fraction", "std of the per-axis gyro scale error", "IMU", **_NONNEG),
    _K(
        "accel_scale_error",
        "accel_scale_error",
        "fraction",
        "std of the per-axis accelerometer scale error",
        "IMU",
        **_NONNEG,
    ),
    # arm and wrist sensor
    _K(
        "arm_rate",
        "arm_rate_hz",
        "Hz",
        "joint angle rate (nearest divisor of the plant rate)",
        "arm and wrist sensor",
        **_RATE,
        vary=True,
    ),
    _K(
        "wrist_rate_hz",
        "wrist_rate_hz",
        "Hz",
        "wrist F/T sample rate (nearest divisor of the plant rate); the arm state goes at the faster of"
        " the two, each carrying the joints and the force",
        "arm and wrist sensor",
        **_RATE,
    ),
    _K(
        "joint_noise",
        "joint_angle_noise",
        "rad",
        "joint angles (joint rates: 0.01 rad/s, not a file key)",
        "arm and wrist sensor",
        **_NONNEG,
        vary=True,
    ),
    _K("force_noise", "force_noise", "N", "wrist force, white, per axis", "arm and wrist sensor", **_NONNEG, vary=True),
    _K("arm_latency_ms", "arm_latency_ms", "ms", "arm state delay, constant", "arm and wrist sensor", **_NONNEG),
    _K(
        "arm_jitter_ms",
        "arm_jitter_ms",
        "ms",
        "arm state delay, uniform in [-jitter, +jitter] on top",
        "arm and wrist sensor",
        **_NONNEG,
    ),
    _K(
        "force_latency_ms",
        "force_latency_ms",
        "ms",
        "the force inside an arm sample is this much older than its joints (the F/T filter)",
        "arm and wrist sensor",
        **_NONNEG,
    ),
    _K(
        "force_bias",
        "force_bias",
        "N",
        "std of the constant force bias per axis, sensor frame",
        "arm and wrist sensor",
        **_NONNEG,
    ),
    _K(
        "force_drift",
        "force_drift",
        "N/sqrt(s)",
        "force random walk per axis, sensor frame",
        "arm and wrist sensor",
        **_NONNEG,
    ),
    _K(
        "force_tool_load",
        "force_tool_load",
        "bool",
        "the reading carries the tool's weight and inertia (any wrist sensor carries its tool: true in every preset)",
        "arm and wrist sensor",
        kind="flag",
    ),
    _K(
        "force_torque",
        "force_torque",
        "bool",
        "also the three torque channels (`ArmState.tau_ft_frd`)",
        "arm and wrist sensor",
        kind="flag",
    ),
    _K("torque_noise", "torque_noise", "N m", "wrist torque channels, white", "arm and wrist sensor", **_NONNEG),
    _K(
        "torque_bias",
        "torque_bias",
        "N m",
        "std of the torque channels' constant bias, sensor frame",
        "arm and wrist sensor",
        **_NONNEG,
    ),
    _K(
        "force_fault",
        "force_fault",
        "`{t_s, mode}`",
        "the sensor dies: `nan`, `freeze` or `zero` from `t_s` (s, >= 0) on; none by default",
        "arm and wrist sensor",
        kind="fault",
    ),
)

#: the delay fields, whose being non-zero makes a stream late (``SensorConfig.has_delay``)
DELAY_FIELDS = tuple(k.field for k in SENSOR_TABLE if k.unit == "ms")

_BY_KEY = {k.key: k for k in SENSOR_TABLE}
_BY_FIELD = {k.field: k for k in SENSOR_TABLE}
if len(_BY_KEY) != len(SENSOR_TABLE) or len(_BY_FIELD) != len(SENSOR_TABLE):
    raise ValueError("a sensor key or field is declared twice")


def sensor_key(key: str) -> SensorKey:
    """The declaration of ``world.sensors.<key>``; ``KeyError`` if there is none."""
    return _BY_KEY[key]


#: the rule between two keys, as the documentation states it (:func:`check_dropout`)
DROPOUT_RULE = "`odometry_dropout_mean_s` must be > 0 when `odometry_dropout_prob` is"


def check_dropout(prob: float, mean_s: float) -> None:
    """The rule between two keys: a dropout probability above 0 needs a mean burst length
    above 0; :class:`~.checks.WorldError` naming ``odometry_dropout_mean_s`` if the values
    break it."""
    if prob > 0.0 and not mean_s > 0.0:
        raise invalid("sensors", "odometry_dropout_mean_s", "must be > 0 s when odometry_dropout_prob > 0")
