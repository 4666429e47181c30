"""Hostile ground-station input: seeded generators of UDP datagrams for the GCS link.

Pure: no sockets, no clocks, no globals. Every draw comes from the ``random.Random(seed)``
of one :class:`FrameFuzzer`, so a seed reproduces the same datagrams (a failing fuzz run is
replayed by its seed). The frames are packed with pymavlink's ``common`` dialect; nothing
here parses or sends.

Kinds of datagrams (:meth:`FrameFuzzer.mix` draws among them, :attr:`FrameFuzzer.counts`
tells how many of each were made):

* ``random_bytes``: noise, noise behind a MAVLink 1/2 start byte with a plausible header,
  and empty or oversized datagrams;
* ``valid_random_message``: any message class of the dialect with random field values of
  the right wire types (integers over their full range and its ends, floats including NaN,
  +-inf and +-FLT_MAX, char arrays of arbitrary bytes), addressed to our system/component
  where the message has ``target_*`` fields (sometimes to another one or broadcast), packed
  as MAVLink 2 or, for ids < 256, sometimes as MAVLink 1;
* ``out_of_range``: valid frames of the messages the link handles, with the values a link
  must refuse: COMMAND_LONG/COMMAND_INT with random command ids and NaN/inf/huge params,
  PARAM_SET with unknown or malformed names, NaN/inf, values beyond the parameter's bounds
  and wrong types, PARAM_REQUEST_READ with bad indices, MISSION_COUNT with huge counts,
  MISSION_ITEM_INT out of sequence or with NaN, the other mission messages with random
  sequence numbers and types, SET_POSITION_TARGET_LOCAL_NED with NaN, 1e9 and wrong frames,
  SET_MESSAGE_INTERVAL with absurd intervals, REQUEST_MESSAGE with random ids, TIMESYNC
  and HEARTBEAT with extreme fields;
* ``corrupted``: a valid frame with flipped bits, truncated, with a bad CRC, a wrong
  length byte, unknown incompatibility flags, a bogus signature flag, or glued to another
  frame and noise.

Safety (what the generator never produces, so that a fuzzed idle vehicle stays on the
ground and the run stays comparable): every frame built here passes :meth:`FrameFuzzer.safe`,
which rewrites

* ``MAV_CMD_COMPONENT_ARM_DISARM`` with param1 == 1 (arm; the only way an idle vehicle
  leaves the ground) to a refused param1 (0.5), and ``MAV_CMD_NAV_TAKEOFF`` with a param7 a
  takeoff could accept (NaN = default altitude, or any altitude near the ground) to
  param7 = 1e7 m AMSL (refused: above any home + 100 m). Disarm, mode changes, mission
  start and offboard setpoints are sent: they are refused or harmless while disarmed;
* ``MAV_CMD_PREFLIGHT_STORAGE`` with param1 == 1 (write the parameter overlay file) to 0;
* ``SET_MESSAGE_INTERVAL`` (and GET) of a ``protected_ids`` message (default HEARTBEAT and
  ATTITUDE, the telemetry the tests count) to another message id, so the fuzz cannot
  switch off the streams it is checked against;
* ``PARAM_SET`` of a known parameter is only built in :meth:`FrameFuzzer.out_of_range`, and
  only with a value the parameter store refuses (non-finite, beyond a bound of
  :data:`~uam_fc.gcs.params.PARAM_TABLE`, or the wrong ``param_type``).

Random bytes and corrupted frames are not filtered: a random frame passing the CRC-16 and
the CRC_EXTRA as an arming command has odds far below 1e-12 per datagram.
"""

from __future__ import annotations

import collections
import math
import random
import struct

from pymavlink.dialects.v20 import common as mavlink

from .fuzz_builders import OutOfRangeBuilders
from .fuzz_values import (
    _CLASSES,
    _FIELDS,
    _INT_RANGE,
    _INTERVAL_CMDS,
    _STREAMED_IDS,
    _TAKEOFF_FAR_AMSL_M,
    HOSTILE_FLOATS,
)
from .params import PARAM_TABLE

