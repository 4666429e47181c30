"""Binary payloads of the arm link (Zenoh), version 1. Layout documented in ``docs/links.md``.

All little-endian, no padding::

    offset size type     field
    0      2    bytes    magic = b"UA"
    2      1    uint8    version = 1
    3      1    uint8    message type: 1 = ARM_COMMAND, 2 = ARM_STATE
    4      4    uint32   sequence number (per sender, wraps at 2**32)
    8      8    uint64   t_us: sample time in integer microseconds
    16     ...  float32  ARM_COMMAND: q_sp[3] rad, qdot_sp[3] rad/s           (40 bytes total)
                         ARM_STATE:   q[3] rad, qdot[3] rad/s, f_tip_frd[3] N  (52 bytes total)
                         ARM_STATE with torques: then tau_ft_frd[3] N m       (64 bytes total)

An ARM_STATE whose ``tau_ft_frd`` is ``None`` (a force-only wrist sensor) is encoded in 52
bytes as before; with torque channels in 64. The decoder reads both sizes (52: ``None``), so
a sender without torques talks to this decoder unchanged.

Values travel as float32: a decoded value differs from the encoded one by at most
``|x| * 2**-24`` (round to nearest), and times are exact to the microsecond.

Decoding raises :class:`ArmCodecError` with a :class:`ArmCodecErrorReason` for wrong
magic, version, type or size and for non-finite values; links count those by reason.
Encoding raises it for non-finite or ill-shaped input and out-of-range times.
"""

from __future__ import annotations

import enum
import math
import struct

import numpy as np

from ..messages import ArmCommand, ArmState

__all__ = [
    "MAGIC",
    "VERSION",
    "MsgType",
    "HEADER",
    "COMMAND_SIZE",
    "STATE_SIZE",
    "STATE_FT_SIZE",
    "ArmCodecErrorReason",
    "ArmCodecError",
    "encode_arm_command",
    "encode_arm_state",
    "decode_arm_command",
    "decode_arm_state",
]

MAGIC = b"UA"
VERSION = 1


class MsgType(enum.IntEnum):
    ARM_COMMAND = 1
    ARM_STATE = 2


HEADER = struct.Struct("<2sBBIQ")  # magic, version, type, seq, t_us: 16 bytes
_CMD_BODY = struct.Struct("<6f")
_STATE_BODY = struct.Struct("<9f")
COMMAND_SIZE = HEADER.size + _CMD_BODY.size  # 40
STATE_SIZE = HEADER.size + _STATE_BODY.size  # 52
_CMD = struct.Struct("<2sBBIQ6f")
_STATE = struct.Struct("<2sBBIQ9f")
_STATE_FT = struct.Struct("<2sBBIQ12f")
STATE_FT_SIZE = _STATE_FT.size  # 64: ARM_STATE with the wrist torque channels
_SEQ_MOD = 1 << 32
_T_US_MAX = (1 << 64) - 1


class ArmCodecErrorReason(enum.Enum):
    BAD_MAGIC = "bad magic"
    BAD_VERSION = "unsupported version"
    BAD_TYPE = "wrong message type"
    BAD_SIZE = "wrong payload size"
    NONFINITE = "non-finite value"
    BAD_VALUE = "invalid value"


class ArmCodecError(ValueError):
    """A payload could not be decoded (or a message encoded); ``reason`` says why."""

    def __init__(self, reason: ArmCodecErrorReason, detail: str) -> None:
        super().__init__(f"{reason.value}: {detail}")
        self.reason = reason


def _vec3(a, what: str) -> tuple[float, float, float]:
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        raise ArmCodecError(ArmCodecErrorReason.BAD_VALUE, f"{what} is not numeric") from None
    if arr.shape != (3,):
        raise ArmCodecError(ArmCodecErrorReason.BAD_VALUE, f"{what} must have shape (3,), got {arr.shape}")
    vals = tuple(arr.tolist())
    for v in vals:
        # float32 overflows to inf above ~3.4e38: reject before packing.
        if not math.isfinite(v) or abs(v) > 3.4e38:
            raise ArmCodecError(ArmCodecErrorReason.NONFINITE, f"{what}={vals}")
    return vals


def _t_us(t_s) -> int:
    try:
        t = float(t_s)
    except (TypeError, ValueError):
        t = math.nan
    if not math.isfinite(t) or t < 0.0 or round(t * 1e6) > _T_US_MAX:
        raise ArmCodecError(ArmCodecErrorReason.BAD_VALUE, f"t_s={t_s!r} must be finite, >= 0 and fit uint64 us")
    return int(round(t * 1e6))


