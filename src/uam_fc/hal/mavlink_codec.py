"""MAVLink 2 on the wire: frame layout, precompiled codecs and every field, unit and frame
conversion of the vehicle link (``docs/links.md``).

This is the only module that knows MAVLink field names, positions, units and frames;
the links (:mod:`~uam_fc.hal.mavlink_vehicle`, :mod:`~uam_fc.hal.mavlink_plant`) see
:mod:`uam_fc.messages` and flat value tuples only. Pure: no I/O, no clock.

* plant -> controller: ``HIL_SENSOR`` (IMU, body FRD) and ``ODOMETRY`` (pose in
  ``MAV_FRAME_LOCAL_NED``, velocity in the child frame ``MAV_FRAME_BODY_FRD`` as the
  MAVLink definition prescribes: ``child_frame_id`` is the frame of the twist);
* controller -> plant: ``HIL_ACTUATOR_CONTROLS`` (motors 0..3 in [0, 1],
  ``MAV_MODE_FLAG_SAFETY_ARMED`` when armed, ``HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP``).

``time_usec`` carries the sample time ``t_s`` in integer microseconds.

Codecs. A lockstep tick carries ``HIL_SENSOR`` (and every other tick ``ODOMETRY``) one
way and ``HIL_ACTUATOR_CONTROLS`` the other. pymavlink's generic path builds a message
object, a header object and a CRC object per frame and, on decode, re-sorts the fields
through Python loops: 25-90 us per frame on this machine, a large share of a tick. These
codecs do the same work with one ``struct`` call per payload and one CRC call per frame.

Nothing here is hand-written wire knowledge: the payload layout (``struct`` format in
wire order), the message id and the CRC extra byte come from pymavlink's generated
``common`` dialect classes, and the CRC is the dialect's own (``fastcrc`` when pymavlink
has it). The acceptance rules are pymavlink's ``MAVLink.decode``: a payload shorter than
the message is zero-padded (MAVLink 2 truncation), a longer one is cut, a signature
block is not checked (the vehicle link does not sign). ``tests/test_mavlink_codec.py``
checks both directions byte for byte against pymavlink.

Values travel as flat tuples in wire order (arrays flattened); the ``HIL_SENSOR_*``,
``ODOMETRY_*`` and ``HIL_ACTUATOR_CONTROLS_*`` constants name their positions, checked
against the dialect at import.
"""

from __future__ import annotations

import enum
import math
import struct

import numpy as np
from pymavlink.dialects.v20 import common as _dialect

from ..geometry import quat_rotate, quat_rotate_inv
from ..messages import ActuatorCommand, ImuSample, VehicleState
from .base import QUAT_NORM_TOLERANCE, LinkEncodeError, check_floats, check_motors, check_time, check_unit_quat

__all__ = [
    "WireCodec",
    "WireMessage",
    "CODECS",
    "HIL_SENSOR",
    "ODOMETRY",
    "HIL_ACTUATOR_CONTROLS",
    "STX_V1",
    "STX_V2",
    "HEADER_V1_LEN",
    "HEADER_V2_LEN",
    "CRC_LEN",
    "SIGNATURE_LEN",
    "IFLAG_SIGNED",
    "V2_LEN",
    "V2_INCOMPAT_FLAGS",
    "V2_SEQ",
    "V2_SYSID",
    "V2_COMPID",
    "V2_MSGID",
    "HIL_SENSOR_IMU_FIELDS",
    "Reject",
    "time_usec",
    "actuator_flags",
    "hil_sensor_values",
    "imu_from_hil_sensor",
    "odometry_values",
    "state_from_odometry",
    "hil_actuator_controls_values",
    "command_from_hil_actuator_controls",
    "lockstep_flag",
]

# ----------------------------------------------------------------------------- framing
STX_V2 = _dialect.PROTOCOL_MARKER_V2  # 0xFD
STX_V1 = _dialect.PROTOCOL_MARKER_V1  # 0xFE
HEADER_V2_LEN = 10
HEADER_V1_LEN = 6
CRC_LEN = 2
SIGNATURE_LEN = _dialect.MAVLINK_SIGNATURE_BLOCK_LEN  # 13
IFLAG_SIGNED = _dialect.MAVLINK_IFLAG_SIGNED
#: byte offsets in a MAVLink 2 header (the MAVLink 1 header also has its length at 1)
V2_LEN, V2_INCOMPAT_FLAGS, V2_SEQ, V2_SYSID, V2_COMPID, V2_MSGID = 1, 2, 4, 5, 6, 7

