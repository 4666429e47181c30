"""MAVLink parameter values and names as they travel (PX4 conventions).

A ``FLOAT`` goes as the float32 ``param_value``; an ``INT32``'s four bytes are reinterpreted
as that float32 (``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE``, as PX4 does). Names travel
in a 16-byte field, NUL-padded only if shorter. Kept apart from the table and the store so
that the services that only encode and decode (:mod:`uam_fc.gcs.param_service`) need nothing
else.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

__all__ = [
    "MAV_PARAM_TYPE",
    "PARAM_ID_LEN",
    "FLT_MAX",
    "INT32_MIN",
    "INT32_MAX",
    "encode_value",
    "decode_value",
    "wire_name",
    "wire_name_bytes",
    "parse_wire_name",
    "integral",
]

#: MAVLink ``param_type`` of each parameter type.
MAV_PARAM_TYPE: Mapping[str, int] = {
    "FLOAT": mavlink.MAV_PARAM_TYPE_REAL32,
    "INT32": mavlink.MAV_PARAM_TYPE_INT32,
}
#: Length of ``param_id`` on the wire (bytes).
PARAM_ID_LEN = 16

FLT_MAX = float(np.finfo(np.float32).max)
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


def encode_value(ptype: str, value) -> float:
    """``param_value`` (float32 on the wire) for a value of type ``ptype``.

    ``FLOAT``: the value as is (``ValueError`` beyond the float32 range). ``INT32``: PX4's
    bytewise encoding, the int32's little-endian bytes read as a float32. Raises
    ``ValueError`` for a non-integral or out-of-range ``INT32`` and for the few int32
    values whose bytes form a signalling NaN (a Python float cannot carry those bits:
    -8388607..-4194305 and 2139095041..2143289343; no parameter comes near them).
    """
    if ptype == "FLOAT":
        v = float(value)
        if math.isfinite(v) and abs(v) > FLT_MAX:
            raise ValueError(f"FLOAT value {v!r} exceeds the float32 range")
        return v
    if ptype == "INT32":
        i = integral(value)
        if i is None or not INT32_MIN <= i <= INT32_MAX:
            raise ValueError(f"INT32 value must be an integer in [{INT32_MIN}, {INT32_MAX}], got {value!r}")
        raw = struct.pack("<i", i)
        f = struct.unpack("<f", raw)[0]
        if struct.pack("<f", f) != raw:
            raise ValueError(f"INT32 value {i} is a signalling-NaN bit pattern a float cannot carry")
        return f
    raise ValueError(f"ptype must be FLOAT or INT32, got {ptype!r}")


def decode_value(ptype: str, param_value: float) -> float | int:
    """The value a received ``param_value`` stands for (inverse of :func:`encode_value`)."""
    if ptype == "FLOAT":
        return float(param_value)
    if ptype == "INT32":
        try:
            return struct.unpack("<i", struct.pack("<f", param_value))[0]
        except (struct.error, OverflowError, TypeError) as e:
            raise ValueError(f"param_value {param_value!r} is not a float32: {e}") from None
    raise ValueError(f"ptype must be FLOAT or INT32, got {ptype!r}")


def wire_name(name: str) -> str:
    """``param_id`` as sent: the name NUL-padded to 16 characters (no terminator if it has
    16). Raises ``ValueError`` for a name longer than 16 or not printable ASCII."""
    _check_wire_text(name)
    return name + "\0" * (PARAM_ID_LEN - len(name))


def wire_name_bytes(name: str) -> bytes:
    """:func:`wire_name` as bytes, the type pymavlink's message constructors take."""
    return wire_name(name).encode("ascii")


def parse_wire_name(raw: str | bytes) -> str:
    """The parameter name in a received ``param_id`` (bytes or pymavlink's decoded str):
    everything up to the first NUL (C semantics, as PX4). Raises ``ValueError`` if it is
    empty, longer than 16, not ASCII or holds a non-printable character."""
    if isinstance(raw, (bytes, bytearray, memoryview)):
        b = bytes(raw).split(b"\0", 1)[0]
        try:
            text = b.decode("ascii")
        except UnicodeDecodeError:
            raise ValueError(f"param_id must be ASCII, got {b!r}") from None
    elif isinstance(raw, str):
        text = raw.split("\0", 1)[0]
    else:
        raise ValueError(f"param_id must be str or bytes, got {type(raw).__name__}")
    _check_wire_text(text)
    return text


def _check_wire_text(text: str) -> None:
    if not isinstance(text, str):
        raise ValueError(f"parameter name must be a str, got {type(text).__name__}")
    if not text:
        raise ValueError("parameter name is empty")
    if len(text) > PARAM_ID_LEN:
        raise ValueError(f"parameter name must have <= {PARAM_ID_LEN} characters, got {len(text)}: {text!r}")
    bad = [c for c in text if not " " <= c <= "~"]
    if bad:
        raise ValueError(f"parameter name must be printable ASCII, got {text!r}")


def integral(value) -> int | None:
    """``value`` as an int if it is an integral number (a bool counts as 0/1), else None."""
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    try:
        f = float(value)
    except (TypeError, ValueError):
        return None
    if not math.isfinite(f) or f != math.floor(f):
        return None
    return int(f)
