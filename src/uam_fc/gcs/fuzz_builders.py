"""The out-of-range frame builders of the ground-station fuzzer (:mod:`uam_fc.gcs.fuzz`): one
per message the link handles, each drawing the values a link must refuse (random command ids,
NaN/inf/huge params, unknown parameter names and values beyond their bounds, huge mission
counts, out-of-sequence items, absurd stream intervals, extreme setpoints and time stamps).

:class:`OutOfRangeBuilders` is a mixin of :class:`~uam_fc.gcs.fuzz.FrameFuzzer`: its builders
draw from the fuzzer's ``_rng`` and use its ``target_system``, ``target_component``, ``_params``
and helpers (``_target``, ``_hostile_float``, ``_floats``); each returns an unpacked message,
which the fuzzer makes safe and packs.
"""

from __future__ import annotations

import math
import struct

from pymavlink.dialects.v20 import common as mavlink

from .fuzz_values import (
    _ABSURD_INTERVALS_US,
    _FLT_MAX,
    _INTERVAL_CMDS,
    _LINK_HANDLED_COMMANDS,
    _PROTOCOL_VERSION_ID,
    _STREAMED_IDS,
    _TYPEMASK_POSITION_ONLY,
    _TYPEMASK_VELOCITY_ONLY,
)
from .params import wire_name_bytes

__all__ = ["OutOfRangeBuilders"]


