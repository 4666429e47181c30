"""Arm payload codec: layout, float32 round trip, and every rejection."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uam_fc.hal.arm_codec import (
    COMMAND_SIZE,
    STATE_FT_SIZE,
    STATE_SIZE,
    ArmCodecError,
    ArmCodecErrorReason,
    decode_arm_command,
    decode_arm_state,
    encode_arm_command,
    encode_arm_state,
)
from uam_fc.messages import ArmCommand, ArmState

F32_REL = 2.0**-24  # round-to-nearest relative error bound of float32
F32_ABS = 2.0**-149  # subnormal spacing

finite32 = st.floats(min_value=-3.0e38, max_value=3.0e38, allow_nan=False, allow_infinity=False)
vec3 = st.lists(finite32, min_size=3, max_size=3)
times = st.integers(min_value=0, max_value=2**53 // 4).map(lambda us: us * 1e-6)


def within_f32(decoded, original) -> bool:
    return all(abs(d - o) <= abs(o) * F32_REL + F32_ABS for d, o in zip(decoded, original, strict=True))


def cmd(t=1.25, q=(0.1, -0.2, 0.3), qdot=(0.0, 0.5, -0.5)):
    return ArmCommand(t_s=t, q_sp=np.array(q), qdot_sp=np.array(qdot))


def state(t=2.5, q=(0.1, -0.2, 0.3), qdot=(1.0, 2.0, 3.0), f=(0.0, 0.0, -2.0)):
    return ArmState(t_s=t, q=np.array(q), qdot=np.array(qdot), f_tip_frd=np.array(f))


def test_command_layout_is_the_documented_little_endian_struct():
    buf = encode_arm_command(cmd(t=1.25), seq=7)
    assert len(buf) == COMMAND_SIZE == 40
    assert buf[0:2] == b"UA"
    assert buf[2] == 1 and buf[3] == 1
    assert struct.unpack_from("<I", buf, 4)[0] == 7
    assert struct.unpack_from("<Q", buf, 8)[0] == 1_250_000
    assert struct.unpack_from("<6f", buf, 16) == pytest.approx((0.1, -0.2, 0.3, 0.0, 0.5, -0.5))


def test_state_layout_is_the_documented_little_endian_struct():
    buf = encode_arm_state(state(t=2.5), seq=2**32 + 3)  # seq wraps modulo 2**32
    assert len(buf) == STATE_SIZE == 52
    assert buf[0:4] == b"UA\x01\x02"
    assert struct.unpack_from("<I", buf, 4)[0] == 3
    assert struct.unpack_from("<Q", buf, 8)[0] == 2_500_000
    assert struct.unpack_from("<9f", buf, 16) == pytest.approx((0.1, -0.2, 0.3, 1.0, 2.0, 3.0, 0.0, 0.0, -2.0))


def test_state_with_torque_channels_is_64_bytes_and_52_decodes_without():
    with_tau = ArmState(
        t_s=1.0,
        q=np.zeros(3),
        qdot=np.zeros(3),
        f_tip_frd=np.array((0.0, 0.0, 0.39)),
        tau_ft_frd=np.array((0.01, -0.02, 0.5)),
    )
    buf = encode_arm_state(with_tau, 4)
    assert len(buf) == STATE_FT_SIZE == 64
    assert struct.unpack_from("<3f", buf, 52) == pytest.approx((0.01, -0.02, 0.5), rel=2**-24)
    _, out = decode_arm_state(buf)
    assert within_f32(out.tau_ft_frd, (0.01, -0.02, 0.5)) and within_f32(out.f_tip_frd, (0.0, 0.0, 0.39))
    _, old = decode_arm_state(encode_arm_state(state(), 5))  # a force-only sender, as before
    assert old.tau_ft_frd is None
    assert reason_of(decode_arm_state, buf[:-4]) is ArmCodecErrorReason.BAD_SIZE
    bad = ArmState(t_s=1.0, q=np.zeros(3), qdot=np.zeros(3), tau_ft_frd=np.array((0.0, math.nan, 0.0)))
    with pytest.raises(ArmCodecError):
        encode_arm_state(bad, 0)


@settings(max_examples=200, deadline=None)
@given(t=times, q=vec3, qdot=vec3, seq=st.integers(0, 2**32 - 1))
def test_command_round_trip_within_float32_bound(t, q, qdot, seq):
    s, out = decode_arm_command(encode_arm_command(cmd(t, q, qdot), seq))
    assert s == seq
    assert out.t_s == pytest.approx(t, abs=0.5e-6)
    assert within_f32(out.q_sp, q) and within_f32(out.qdot_sp, qdot)


@settings(max_examples=200, deadline=None)
@given(t=times, q=vec3, qdot=vec3, f=vec3, seq=st.integers(0, 2**32 - 1))
def test_state_round_trip_within_float32_bound(t, q, qdot, f, seq):
    s, out = decode_arm_state(encode_arm_state(state(t, q, qdot, f), seq))
    assert s == seq
    assert out.t_s == pytest.approx(t, abs=0.5e-6)
    assert within_f32(out.q, q) and within_f32(out.qdot, qdot) and within_f32(out.f_tip_frd, f)


def test_time_is_exact_to_the_microsecond():
    _, out = decode_arm_command(encode_arm_command(cmd(t=123.456789), 0))
    assert round(out.t_s * 1e6) == 123_456_789


def reason_of(fn, buf) -> ArmCodecErrorReason:
    with pytest.raises(ArmCodecError) as exc:
        fn(buf)
    return exc.value.reason


@pytest.mark.parametrize(
    "mutate, reason",
    [
        (lambda b: b"XA" + b[2:], ArmCodecErrorReason.BAD_MAGIC),
        (lambda b: b"", ArmCodecErrorReason.BAD_MAGIC),
        (lambda b: b"U", ArmCodecErrorReason.BAD_MAGIC),
        (lambda b: b[:3], ArmCodecErrorReason.BAD_SIZE),
        (lambda b: b[:2] + b"\x02" + b[3:], ArmCodecErrorReason.BAD_VERSION),
        (lambda b: b[:2] + b"\x00" + b[3:], ArmCodecErrorReason.BAD_VERSION),
        (lambda b: b[:3] + b"\x02" + b[4:], ArmCodecErrorReason.BAD_TYPE),
        (lambda b: b[:3] + b"\x09" + b[4:], ArmCodecErrorReason.BAD_TYPE),
        (lambda b: b[:-1], ArmCodecErrorReason.BAD_SIZE),
        (lambda b: b + b"\x00", ArmCodecErrorReason.BAD_SIZE),
        (lambda b: b[:16], ArmCodecErrorReason.BAD_SIZE),
    ],
)
def test_command_rejections(mutate, reason):
    good = encode_arm_command(cmd(), 1)
    assert reason_of(decode_arm_command, mutate(good)) is reason


def test_state_payload_is_not_a_command_and_vice_versa():
    assert reason_of(decode_arm_command, encode_arm_state(state(), 0)) is ArmCodecErrorReason.BAD_TYPE
    assert reason_of(decode_arm_state, encode_arm_command(cmd(), 0)) is ArmCodecErrorReason.BAD_TYPE


@pytest.mark.parametrize("index", range(9))
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_state_nonfinite_field_rejected(index, bad):
    buf = bytearray(encode_arm_state(state(), 0))
    struct.pack_into("<f", buf, 16 + 4 * index, bad)
    assert reason_of(decode_arm_state, bytes(buf)) is ArmCodecErrorReason.NONFINITE


@pytest.mark.parametrize("index", range(6))
def test_command_nonfinite_field_rejected(index):
    buf = bytearray(encode_arm_command(cmd(), 0))
    struct.pack_into("<f", buf, 16 + 4 * index, math.nan)
    assert reason_of(decode_arm_command, bytes(buf)) is ArmCodecErrorReason.NONFINITE


def test_codec_error_is_a_value_error_with_readable_message():
    with pytest.raises(ValueError, match="unsupported version: version 7"):
        decode_arm_command(b"UA\x07\x01" + bytes(36))


@pytest.mark.parametrize(
    "bad, reason",
    [
        (cmd(q=(math.nan, 0, 0)), ArmCodecErrorReason.NONFINITE),
        (cmd(qdot=(0, math.inf, 0)), ArmCodecErrorReason.NONFINITE),
        (cmd(q=(1e39, 0, 0)), ArmCodecErrorReason.NONFINITE),  # overflows float32
        (cmd(t=-1.0), ArmCodecErrorReason.BAD_VALUE),
        (cmd(t=math.nan), ArmCodecErrorReason.BAD_VALUE),
        (ArmCommand(t_s=0.0, q_sp=np.zeros(2)), ArmCodecErrorReason.BAD_VALUE),
    ],
)
def test_encoder_rejects_invalid_messages(bad, reason):
    with pytest.raises(ArmCodecError) as exc:
        encode_arm_command(bad, 0)
    assert exc.value.reason is reason
