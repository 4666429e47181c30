"""MAVLink frames out of a byte stream: pure, no I/O (``docs/links.md``, Framing).

Framing is ours, not pymavlink's ``parse_char``: pymavlink discards a whole declared
frame length after a bad CRC, so a stray ``0xFD`` in garbage can swallow the valid frames
that follow (and in lockstep stall until more bytes arrive). :class:`MavlinkFramer`
tries every start byte, CRC-checks each candidate and, when a candidate is incomplete,
looks ahead for a complete valid frame after it. Frames of messages outside the
``common`` dialect cannot be CRC-checked and are discarded as noise. The three messages
of a lockstep tick are decoded by :mod:`uam_fc.hal.mavlink_codec` (one ``struct`` call a
frame); every other frame goes through pymavlink's ``decode``.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink2

from . import mavlink_codec as _codec
from .base import LinkCounters

__all__ = ["MavlinkFramer"]

_STX_V2 = _codec.STX_V2
_STX_V1 = _codec.STX_V1
_HEADER_V2 = _codec.HEADER_V2_LEN
_HEADER_V1 = _codec.HEADER_V1_LEN
_CRC_LEN = _codec.CRC_LEN
_SIGNATURE_LEN = _codec.SIGNATURE_LEN
_IFLAG_SIGNED = _codec.IFLAG_SIGNED
_LEN = _codec.V2_LEN  # the length byte is at the same offset in MAVLink 1
_INCOMPAT = _codec.V2_INCOMPAT_FLAGS
_MSGID = _codec.V2_MSGID
_FAST_CODECS = _codec.CODECS


class MavlinkFramer:
    """Splits a byte stream into CRC-checked MAVLink frames, counting what it discards
    (``dropped_malformed`` once per run of discarded bytes, ``bytes_discarded``) in the
    ``counters`` it is given."""

    def __init__(self, counters: LinkCounters) -> None:
        self._buf = bytearray()
        self._decoder = mavlink2.MAVLink(None)
        self._c = counters
        self._in_garbage = False

    def reset(self) -> None:
        """Forget buffered bytes (a new connection)."""
        self._buf = bytearray()
        self._in_garbage = False

    def _discard(self, n: int) -> None:
        self._c.bytes_discarded += n
        if not self._in_garbage:
            self._c.dropped_malformed += 1
            self._in_garbage = True

    @staticmethod
    def _frame_len(buf: bytearray, pos: int, n: int) -> int | None:
        """Declared length of the frame starting at ``pos``; None if its header is not in
        yet; 0 if the header is impossible (unknown incompatibility flags)."""
        if buf[pos] == _STX_V2:
            if n - pos < _HEADER_V2:
                return None
            incompat = buf[pos + _INCOMPAT]
            if incompat & ~_IFLAG_SIGNED:
                return 0
            sig = _SIGNATURE_LEN if incompat & _IFLAG_SIGNED else 0
            return _HEADER_V2 + buf[pos + _LEN] + _CRC_LEN + sig
        if n - pos < _HEADER_V1:
            return None
        return _HEADER_V1 + buf[pos + _LEN] + _CRC_LEN

    def _decode(self, buf: bytearray, pos: int, flen: int):
        if buf[pos] == _STX_V2:
            m = pos + _MSGID
            codec = _FAST_CODECS.get(buf[m] | (buf[m + 1] << 8) | (buf[m + 2] << 16))
            if codec is not None:
                return codec.decode(buf, pos, flen)
        try:
            msg = self._decoder.decode(bytearray(buf[pos : pos + flen]))
        except Exception:  # MAVError (CRC, length) or anything pymavlink raises on junk
            return None
        if isinstance(msg, (mavlink2.MAVLink_unknown, mavlink2.MAVLink_bad_data)):
            return None
        return msg

    def _next_stx(self, buf: bytearray, start: int, n: int) -> int:
        a = buf.find(_STX_V2, start)
        b = buf.find(_STX_V1, start)
        if a < 0:
            return b if b >= 0 else n
        return a if b < 0 else min(a, b)

    def _lookahead(self, buf: bytearray, start: int, n: int) -> int | None:
        """Start of the first complete, valid frame at or after ``start``, if any."""
        j = self._next_stx(buf, start, n)
        while j < n:
            flen = self._frame_len(buf, j, n)
            if flen is None:
                return None
            if flen and j + flen <= n and self._decode(buf, j, flen) is not None:
                return j
            j = self._next_stx(buf, j + 1, n)
        return None

    def feed(self, data: bytes) -> list[tuple[object, bytes]]:
        """Add received bytes; return the (message, raw frame) pairs completed by them.

        A message is a :class:`~uam_fc.hal.mavlink_codec.WireMessage` for the three
        lockstep messages and a pymavlink message object for any other. MAVLink 1 frames
        and frames of any system are returned too: the link decides what to accept."""
        buf = self._buf
        buf += data
        n = len(buf)
        pos = 0
        out = []
        while pos < n:
            b = buf[pos]
            if b != _STX_V2 and b != _STX_V1:
                j = self._next_stx(buf, pos, n)
                self._discard(j - pos)
                pos = j
                continue
            flen = self._frame_len(buf, pos, n)
            if flen is None:
                break
            if flen == 0:
                self._discard(1)
                pos += 1
                continue
            if pos + flen > n:
                j = self._lookahead(buf, pos + 1, n)
                if j is None:
                    break  # wait for the rest of this frame
                self._discard(j - pos)
                pos = j
                continue
            msg = self._decode(buf, pos, flen)
            if msg is None:
                self._discard(1)  # not a frame here: resynchronise on the next byte
                pos += 1
                continue
            out.append((msg, bytes(buf[pos : pos + flen])))
            self._in_garbage = False
            pos += flen
        del buf[:pos]
        return out
