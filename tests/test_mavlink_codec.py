"""The lockstep messages' precompiled codecs (uam_fc.hal.mavlink_codec) against pymavlink:
the same bytes out, the same values in, the same frames refused."""

from __future__ import annotations

import math
import random
import struct

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from uam_fc.hal import mavlink_codec as codec
from uam_fc.hal.base import LinkCounters
from uam_fc.hal.mavlink_framer import MavlinkFramer

CODECS = [codec.HIL_SENSOR, codec.ODOMETRY, codec.HIL_ACTUATOR_CONTROLS]


def _random_values(c: codec.WireCodec, rng: random.Random, zero_tail: bool) -> tuple:
    """Flat wire-order values: floats with NaN now and then, integers in range."""
    out = []
    fmt = c.payload.format.lstrip("<")
    i = 0
    while i < len(fmt):
        j = i
        while fmt[j].isdigit():
            j += 1
        count = int(fmt[i:j]) if j > i else 1
        ch = fmt[j]
        for _ in range(count):
            if ch == "f":
                out.append(math.nan if rng.random() < 0.05 else rng.uniform(-1e3, 1e3))
            else:
                bits = struct.calcsize(ch) * 8
                lo, hi = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if ch.islower() else (0, (1 << bits) - 1)
                out.append(rng.randint(lo, hi))
        i = j + 1
    if zero_tail:  # MAVLink 2 truncates trailing zero bytes: exercise it
        k = rng.randint(1, len(out) - 1)
        out[k:] = [0.0 if isinstance(v, float) else 0 for v in out[k:]]
    return tuple(out)


def _pymavlink_msg(c: codec.WireCodec, values: tuple):
    """The pymavlink message object of flat wire-order ``values``."""
    cls = c.cls
    kw, i = {}, 0
    for name, n in zip(cls.ordered_fieldnames, cls.lengths):
        kw[name] = list(values[i : i + n]) if n > 1 else values[i]
        i += n
    return cls(**kw)


def _flat(msg) -> tuple:
    out = []
    for name in msg.ordered_fieldnames:
        v = getattr(msg, name)
        out.extend(v if isinstance(v, list) else [v])
    return tuple(out)


def _same(a: tuple, b: tuple) -> bool:
    return len(a) == len(b) and all((x == y) or (isinstance(x, float) and math.isnan(x) and math.isnan(y)) for x, y in zip(a, b))


@pytest.mark.parametrize("c", CODECS, ids=lambda c: c.name)
def test_encode_is_byte_identical_to_pymavlink(c):
    rng = random.Random(c.msgid)
    mav = mavlink2.MAVLink(None, srcSystem=7, srcComponent=42)
    for k in range(300):
        values = _random_values(c, rng, zero_tail=k % 3 == 0)
        mav.seq = k % 256
        expected = _pymavlink_msg(c, values).pack(mav)
        assert c.encode(k % 256, 7, 42, values) == expected, (k, values)


def test_all_zero_payload_keeps_one_byte():
    c = codec.HIL_ACTUATOR_CONTROLS
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    zeros = (0, 0) + (0.0,) * 16 + (0,)
    frame = c.encode(0, 1, 1, zeros)
    assert frame == _pymavlink_msg(c, zeros).pack(mav)
    assert frame[1] == 1  # payload length


@pytest.mark.parametrize("c", CODECS, ids=lambda c: c.name)
def test_decode_matches_pymavlink(c):
    rng = random.Random(1000 + c.msgid)
    mav = mavlink2.MAVLink(None, srcSystem=3, srcComponent=9)
    ref = mavlink2.MAVLink(None)
    for k in range(300):
        values = _random_values(c, rng, zero_tail=k % 2 == 0)
        mav.seq = k % 256
        frame = bytearray(_pymavlink_msg(c, values).pack(mav))
        got = c.decode(frame, 0, len(frame))
        want = ref.decode(bytearray(frame))
        assert got is not None and (got.msgid, got.seq, got.src_system, got.src_component) == (c.msgid, k % 256, 3, 9)
        assert _same(got.values, _flat(want))


def _reframe(payload: bytes, c: codec.WireCodec, *, signed: bool = False) -> bytes:
    """A frame of ``payload`` as is (no truncation), optionally with a signature block."""
    head = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0x01 if signed else 0, 0, 5, 1, 1, c.msgid & 0xFFFF, c.msgid >> 16)
    crc = mavlink2.x25crc(head[1:] + payload + bytes((c.cls.crc_extra,))).crc
    return head + payload + struct.pack("<H", crc) + (bytes(range(13)) if signed else b"")


def test_long_payload_cut_and_signature_ignored_like_pymavlink():
    c = codec.HIL_SENSOR
    values = (123, *([0.5] * 13), 0x3F, 2)
    full = c.payload.pack(*values)
    for frame in (_reframe(full + b"\x07\x07", c), _reframe(full, c, signed=True)):
        buf = bytearray(frame)
        want = mavlink2.MAVLink(None).decode(bytearray(frame))
        got = c.decode(buf, 0, len(buf))
        assert got is not None and _same(got.values, _flat(want))


def test_any_flipped_bit_refused():
    """A flipped bit anywhere after the length byte breaks the CRC (the length byte makes
    another frame, which the framer never offers this way)."""
    c = codec.ODOMETRY
    frame = bytearray(c.encode(9, 1, 200, _random_values(c, random.Random(5), zero_tail=False)))
    for i in range(2, len(frame)):
        bad = bytearray(frame)
        bad[i] ^= 0x10
        assert c.decode(bad, 0, len(bad)) is None, i


def test_framer_uses_fast_path_and_splits_garbage():
    """Frames of the three messages come out as WireMessage, others as pymavlink objects,
    and garbage between them is counted."""
    c = LinkCounters()
    fr = MavlinkFramer(c)
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=200)
    imu = codec.HIL_SENSOR.encode(0, 1, 200, (10, *([1.0] * 13), 0x3F, 0))
    hb = mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(mav)
    out = fr.feed(b"\x01\x02" + imu + b"\x03" + hb + imu)
    kinds = [type(m).__name__ for m, _ in out]
    assert kinds == ["WireMessage", "MAVLink_heartbeat_message", "WireMessage"]
    assert c.dropped_malformed == 2 and c.bytes_discarded == 3