__all__ = ["FrameFuzzer", "KINDS", "HOSTILE_FLOATS"]

KINDS = ("random_bytes", "valid_random_message", "out_of_range", "corrupted")
DEFAULT_WEIGHTS = {"random_bytes": 0.2, "valid_random_message": 0.3, "out_of_range": 0.35, "corrupted": 0.15}


class FrameFuzzer(OutOfRangeBuilders):
    """Seeded generator of hostile GCS datagrams (see the module docstring).

    Args:
        seed: seed of the ``random.Random`` every draw comes from.
        target_system, target_component: the vehicle under test (the ``target_*`` of most
            frames).
        source_system, source_component: what the frames claim to come from (a ground
            station: 255/190; a few frames use random sources).
        protected_ids: message ids whose stream interval the generator never sets (the
            telemetry a test counts).
        weights: kind -> relative weight for :meth:`mix` (keys from :data:`KINDS`).

    Each method returns one datagram (``bytes``) and counts it in :attr:`counts`.
    """

    def __init__(
        self,
        seed: int,
        *,
        target_system: int = 1,
        target_component: int = 1,
        source_system: int = 255,
        source_component: int = 190,
        protected_ids: tuple[int, ...] = (mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_ATTITUDE),
        weights: dict | None = None,
    ) -> None:
        for what, v in (
            ("target_system", target_system),
            ("target_component", target_component),
            ("source_system", source_system),
            ("source_component", source_component),
        ):
            if not isinstance(v, int) or not 0 <= v <= 255:
                raise ValueError(f"FrameFuzzer: {what} must be an int in 0..255, got {v!r}")
        w = dict(DEFAULT_WEIGHTS if weights is None else weights)
        unknown = set(w) - set(KINDS)
        if unknown:
            raise ValueError(f"FrameFuzzer: unknown kind(s) {sorted(unknown)} in weights; known: {', '.join(KINDS)}")
        if (
            not all(isinstance(x, (int, float)) and math.isfinite(x) and x >= 0.0 for x in w.values())
            or sum(w.values()) <= 0.0
        ):
            raise ValueError(f"FrameFuzzer: weights must be finite, >= 0 and not all 0, got {w!r}")
        self.seed = seed
        self.target_system = target_system
        self.target_component = target_component
        self.protected_ids = tuple(int(i) for i in protected_ids)
        self.counts: collections.Counter = collections.Counter()
        self._rng = random.Random(seed)
        self._kinds = tuple(k for k in KINDS if w.get(k, 0.0) > 0.0)
        self._weights = tuple(float(w[k]) for k in self._kinds)
        self._mav = mavlink.MAVLink(None, srcSystem=source_system, srcComponent=source_component)
        self._src = (source_system, source_component)
        self._params = PARAM_TABLE
        self._out_of_range = (
            (self._command, 5.0),
            (self._message_interval, 2.0),
            (self._request_message, 1.5),
            (self._param_set, 3.0),
            (self._param_request, 1.0),
            (self._mission_count, 1.0),
            (self._mission_item, 2.0),
            (self._mission_other, 1.5),
            (self._position_target, 2.0),
            (self._timesync, 0.5),
            (self._heartbeat, 0.5),
        )

    # -- public generators -------------------------------------------------------------
    def mix(self) -> bytes:
        """One datagram of a kind drawn with the weights."""
        kind = self._rng.choices(self._kinds, self._weights)[0]
        return getattr(self, kind)()

    def batch(self, n: int) -> list[bytes]:
        """``n`` datagrams of :meth:`mix`."""
        if not isinstance(n, int) or n < 0:
            raise ValueError(f"FrameFuzzer.batch: n must be an int >= 0, got {n!r}")
        return [self.mix() for _ in range(n)]

    def random_bytes(self) -> bytes:
        """Noise: plain, behind a MAVLink start byte with a plausible header, empty, or long."""
        r = self._rng
        self.counts["random_bytes"] += 1
        style = r.random()
        if style < 0.05:
            return b""
        if style < 0.10:
            return r.randbytes(r.randint(1000, 4096))
        if style < 0.55:
            return r.randbytes(r.randint(1, 300))
        if style < 0.80:  # MAVLink 2 header: start, len, incompat, compat, seq, sys, comp, msgid (3 bytes)
            msgid = r.choice(_CLASSES).id if r.random() < 0.7 else r.getrandbits(24)
            n = r.randint(0, 255)
            head = struct.pack(
                "<BBBBBBB",
                0xFD,
                n,
                r.choice((0, 0, 1, r.getrandbits(8))),
                r.getrandbits(8),
                r.getrandbits(8),
                r.getrandbits(8),
                r.getrandbits(8),
            ) + msgid.to_bytes(3, "little")
            return head + r.randbytes(r.choice((n + 2, n + 2 + 13, r.randint(0, 300))))
        msgid = r.choice(_CLASSES).id & 0xFF if r.random() < 0.7 else r.getrandbits(8)
        n = r.randint(0, 255)
        head = struct.pack("<BBBBBB", 0xFE, n, r.getrandbits(8), r.getrandbits(8), r.getrandbits(8), msgid)
        return head + r.randbytes(r.choice((n + 2, r.randint(0, 300))))

    def valid_random_message(self) -> bytes:
        """A valid frame of a random message of the dialect with random field values."""
        r = self._rng
        self.counts["valid_random_message"] += 1
        cls = r.choice(_CLASSES)
        values = []
        for name, ftype, alen in _FIELDS[cls]:
            if name == "target_system" and alen == 0:
                values.append(self._target(self.target_system))
            elif name == "target_component" and alen == 0:
                values.append(self._target(self.target_component))
            elif ftype == "char":
                values.append(r.randbytes(r.randint(0, alen)) if alen else r.randbytes(1))
            elif alen:
                values.append([self._value(ftype, cls, name) for _ in range(alen)])
            else:
                values.append(self._value(ftype, cls, name))
        msg = cls(*values)
        mav1 = cls.id < 256 and r.random() < 0.2
        return self._pack(msg, mav1=mav1)

    def out_of_range(self) -> bytes:
        """A valid frame of a message the link handles, with values it must refuse."""
        self.counts["out_of_range"] += 1
        make = self._rng.choices([f for f, _ in self._out_of_range], [w for _, w in self._out_of_range])[0]
        return self._pack(make())

    def corrupted(self) -> bytes:
        """A valid frame (random message or out-of-range one) damaged on the way."""
        r = self._rng
        self.counts["corrupted"] += 1
        base = self._valid_frame()
        buf = bytearray(base)
        how = r.randrange(8)
        if how == 0:  # flipped bits anywhere
            for _ in range(r.randint(1, 4)):
                i = r.randrange(len(buf))
                buf[i] ^= 1 << r.randrange(8)
        elif how == 1:  # truncated
            return bytes(buf[: r.randrange(len(buf))])
        elif how == 2:  # bad CRC (the last two bytes of an unsigned frame)
            buf[-1] ^= r.randint(1, 255)
            buf[-2] ^= r.getrandbits(8)
        elif how == 3:  # wrong length byte
            buf[1] = (buf[1] + r.choice((1, -1, r.randint(2, 255)))) & 0xFF
        elif how == 4 and buf[0] == 0xFD:  # unknown incompatibility flags
            buf[2] = r.choice((0x02, 0x04, 0x80, 0xFE, 0xFF))
        elif how == 5 and buf[0] == 0xFD:  # "signed" without (or with a bogus) signature
            buf[2] |= 0x01
            if r.random() < 0.5:
                buf += r.randbytes(13)
        elif how == 6:  # frames glued to noise and to each other
            parts = [bytes(buf), r.randbytes(r.randint(0, 20)), self._valid_frame()]
            r.shuffle(parts)
            return b"".join(parts)[: r.choice((4096, r.randint(1, 600)))]
        else:  # the payload overwritten, header and CRC intact
            if len(buf) > 12:
                start, end = (10, len(buf) - 2) if buf[0] == 0xFD else (6, len(buf) - 2)
                for i in range(start, end):
                    if r.random() < 0.3:
                        buf[i] = r.getrandbits(8)
            else:
                buf[0] ^= 0xFF
        return bytes(buf)

    # -- safety ------------------------------------------------------------------------
    def safe(self, msg):
        """``msg`` rewritten so it cannot arm, take off, write files or stop a protected
        stream (module docstring); returned for chaining (modified in place)."""
        t = msg.get_type()
        if t in ("COMMAND_LONG", "COMMAND_INT"):
            cmd = int(msg.command)
            if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and msg.param1 == 1.0:
                msg.param1 = 0.5  # refused: param1 must be 0 or 1
            elif cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
                alt = msg.param7 if t == "COMMAND_LONG" else msg.z
                if not (math.isfinite(alt) and abs(alt) > _TAKEOFF_FAR_AMSL_M / 2):
                    if t == "COMMAND_LONG":
                        msg.param7 = _TAKEOFF_FAR_AMSL_M
                    else:
                        msg.z = _TAKEOFF_FAR_AMSL_M
            elif cmd == mavlink.MAV_CMD_PREFLIGHT_STORAGE and msg.param1 == 1.0:
                msg.param1 = 0.0
            elif cmd in _INTERVAL_CMDS and math.isfinite(msg.param1) and int(msg.param1) in self.protected_ids:
                choices = [i for i in _STREAMED_IDS if i not in self.protected_ids] or [65535]
                msg.param1 = float(self._rng.choice(choices))
        return msg

    # -- helpers -----------------------------------------------------------------------
    def _valid_frame(self) -> bytes:
        if self._rng.random() < 0.5:
            return self._pack(
                self._rng.choices([f for f, _ in self._out_of_range], [w for _, w in self._out_of_range])[0]()
            )
        c = self.counts["valid_random_message"]
        frame = self.valid_random_message()
        self.counts["valid_random_message"] = c  # counted as corrupted, not as valid
        return frame

    def _pack(self, msg, mav1: bool = False) -> bytes:
        r = self._rng
        self.safe(msg)
        mav = self._mav
        mav.seq = r.getrandbits(8)
        if r.random() < 0.05:  # a stray source
            mav.srcSystem, mav.srcComponent = r.getrandbits(8), r.getrandbits(8)
        else:
            mav.srcSystem, mav.srcComponent = self._src
        return msg.pack(mav, force_mavlink1=mav1)

    def _target(self, ours: int) -> int:
        u = self._rng.random()
        if u < 0.85:
            return ours
        if u < 0.93:
            return 0
        return self._rng.getrandbits(8)

    def _hostile_float(self) -> float:
        r = self._rng
        u = r.random()
        if u < 0.6:
            return r.choice(HOSTILE_FLOATS)
        if u < 0.8:
            return r.uniform(-1e3, 1e3)
        return struct.unpack("<f", r.randbytes(4))[0]  # any float32 bit pattern (NaN payloads too)

    def _floats(self, n: int) -> list[float]:
        return [self._hostile_float() for _ in range(n)]

    def _value(self, ftype: str, cls, name: str):
        r = self._rng
        if ftype in ("float", "double"):
            u = r.random()
            if u < 0.25:
                return r.choice(HOSTILE_FLOATS)
            if u < 0.5:
                return r.gauss(0.0, 10.0)
            if ftype == "double" and u < 0.6:
                return r.choice((1e308, -1e308, 5e-324))
            return r.uniform(-1e6, 1e6)
        lo, hi = _INT_RANGE[ftype]
        enum = cls.fieldenums_by_name.get(name)
        u = r.random()
        if enum is not None and u < 0.5 and enum in mavlink.enums:
            vals = [v for v in mavlink.enums[enum] if lo <= v <= hi]
            if vals:
                return r.choice(vals)
        if u < 0.7:
            return r.choice((lo, hi, 0, 1, max(lo, -1)))
        return r.randint(lo, hi)