_STX_V2 = STX_V2
_HEADER = struct.Struct("<BBBBBBBHB")  # magic, len, incompat, compat, seq, sysid, compid, msgid lo16, hi8
_CRC = struct.Struct("<H")

if _dialect.mcrf4xx is not None:
    _mcrf4xx = _dialect.mcrf4xx

    def _crc16(data: bytes) -> int:
        return _mcrf4xx(data, 0xFFFF)
else:  # pragma: no cover - pymavlink without fastcrc

    def _crc16(data: bytes) -> int:
        return _dialect.x25crc(data).crc


class WireMessage:
    """A frame decoded by a :class:`WireCodec`: header fields and the payload values in
    wire order. ``get_msgId``/``get_type`` as on pymavlink's messages."""

    __slots__ = ("msgid", "seq", "src_system", "src_component", "values", "_name")

    def __init__(self, msgid: int, name: str, seq: int, src_system: int, src_component: int, values: tuple):
        self.msgid = msgid
        self._name = name
        self.seq = seq
        self.src_system = src_system
        self.src_component = src_component
        self.values = values

    def get_msgId(self) -> int:  # noqa: N802 - pymavlink's spelling
        return self.msgid

    def get_type(self) -> str:
        return self._name

    def __repr__(self) -> str:
        return f"WireMessage({self._name}, sys {self.src_system}, comp {self.src_component}, seq {self.seq})"


class WireCodec:
    """Encoder and decoder of one message type, from its pymavlink class."""

    def __init__(self, cls) -> None:
        self.cls = cls
        self.msgid = int(cls.id)
        self.name = cls.msgname
        self.payload = cls.unpacker  # struct.Struct of the whole payload, wire order
        self.size = self.payload.size
        self._crc_extra = bytes((cls.crc_extra,))
        self._zeros = bytes(self.size)
        self._lo, self._hi = self.msgid & 0xFFFF, self.msgid >> 16

    def encode(self, seq: int, sysid: int, compid: int, values) -> bytes:
        """One unsigned MAVLink 2 frame of ``values`` (flat, wire order), trailing zero bytes
        of the payload cut as MAVLink 2 (and pymavlink) do; ``struct.error`` on bad values."""
        p = self.payload.pack(*values)
        n = len(p)
        while n > 1 and p[n - 1] == 0:
            n -= 1
        if n < len(p):
            p = p[:n]
        head = _HEADER.pack(_STX_V2, n, 0, 0, seq, sysid, compid, self._lo, self._hi)
        return head + p + _CRC.pack(_crc16(head[1:] + p + self._crc_extra))

    def decode(self, buf, pos: int, flen: int) -> WireMessage | None:
        """The MAVLink 2 frame of this message at ``buf[pos:pos + flen]`` (length already
        consistent with its header), or None if its CRC is wrong."""
        n = buf[pos + V2_LEN]
        end = pos + HEADER_V2_LEN + n
        body = bytes(buf[pos + 1 : end])  # the CRC covers the header after the magic byte
        if _crc16(body + self._crc_extra) != buf[end] | (buf[end + 1] << 8):
            return None
        p = body[HEADER_V2_LEN - 1 :]
        if n < self.size:
            p += self._zeros[n:]
        elif n > self.size:
            p = p[: self.size]
        return WireMessage(self.msgid, self.name, buf[pos + V2_SEQ], buf[pos + V2_SYSID], buf[pos + V2_COMPID],
                           self.payload.unpack(p))  # fmt: skip


HIL_SENSOR = WireCodec(_dialect.MAVLink_hil_sensor_message)
ODOMETRY = WireCodec(_dialect.MAVLink_odometry_message)
HIL_ACTUATOR_CONTROLS = WireCodec(_dialect.MAVLink_hil_actuator_controls_message)

