"""The MAVLink framer (uam_fc.hal.mavlink_framer) on its own: bytes in, frames out, with
what it discards counted. No sockets."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink2

from uam_fc.hal import mavlink_codec as codec
from uam_fc.hal.base import LinkCounters
from uam_fc.hal.mavlink_framer import MavlinkFramer


def _imu(seq: int, t_us: int = 10) -> bytes:
    return codec.HIL_SENSOR.encode(seq, 1, 200, (t_us, *([1.0] * 13), codec.HIL_SENSOR_IMU_FIELDS, 0))


def _framer() -> tuple[MavlinkFramer, LinkCounters]:
    c = LinkCounters()
    return MavlinkFramer(c), c


def test_clean_stream_gives_every_frame_and_discards_nothing():
    fr, c = _framer()
    frames = [_imu(k, 10 + k) for k in range(5)]
    out = fr.feed(b"".join(frames))
    assert [f for _, f in out] == frames
    assert [m.values[codec.HIL_SENSOR_TIME_USEC] for m, _ in out] == [10, 11, 12, 13, 14]
    assert c.dropped_malformed == 0 and c.bytes_discarded == 0


def test_frame_split_across_reads():
    """Byte by byte, then cut inside the header and inside the payload: each frame comes
    out exactly once, when its last byte arrives."""
    frame = _imu(3)
    fr, c = _framer()
    got = []
    for i, b in enumerate(frame):
        out = fr.feed(bytes((b,)))
        assert out == [] or i == len(frame) - 1
        got += out
    assert [f for _, f in got] == [frame]
    for cut in (4, codec.HEADER_V2_LEN + 7):
        out = fr.feed(frame[:cut])
        assert out == []
        out = fr.feed(frame[cut:] + frame)
        assert [f for _, f in out] == [frame, frame]
    assert c.dropped_malformed == 0 and c.bytes_discarded == 0


def test_garbage_before_a_frame_counted_once_per_run():
    fr, c = _framer()
    junk = bytes(range(1, 40))  # no 0xFD / 0xFE in it
    out = fr.feed(junk + _imu(0))
    assert len(out) == 1
    assert c.dropped_malformed == 1 and c.bytes_discarded == len(junk)
    out = fr.feed(b"\x00" * 7 + _imu(1) + b"\x01\x02" + _imu(2))
    assert len(out) == 2
    assert c.dropped_malformed == 3 and c.bytes_discarded == len(junk) + 9


def test_bad_crc_counted_and_skipped():
    fr, c = _framer()
    bad = bytearray(_imu(0))
    bad[-1] ^= 0xFF  # CRC high byte
    good = _imu(1)
    out = fr.feed(bytes(bad) + good)
    assert [f for _, f in out] == [good]
    assert c.dropped_malformed == 1 and c.bytes_discarded == len(bad)


def test_bad_crc_outside_the_fast_path_skipped_too():
    """A message pymavlink decodes (HEARTBEAT) with a broken CRC is discarded the same way."""
    fr, c = _framer()
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=200)
    hb = bytearray(mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(mav))
    hb[codec.HEADER_V2_LEN] ^= 0x01  # a payload byte
    out = fr.feed(bytes(hb) + _imu(0))
    assert len(out) == 1 and out[0][0].get_type() == "HIL_SENSOR"
    assert c.dropped_malformed == 1 and c.bytes_discarded == len(hb)


def test_stray_start_byte_cannot_hold_back_a_complete_frame():
    """A 0xFD declaring a 255-byte payload, then a whole frame: the framer looks ahead and
    delivers the frame now instead of waiting for 255 more bytes."""
    fr, c = _framer()
    stray = bytes((codec.STX_V2, 255, 0, 0, 0, 1, 1, 0, 0, 0))
    good = _imu(0)
    out = fr.feed(stray + good)
    assert [f for _, f in out] == [good]
    assert c.dropped_malformed == 1 and c.bytes_discarded == len(stray)


def test_unknown_incompat_flags_are_not_a_frame():
    fr, c = _framer()
    frame = bytearray(_imu(0))
    frame[codec.V2_INCOMPAT_FLAGS] = 0x80
    out = fr.feed(bytes(frame) + _imu(1))
    assert len(out) == 1 and out[0][0].seq == 1
    assert c.dropped_malformed == 1 and c.bytes_discarded == len(frame)


def test_mavlink1_and_foreign_frames_are_returned_for_the_link_to_judge():
    fr, c = _framer()
    v1 = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    v1.WIRE_PROTOCOL_VERSION = "1.0"
    hb1 = bytes(mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(v1, force_mavlink1=True))
    foreign = codec.HIL_SENSOR.encode(0, 42, 200, (1, *([0.0] * 13), 0, 0))
    out = fr.feed(hb1 + foreign)
    assert [f for _, f in out] == [hb1, foreign]
    assert out[0][1][0] == codec.STX_V1 and out[1][1][codec.V2_SYSID] == 42
    assert c.dropped_malformed == 0


def test_reset_forgets_a_partial_frame():
    fr, c = _framer()
    frame = _imu(0)
    assert fr.feed(frame[:12]) == []
    fr.reset()
    out = fr.feed(frame)
    assert [f for _, f in out] == [frame]
    assert c.dropped_malformed == 0