def encode_arm_command(cmd: ArmCommand, seq: int) -> bytes:
    """Payload of ``cmd`` with sequence number ``seq`` (taken modulo 2**32)."""
    return _CMD.pack(
        MAGIC, VERSION, MsgType.ARM_COMMAND, seq % _SEQ_MOD, _t_us(cmd.t_s),
        *_vec3(cmd.q_sp, "q_sp"), *_vec3(cmd.qdot_sp, "qdot_sp"),
    )  # fmt: skip


def encode_arm_state(state: ArmState, seq: int) -> bytes:
    """Payload of ``state`` with sequence number ``seq`` (taken modulo 2**32); 64 bytes with
    ``state.tau_ft_frd``, 52 without."""
    if state.tau_ft_frd is not None:
        return _STATE_FT.pack(
            MAGIC, VERSION, MsgType.ARM_STATE, seq % _SEQ_MOD, _t_us(state.t_s),
            *_vec3(state.q, "q"), *_vec3(state.qdot, "qdot"), *_vec3(state.f_tip_frd, "f_tip_frd"),
            *_vec3(state.tau_ft_frd, "tau_ft_frd"),
        )  # fmt: skip
    return _STATE.pack(
        MAGIC, VERSION, MsgType.ARM_STATE, seq % _SEQ_MOD, _t_us(state.t_s),
        *_vec3(state.q, "q"), *_vec3(state.qdot, "qdot"), *_vec3(state.f_tip_frd, "f_tip_frd"),
    )  # fmt: skip


def _check_header(buf: bytes, want: MsgType, size: int | tuple) -> None:
    n = len(buf)
    if n < 2 or buf[:2] != MAGIC:
        raise ArmCodecError(ArmCodecErrorReason.BAD_MAGIC, f"first bytes {bytes(buf[:2])!r}, want {MAGIC!r}")
    if n < 4:
        raise ArmCodecError(ArmCodecErrorReason.BAD_SIZE, f"{n} bytes, header needs {HEADER.size}")
    if buf[2] != VERSION:
        raise ArmCodecError(ArmCodecErrorReason.BAD_VERSION, f"version {buf[2]}, this decoder reads {VERSION}")
    if buf[3] != want:
        raise ArmCodecError(ArmCodecErrorReason.BAD_TYPE, f"type {buf[3]}, want {int(want)} ({want.name})")
    sizes = (size,) if isinstance(size, int) else size
    if n not in sizes:
        want_n = " or ".join(str(s) for s in sizes)
        raise ArmCodecError(ArmCodecErrorReason.BAD_SIZE, f"{n} bytes, {want.name} v{VERSION} is {want_n}")


def _finite(vals, what: str) -> None:
    for v in vals:
        if not math.isfinite(v):
            raise ArmCodecError(ArmCodecErrorReason.NONFINITE, f"{what}={vals}")


def decode_arm_command(buf: bytes) -> tuple[int, ArmCommand]:
    """``(seq, ArmCommand)`` from a payload; :class:`ArmCodecError` if it is not a valid one."""
    buf = bytes(buf)
    _check_header(buf, MsgType.ARM_COMMAND, COMMAND_SIZE)
    _, _, _, seq, t_us, *v = _CMD.unpack(buf)
    _finite(v, "ARM_COMMAND values")
    return seq, ArmCommand(t_s=t_us * 1e-6, q_sp=np.array(v[0:3]), qdot_sp=np.array(v[3:6]))


def decode_arm_state(buf: bytes) -> tuple[int, ArmState]:
    """``(seq, ArmState)`` from a payload; :class:`ArmCodecError` if it is not a valid one."""
    buf = bytes(buf)
    _check_header(buf, MsgType.ARM_STATE, (STATE_SIZE, STATE_FT_SIZE))
    _, _, _, seq, t_us, *v = (_STATE if len(buf) == STATE_SIZE else _STATE_FT).unpack(buf)
    _finite(v, "ARM_STATE values")
    return seq, ArmState(
        t_s=t_us * 1e-6,
        q=np.array(v[0:3]),
        qdot=np.array(v[3:6]),
        f_tip_frd=np.array(v[6:9]),
        tau_ft_frd=np.array(v[9:12]) if len(v) == 12 else None,
    )