#: message id -> codec, for the framer's fast path
CODECS: dict[int, WireCodec] = {c.msgid: c for c in (HIL_SENSOR, ODOMETRY, HIL_ACTUATOR_CONTROLS)}


# ------------------------------------------------------------------ field positions
def _require_layout(cls, fields: tuple[tuple[str, int], ...]) -> None:
    """The value tuples are built and read by position: check the dialect's wire order
    and array lengths once, at import, instead of trusting them silently."""
    if tuple(zip(cls.ordered_fieldnames, cls.lengths)) != fields:
        raise RuntimeError(f"pymavlink's {cls.msgname} wire layout changed: {cls.ordered_fieldnames}")


_require_layout(_dialect.MAVLink_hil_sensor_message, (
    ("time_usec", 1), ("xacc", 1), ("yacc", 1), ("zacc", 1), ("xgyro", 1), ("ygyro", 1), ("zgyro", 1),
    ("xmag", 1), ("ymag", 1), ("zmag", 1), ("abs_pressure", 1), ("diff_pressure", 1), ("pressure_alt", 1),
    ("temperature", 1), ("fields_updated", 1), ("id", 1)))  # fmt: skip
_require_layout(_dialect.MAVLink_odometry_message, (
    ("time_usec", 1), ("x", 1), ("y", 1), ("z", 1), ("q", 4), ("vx", 1), ("vy", 1), ("vz", 1),
    ("rollspeed", 1), ("pitchspeed", 1), ("yawspeed", 1), ("pose_covariance", 21), ("velocity_covariance", 21),
    ("frame_id", 1), ("child_frame_id", 1), ("reset_counter", 1), ("estimator_type", 1), ("quality", 1)))  # fmt: skip
_require_layout(_dialect.MAVLink_hil_actuator_controls_message, (
    ("time_usec", 1), ("flags", 1), ("controls", 16), ("mode", 1)))  # fmt: skip

#: HIL_SENSOR values: time_usec, xacc..zacc, xgyro..zgyro, xmag..zmag, abs_pressure,
#: diff_pressure, pressure_alt, temperature, fields_updated, id
HIL_SENSOR_TIME_USEC = 0
HIL_SENSOR_ACC_GYRO = slice(1, 7)  # accelerometer then gyro, the fields we use
HIL_SENSOR_ACC = slice(1, 4)  # m/s^2, body FRD
HIL_SENSOR_GYRO = slice(4, 7)  # rad/s, body FRD
HIL_SENSOR_FIELDS_UPDATED = 14
#: ODOMETRY values: time_usec, x, y, z, q[4], vx, vy, vz, rollspeed..yawspeed,
#: pose_covariance[21], velocity_covariance[21], frame_id, child_frame_id, reset_counter,
#: estimator_type, quality
ODOMETRY_TIME_USEC = 0
ODOMETRY_FLOATS = slice(1, 14)  # position, quaternion, velocity, body rates: the fields we use
ODOMETRY_FRAME_ID = 56
ODOMETRY_CHILD_FRAME_ID = 57
ODOMETRY_RESET_COUNTER = 58
#: HIL_ACTUATOR_CONTROLS values: time_usec, flags, controls[16], mode
HIL_ACTUATOR_CONTROLS_TIME_USEC = 0
HIL_ACTUATOR_CONTROLS_FLAGS = 1
HIL_ACTUATOR_CONTROLS_MOTORS = slice(2, 6)  # controls[0:4]
HIL_ACTUATOR_CONTROLS_MODE = 18

# positions inside ODOMETRY_FLOATS (a tuple of 13)
_ODOM_P = slice(0, 3)
_ODOM_Q = slice(3, 7)
_ODOM_V = slice(7, 10)
_ODOM_OMEGA = slice(10, 13)

