"""Precompiled MAVLink 2 codecs for the messages of a lockstep tick.

A lockstep tick carries ``HIL_SENSOR`` (and every other tick ``ODOMETRY``) one way and
``HIL_ACTUATOR_CONTROLS`` the other. pymavlink's generic path builds a message object, a
header object and a CRC object per frame and, on decode, re-sorts the fields through
Python loops: 25-90 us per frame on this machine, a large share of a tick. These codecs
do the same work with one ``struct`` call per payload and one CRC call per frame.

Nothing here is hand-written wire knowledge: the payload layout (``struct`` format in
wire order), the message id and the CRC extra byte come from pymavlink's generated
``common`` dialect classes, and the CRC is the dialect's own (``fastcrc`` when pymavlink
has it). The acceptance rules are pymavlink's ``MAVLink.decode``: a payload shorter than
the message is zero-padded (MAVLink 2 truncation), a longer one is cut, a signature
block is not checked (the vehicle link does not sign). ``tests/test_hal_mavlink.py``
checks both directions byte for byte against pymavlink.

Values travel as flat tuples in wire order (arrays flattened).
"""

from __future__ import annotations

import struct

from pymavlink.dialects.v20 import common as _dialect

__all__ = ["WireCodec", "WireMessage", "CODECS", "HIL_SENSOR", "ODOMETRY", "HIL_ACTUATOR_CONTROLS"]

_STX_V2 = _dialect.PROTOCOL_MARKER_V2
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
        n = buf[pos + 1]
        end = pos + 10 + n
        body = bytes(buf[pos + 1 : end])
        if _crc16(body + self._crc_extra) != buf[end] | (buf[end + 1] << 8):
            return None
        p = body[9:]
        if n < self.size:
            p += self._zeros[n:]
        elif n > self.size:
            p = p[: self.size]
        return WireMessage(self.msgid, self.name, buf[pos + 4], buf[pos + 5], buf[pos + 6], self.payload.unpack(p))


HIL_SENSOR = WireCodec(_dialect.MAVLink_hil_sensor_message)
ODOMETRY = WireCodec(_dialect.MAVLink_odometry_message)
HIL_ACTUATOR_CONTROLS = WireCodec(_dialect.MAVLink_hil_actuator_controls_message)

#: message id -> codec, for the framer's fast path
CODECS: dict[int, WireCodec] = {c.msgid: c for c in (HIL_SENSOR, ODOMETRY, HIL_ACTUATOR_CONTROLS)}
