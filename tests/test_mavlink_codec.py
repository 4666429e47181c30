"""The lockstep messages' precompiled codecs (uam_fc.hal.mavlink_codec) against pymavlink:
the same bytes out, the same values in, the same frames refused."""

from __future__ import annotations

import math
import random
import struct

import numpy as np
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
    return len(a) == len(b) and all(
        (x == y) or (isinstance(x, float) and math.isnan(x) and math.isnan(y)) for x, y in zip(a, b)
    )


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
    head = struct.pack(
        "<BBBBBBBHB", 0xFD, len(payload), 0x01 if signed else 0, 0, 5, 1, 1, c.msgid & 0xFFFF, c.msgid >> 16
    )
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


# ----------------------------------------------------------- field conversions


def _flat_index(cls, name: str) -> int:
    """Position of field ``name`` in the flat wire-order values, from the dialect."""
    i = 0
    for n, length in zip(cls.ordered_fieldnames, cls.lengths):
        if n == name:
            return i
        i += length
    raise KeyError(name)


def test_named_positions_are_the_dialects():
    hs, od, ac = codec.HIL_SENSOR.cls, codec.ODOMETRY.cls, codec.HIL_ACTUATOR_CONTROLS.cls
    assert codec.HIL_SENSOR_TIME_USEC == _flat_index(hs, "time_usec")
    assert codec.HIL_SENSOR_ACC == slice(_flat_index(hs, "xacc"), _flat_index(hs, "zacc") + 1)
    assert codec.HIL_SENSOR_GYRO == slice(_flat_index(hs, "xgyro"), _flat_index(hs, "zgyro") + 1)
    assert codec.HIL_SENSOR_FIELDS_UPDATED == _flat_index(hs, "fields_updated")
    assert codec.ODOMETRY_FLOATS == slice(_flat_index(od, "x"), _flat_index(od, "yawspeed") + 1)
    assert codec.ODOMETRY_FRAME_ID == _flat_index(od, "frame_id")
    assert codec.ODOMETRY_CHILD_FRAME_ID == _flat_index(od, "child_frame_id")
    assert codec.ODOMETRY_RESET_COUNTER == _flat_index(od, "reset_counter")
    assert codec.HIL_ACTUATOR_CONTROLS_FLAGS == _flat_index(ac, "flags")
    assert codec.HIL_ACTUATOR_CONTROLS_MOTORS.start == _flat_index(ac, "controls")
    assert codec.HIL_ACTUATOR_CONTROLS_MODE == _flat_index(ac, "mode")


def test_messages_round_trip_through_values():
    from uam_fc.geometry import quat_from_euler
    from uam_fc.messages import ActuatorCommand, ImuSample, VehicleState

    imu = ImuSample(t_s=1.5, omega_frd=np.array([0.1, -0.2, 0.3]), specific_force_frd=np.array([0.5, 0.0, -9.8]))
    got = codec.imu_from_hil_sensor(codec.hil_sensor_values(imu))
    assert got.t_s == imu.t_s and np.array_equal(got.omega_frd, imu.omega_frd)
    assert np.array_equal(got.specific_force_frd, imu.specific_force_frd)

    st = VehicleState(t_s=2.0, p_ned=np.array([1.0, 2.0, -3.0]), v_ned=np.array([0.5, -0.25, 0.125]),
                      q_wxyz=quat_from_euler(0.1, -0.2, 1.0), omega_frd=np.array([0.0, 0.1, 0.2]))  # fmt: skip
    v = codec.odometry_values(st, 7)
    assert v[codec.ODOMETRY_RESET_COUNTER] == 7
    got = codec.state_from_odometry(v)
    assert got.t_s == st.t_s and np.allclose(got.v_ned, st.v_ned, atol=1e-12)  # through body FRD and back
    assert np.allclose(got.q_wxyz, st.q_wxyz, atol=1e-15) and np.array_equal(got.p_ned, st.p_ned)

    for armed, lockstep in ((True, True), (False, False)):
        cmd = ActuatorCommand(t_s=3.0, motors=np.array([0.0, 0.25, 0.5, 1.0]), armed=armed)
        v = codec.hil_actuator_controls_values(cmd, codec.actuator_flags(lockstep))
        got = codec.command_from_hil_actuator_controls(v)
        assert got.t_s == 3.0 and got.armed is armed and np.array_equal(got.motors, cmd.motors)
        assert codec.lockstep_flag(v) is lockstep


def test_conversions_name_why_they_refuse():
    imu = [0, *([0.0] * 13), codec.HIL_SENSOR_IMU_FIELDS, 0]
    assert codec.imu_from_hil_sensor(tuple(imu[:7] + [math.nan] + imu[8:])) is not codec.Reject.NONFINITE  # mag
    imu[5] = math.nan
    assert codec.imu_from_hil_sensor(tuple(imu)) is codec.Reject.NONFINITE
    imu[5] = 0.0
    imu[codec.HIL_SENSOR_FIELDS_UPDATED] = 0x1F  # zgyro bit missing
    assert codec.imu_from_hil_sensor(tuple(imu)) is codec.Reject.INVALID

    odom = [0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, *([0.0] * 6), *([math.nan] * 42), 1, 12, 0, 6, 100]
    assert not isinstance(codec.state_from_odometry(tuple(odom)), codec.Reject)
    for i, bad, why in ((codec.ODOMETRY_FRAME_ID, 12, codec.Reject.INVALID),
                        (codec.ODOMETRY_CHILD_FRAME_ID, 8, codec.Reject.INVALID),
                        (4, 2.0, codec.Reject.INVALID),  # q_w: norm 2
                        (9, math.inf, codec.Reject.NONFINITE)):  # fmt: skip
        v = list(odom)
        v[i] = bad
        assert codec.state_from_odometry(tuple(v)) is why, i

    act = [0, 0, 0.5, 0.5, 0.5, 0.5, *([0.0] * 12), 0]
    assert not isinstance(codec.command_from_hil_actuator_controls(tuple(act)), codec.Reject)
    act[3] = 1.5
    assert codec.command_from_hil_actuator_controls(tuple(act)) is codec.Reject.INVALID
    act[3] = math.nan
    assert codec.command_from_hil_actuator_controls(tuple(act)) is codec.Reject.NONFINITE


def test_time_beyond_uint64_refused():
    from uam_fc.hal.base import LinkEncodeError

    with pytest.raises(LinkEncodeError):
        codec.time_usec(2.0**65 * 1e-6)