# ------------------------------------------------------------------- flags and frames
#: fields_updated bits of the accelerometer and gyro (bits 0..5); mag, baro, temperature
#: are not simulated, sent as zeros with their bits cleared.
HIL_SENSOR_IMU_FIELDS = (
    _dialect.HIL_SENSOR_UPDATED_XACC
    | _dialect.HIL_SENSOR_UPDATED_YACC
    | _dialect.HIL_SENSOR_UPDATED_ZACC
    | _dialect.HIL_SENSOR_UPDATED_XGYRO
    | _dialect.HIL_SENSOR_UPDATED_YGYRO
    | _dialect.HIL_SENSOR_UPDATED_ZGYRO
)
_MODE_HIL_ENABLED = _dialect.MAV_MODE_FLAG_HIL_ENABLED  # 32
_MODE_SAFETY_ARMED = _dialect.MAV_MODE_FLAG_SAFETY_ARMED  # 128
_FLAG_LOCKSTEP = _dialect.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP  # 1
_FRAME_LOCAL_NED = _dialect.MAV_FRAME_LOCAL_NED  # 1
_FRAME_BODY_FRD = _dialect.MAV_FRAME_BODY_FRD  # 12
_ESTIMATOR_MOCAP = _dialect.MAV_ESTIMATOR_TYPE_MOCAP  # 6: external ground truth
_ODOMETRY_QUALITY = 100  # percent

_UINT64_MAX_S = (2**64 - 1) * 1e-6
_S_PER_US = 1e-6
_NAN42 = (math.nan,) * 42  # ODOMETRY's two covariances: unknown
_ZEROS12 = (0.0,) * 12  # HIL_ACTUATOR_CONTROLS' unused controls
_ZEROS7 = (0.0,) * 7  # HIL_SENSOR's mag, pressures and temperature: not simulated


class Reject(enum.Enum):
    """Why a decoded message was not converted (each a ``LinkStats`` counter)."""

    NONFINITE = "dropped_nonfinite"  # NaN/inf in a field we use
    INVALID = "dropped_invalid"  # finite but out of range, unsupported frame, bits not set


NONFINITE, INVALID = Reject.NONFINITE, Reject.INVALID


def time_usec(t_s: float) -> int:
    """``t_s`` (s) as MAVLink's uint64 ``time_usec``; :class:`LinkEncodeError` if too large."""
    if t_s > _UINT64_MAX_S:
        raise LinkEncodeError(f"t_s={t_s!r} does not fit MAVLink's uint64 time_usec")
    return int(round(t_s * 1e6))


def _all_finite(vals) -> bool:
    for v in vals:
        if not math.isfinite(v):
            return False
    return True


# ----------------------------------------------------------------------- HIL_SENSOR
def hil_sensor_values(imu: ImuSample) -> tuple:
    """HIL_SENSOR values of ``imu`` (accelerometer and gyro; mag/baro zero, bits clear);
    :class:`LinkEncodeError` on a bad time or non-finite data."""
    t_us = time_usec(check_time(imu.t_s, "ImuSample"))
    a = check_floats(imu.specific_force_frd, 3, "ImuSample.specific_force_frd")
    w = check_floats(imu.omega_frd, 3, "ImuSample.omega_frd")
    return (t_us, *a, *w, *_ZEROS7, HIL_SENSOR_IMU_FIELDS, 0)


def imu_from_hil_sensor(v: tuple) -> ImuSample | Reject:
    """The :class:`ImuSample` of HIL_SENSOR values ``v``; mag/baro fields are ignored,
    NaN or not. INVALID unless the accelerometer and gyro bits are all set."""
    vals = v[HIL_SENSOR_ACC_GYRO]
    if not _all_finite(vals):
        return NONFINITE
    if v[HIL_SENSOR_FIELDS_UPDATED] & HIL_SENSOR_IMU_FIELDS != HIL_SENSOR_IMU_FIELDS:
        return INVALID
    return ImuSample(
        t_s=v[HIL_SENSOR_TIME_USEC] * _S_PER_US,
        omega_frd=np.array(v[HIL_SENSOR_GYRO]),
        specific_force_frd=np.array(v[HIL_SENSOR_ACC]),
    )