class OutOfRangeBuilders:
    """The builders :meth:`FrameFuzzer.out_of_range <uam_fc.gcs.fuzz.FrameFuzzer.out_of_range>`
    draws among (module docstring)."""

    def _command(self):
        r = self._rng
        u = r.random()
        if u < 0.45:
            cmd = r.choice(_LINK_HANDLED_COMMANDS)
        elif u < 0.75:
            cmd = r.choice(tuple(mavlink.enums["MAV_CMD"]))
        else:
            cmd = r.getrandbits(16)
        p = [self._hostile_float() for _ in range(7)]
        if r.random() < 0.5:  # COMMAND_INT: x/y int32 (1e7 deg in global frames), z float
            frame = r.choice(
                (
                    mavlink.MAV_FRAME_GLOBAL,
                    mavlink.MAV_FRAME_GLOBAL_INT,
                    mavlink.MAV_FRAME_LOCAL_NED,
                    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                    r.getrandbits(8),
                )
            )
            x, y = (r.choice((-(1 << 31), (1 << 31) - 1, 0, r.getrandbits(32) - (1 << 31))) for _ in range(2))
            return mavlink.MAVLink_command_int_message(
                self._target(self.target_system),
                self._target(self.target_component),
                frame,
                cmd & 0xFFFF,
                r.getrandbits(8),
                r.getrandbits(8),
                p[0],
                p[1],
                p[2],
                p[3],
                x,
                y,
                p[6],
            )
        return mavlink.MAVLink_command_long_message(
            self._target(self.target_system), self._target(self.target_component), cmd & 0xFFFF, r.getrandbits(8), *p
        )

    def _message_interval(self):
        r = self._rng
        cmd = r.choice(_INTERVAL_CMDS) if r.random() < 0.3 else mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
        msg_id = r.choice((*_STREAMED_IDS, float(r.getrandbits(24)), -1.0, math.nan, math.inf, 1e30, 0.999))
        interval = r.choice(_ABSURD_INTERVALS_US)
        return mavlink.MAVLink_command_long_message(
            self.target_system, self.target_component, cmd, 0, float(msg_id), interval, *self._floats(5)
        )

    def _request_message(self):
        r = self._rng
        msg_id = r.choice(
            (
                mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                _PROTOCOL_VERSION_ID,
                *_STREAMED_IDS,
                float(r.getrandbits(24)),
                float(r.getrandbits(8)),
                -1.0,
                math.nan,
                -math.inf,
                1e30,
                -0.5,
            )
        )
        return mavlink.MAVLink_command_long_message(
            self._target(self.target_system),
            self._target(self.target_component),
            mavlink.MAV_CMD_REQUEST_MESSAGE,
            r.getrandbits(8),
            float(msg_id),
            *self._floats(6),
        )

    def _param_set(self):
        r = self._rng
        d = r.choice(self._params)
        real = mavlink.MAV_PARAM_TYPE_INT32 if d.ptype == "INT32" else mavlink.MAV_PARAM_TYPE_REAL32
        u = r.random()
        if u < 0.4:  # unknown or malformed names with any value
            name = r.choice(
                (
                    b"",
                    b"\0" * 16,
                    r.randbytes(16),
                    r.randbytes(r.randint(1, 16)),
                    bytes(r.choice(b"ABCDEFGHIJKLMNOPQRSTUVWXYZ_0123456789") for _ in range(r.randint(1, 16))),
                    (d.name + "X" * 16)[:16].encode("ascii"),
                    d.name.lower().encode("ascii"),
                    b"\x01\x02\x7f",
                    "PARAMÄ".encode(),
                )
            )
            return mavlink.MAVLink_param_set_message(
                self._target(self.target_system),
                self._target(self.target_component),
                name,
                self._hostile_float(),
                r.choice((real, r.getrandbits(8))),
            )
        # a known name with a value the store refuses
        options = ["nonfinite", "wrong_type"]
        if d.min is not None:
            options.append("below")
        if d.max is not None:
            options.append("above")
        how = r.choice(options)
        ptype = real
        if how == "nonfinite":
            if d.ptype == "INT32":  # NaN's bytes as an int32 are 2143289344: beyond any INT32 bound
                value = math.nan if d.max is not None else math.inf
                ptype = real if d.max is not None else mavlink.MAV_PARAM_TYPE_REAL32
            else:
                value = r.choice((math.nan, math.inf, -math.inf))
        elif how == "wrong_type":
            value = self._hostile_float()
            ptype = r.choice([t for t in range(0, 11) if t != real] + [r.randint(11, 255)])
        else:
            lo, hi = d.min, d.max
            if d.ptype == "INT32":
                iv = int(lo) - r.randint(1, 1 << 20) if how == "below" else int(hi) + r.randint(1, 1 << 20)
                iv = max(-(1 << 31), min((1 << 31) - 1, iv))
                value = struct.unpack("<f", struct.pack("<i", iv))[0]
                if math.isnan(value):  # a NaN pattern a float cannot carry: use the plain one
                    value = math.nan
            else:
                value = (
                    r.choice((-_FLT_MAX, -1e30, lo - 1e6 * (1 + abs(lo))))
                    if how == "below"
                    else r.choice((_FLT_MAX, 1e30, hi + 1e6 * (1 + abs(hi))))
                )
                value = max(-_FLT_MAX, min(_FLT_MAX, value))
        return mavlink.MAVLink_param_set_message(
            self.target_system, self.target_component, wire_name_bytes(d.name), value, ptype
        )

    def _param_request(self):
        r = self._rng
        if r.random() < 0.1:  # a GCS asking for the whole list again and again
            return mavlink.MAVLink_param_request_list_message(self.target_system, self.target_component)
        index = r.choice((-1, -2, -(1 << 15), (1 << 15) - 1, len(self._params), r.randint(0, len(self._params) - 1)))
        name = r.choice((b"", r.randbytes(16), wire_name_bytes(r.choice(self._params).name), b"NOT_A_PARAM"))
        return mavlink.MAVLink_param_request_read_message(
            self._target(self.target_system), self._target(self.target_component), name, index
        )

    def _mission_type(self) -> int:
        r = self._rng
        return r.choice(
            (
                mavlink.MAV_MISSION_TYPE_MISSION,
                mavlink.MAV_MISSION_TYPE_MISSION,
                mavlink.MAV_MISSION_TYPE_FENCE,
                mavlink.MAV_MISSION_TYPE_RALLY,
                mavlink.MAV_MISSION_TYPE_ALL,
                r.getrandbits(8),
            )
        )

    def _mission_count(self):
        r = self._rng
        count = r.choice((65535, 65534, 10000, 1000, 0, 1, r.getrandbits(16)))
        return mavlink.MAVLink_mission_count_message(
            self.target_system, self._target(self.target_component), count, self._mission_type()
        )

    def _mission_item(self):
        r = self._rng
        seq = r.choice((0, 1, 65535, r.getrandbits(16)))
        cmd = r.choice(
            (
                mavlink.MAV_CMD_NAV_WAYPOINT,
                mavlink.MAV_CMD_NAV_TAKEOFF,
                mavlink.MAV_CMD_NAV_LAND,
                mavlink.MAV_CMD_NAV_LOITER_TIME,
                mavlink.MAV_CMD_DO_CHANGE_SPEED,
                r.getrandbits(16),
            )
        )
        frame = r.choice(
            (
                mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                mavlink.MAV_FRAME_GLOBAL_INT,
                mavlink.MAV_FRAME_LOCAL_NED,
                mavlink.MAV_FRAME_MISSION,
                r.getrandbits(8),
            )
        )
        p = [self._hostile_float() for _ in range(5)]
        x, y = (r.choice((-(1 << 31), (1 << 31) - 1, 0, 473977420, r.getrandbits(32) - (1 << 31))) for _ in range(2))
        if r.random() < 0.2:  # the legacy float item
            return mavlink.MAVLink_mission_item_message(
                self.target_system,
                self.target_component,
                seq,
                frame,
                cmd,
                r.getrandbits(8),
                r.getrandbits(8),
                p[0],
                p[1],
                p[2],
                p[3],
                self._hostile_float(),
                self._hostile_float(),
                p[4],
                self._mission_type(),
            )
        return mavlink.MAVLink_mission_item_int_message(
            self.target_system,
            self.target_component,
            seq,
            frame,
            cmd,
            r.getrandbits(8),
            r.getrandbits(8),
            p[0],
            p[1],
            p[2],
            p[3],
            x,
            y,
            p[4],
            self._mission_type(),
        )

    def _mission_other(self):
        r = self._rng
        ts, tc, mt = self.target_system, self._target(self.target_component), self._mission_type()
        seq = r.choice((0, 1, 65535, r.getrandbits(16)))
        k = r.randrange(6)
        if k == 0:
            return mavlink.MAVLink_mission_request_int_message(ts, tc, seq, mt)
        if k == 1:
            return mavlink.MAVLink_mission_request_message(ts, tc, seq, mt)
        if k == 2:
            return mavlink.MAVLink_mission_ack_message(ts, tc, r.choice((0, 1, 4, 13, 15, r.getrandbits(8))), mt)
        if k == 3:
            return mavlink.MAVLink_mission_set_current_message(ts, tc, seq)
        if k == 4:
            return mavlink.MAVLink_mission_request_list_message(ts, tc, mt)
        return mavlink.MAVLink_mission_clear_all_message(ts, tc, mt)

    def _position_target(self):
        r = self._rng
        frame = r.choice(
            (
                mavlink.MAV_FRAME_LOCAL_NED,
                mavlink.MAV_FRAME_LOCAL_NED,
                mavlink.MAV_FRAME_BODY_NED,
                mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
                mavlink.MAV_FRAME_GLOBAL,
                r.getrandbits(8),
            )
        )
        mask = r.choice((0, _TYPEMASK_POSITION_ONLY, _TYPEMASK_VELOCITY_ONLY, 0xFFFF, r.getrandbits(16)))
        v = [
            r.choice((math.nan, math.inf, -math.inf, 1e9, -1e9, _FLT_MAX, 1e4 + 1.0, 21.0, r.uniform(-5, 5)))
            for _ in range(11)
        ]
        return mavlink.MAVLink_set_position_target_local_ned_message(
            r.getrandbits(32), self._target(self.target_system), self._target(self.target_component), frame, mask, *v
        )

    def _timesync(self):
        r = self._rng
        ts1 = r.choice((0, -(1 << 63), (1 << 63) - 1, r.getrandbits(63)))
        tc1 = 0 if r.random() < 0.7 else r.choice((-(1 << 63), (1 << 63) - 1))
        if "target_system" in mavlink.MAVLink_timesync_message.fieldnames:
            return mavlink.MAVLink_timesync_message(
                tc1, ts1, self._target(self.target_system), self._target(self.target_component)
            )
        return mavlink.MAVLink_timesync_message(tc1, ts1)

    def _heartbeat(self):
        r = self._rng
        return mavlink.MAVLink_heartbeat_message(
            r.getrandbits(8), r.getrandbits(8), r.getrandbits(8), r.getrandbits(32), r.getrandbits(8), r.getrandbits(8)
        )