# ------------------------------------------------------------------------- ODOMETRY
def odometry_values(state: VehicleState, reset_counter: int) -> tuple:
    """ODOMETRY values of ``state``: pose in LOCAL_NED, velocity rotated into the child
    frame BODY_FRD, covariances unknown (NaN), estimator MOCAP, quality 100."""
    t_us = time_usec(check_time(state.t_s, "VehicleState"))
    p = check_floats(state.p_ned, 3, "VehicleState.p_ned")
    v = check_floats(state.v_ned, 3, "VehicleState.v_ned")
    q = check_unit_quat(state.q_wxyz, "VehicleState.q_wxyz")
    w = check_floats(state.omega_frd, 3, "VehicleState.omega_frd")
    v_frd = quat_rotate_inv(q, v).tolist()
    return (t_us, *p, *q, *v_frd, *w, *_NAN42, _FRAME_LOCAL_NED, _FRAME_BODY_FRD, reset_counter,
            _ESTIMATOR_MOCAP, _ODOMETRY_QUALITY)  # fmt: skip


def state_from_odometry(v: tuple) -> VehicleState | Reject:
    """The :class:`VehicleState` of ODOMETRY values ``v``: pose frame LOCAL_NED, twist
    in BODY_FRD (rotated back, ``v_ned = R(q) v_frd``) or LOCAL_NED, quaternion
    renormalized; INVALID for other frames or a norm off by more than the tolerance."""
    vals = v[ODOMETRY_FLOATS]
    if not _all_finite(vals):
        return NONFINITE
    qw, qx, qy, qz = vals[_ODOM_Q]
    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    child = v[ODOMETRY_CHILD_FRAME_ID]
    if (
        v[ODOMETRY_FRAME_ID] != _FRAME_LOCAL_NED
        or child not in (_FRAME_BODY_FRD, _FRAME_LOCAL_NED)
        or abs(n - 1.0) > QUAT_NORM_TOLERANCE
    ):
        return INVALID
    q_wxyz = np.array((qw / n, qx / n, qy / n, qz / n))
    vel = vals[_ODOM_V]
    if child == _FRAME_BODY_FRD:
        v_ned = quat_rotate(q_wxyz, vel)
    else:
        v_ned = np.array(vel)
    return VehicleState(
        t_s=v[ODOMETRY_TIME_USEC] * _S_PER_US,
        p_ned=np.array(vals[_ODOM_P]),
        v_ned=v_ned,
        q_wxyz=q_wxyz,
        omega_frd=np.array(vals[_ODOM_OMEGA]),
    )


# ------------------------------------------------------------ HIL_ACTUATOR_CONTROLS
def actuator_flags(lockstep: bool) -> int:
    """HIL_ACTUATOR_CONTROLS ``flags``: the LOCKSTEP bit when the controller runs lockstep."""
    return _FLAG_LOCKSTEP if lockstep else 0


def hil_actuator_controls_values(cmd: ActuatorCommand, flags: int) -> tuple:
    """HIL_ACTUATOR_CONTROLS values of ``cmd``: motors in controls[0:4], mode HIL_ENABLED
    (plus SAFETY_ARMED when armed); :class:`LinkEncodeError` for non-finite motors,
    motors outside [0, 1] or a bad time."""
    motors = check_motors(cmd.motors)
    mode = _MODE_HIL_ENABLED
    if cmd.armed:
        mode |= _MODE_SAFETY_ARMED
    return (time_usec(check_time(cmd.t_s, "ActuatorCommand")), flags, *motors, *_ZEROS12, mode)


def command_from_hil_actuator_controls(v: tuple) -> ActuatorCommand | Reject:
    """The :class:`ActuatorCommand` of HIL_ACTUATOR_CONTROLS values ``v`` (armed from the
    mode's SAFETY_ARMED bit); INVALID for a motor outside [0, 1]."""
    motors = v[HIL_ACTUATOR_CONTROLS_MOTORS]
    if not _all_finite(motors):
        return NONFINITE
    for u in motors:
        if not 0.0 <= u <= 1.0:
            return INVALID
    return ActuatorCommand(
        t_s=v[HIL_ACTUATOR_CONTROLS_TIME_USEC] * _S_PER_US,
        motors=np.array(motors),
        armed=bool(v[HIL_ACTUATOR_CONTROLS_MODE] & _MODE_SAFETY_ARMED),
    )


def lockstep_flag(v: tuple) -> bool:
    """The LOCKSTEP bit of HIL_ACTUATOR_CONTROLS values ``v``."""
    return bool(v[HIL_ACTUATOR_CONTROLS_FLAGS] & _FLAG_LOCKSTEP)
