"""MAVLink mission items as ``MISSION_ITEM_INT`` carries them, and the errors that name one.

Pure: no I/O, no clocks. :class:`MissionItem` mirrors the wire form ground stations upload
(https://mavlink.io/en/services/mission.html), checks its field ranges at construction and
converts from and to pymavlink's messages (the legacy float ``MISSION_ITEM`` too).
:class:`MissionItemError` carries the ``MAV_MISSION_RESULT`` an upload is answered with; the
conversion into a plan (:mod:`uam_fc.gcs.mission_convert`) raises it as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

__all__ = [
    "MissionItem",
    "MissionItemError",
    "command_name",
    "result_name",
    "frame_name",
    "item_error",
]

_INT32 = 2**31 - 1
# frames whose x/y carry degE7 (global) or metres*1e4 (local) in MISSION_ITEM_INT
_ALL_GLOBAL = frozenset(
    (
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    )
)
_ALL_LOCAL = frozenset(
    getattr(mavlink, n)
    for n in (
        "MAV_FRAME_LOCAL_NED",
        "MAV_FRAME_LOCAL_ENU",
        "MAV_FRAME_LOCAL_OFFSET_NED",
        "MAV_FRAME_BODY_NED",
        "MAV_FRAME_BODY_OFFSET_NED",
        "MAV_FRAME_BODY_FRD",
        "MAV_FRAME_LOCAL_FRD",
        "MAV_FRAME_LOCAL_FLU",
    )
    if hasattr(mavlink, n)
)


def _enum_name(enum: str, value: int) -> str:
    """The name of ``value`` in pymavlink's ``enum`` (``<enum> <value>`` if unknown)."""
    entry = mavlink.enums[enum].get(int(value))
    return entry.name if entry is not None else f"{enum} {int(value)}"


def command_name(command: int) -> str:
    """``MAV_CMD_...`` name of a command id (``MAV_CMD <id>`` if unknown)."""
    return _enum_name("MAV_CMD", command)


def result_name(result: int) -> str:
    """``MAV_MISSION_...`` name of a MAV_MISSION_RESULT value."""
    return _enum_name("MAV_MISSION_RESULT", result)


def frame_name(frame: int) -> str:
    """``MAV_FRAME_...`` name of a frame id (``MAV_FRAME <id>`` if unknown)."""
    return _enum_name("MAV_FRAME", frame)


class MissionItemError(ValueError):
    """A mission item that cannot be stored or flown.

    ``seq``: the item's sequence number; ``result``: the MAV_MISSION_RESULT to answer the upload
    with (e.g. ``MAV_MISSION_INVALID_PARAM7``); ``message``: names the item, its command and the
    field, with the offending value.
    """

    def __init__(self, seq: int, result: int, message: str):
        super().__init__(message)
        self.seq = int(seq)
        self.result = int(result)
        self.message = message

    def __reduce__(self):
        return (type(self), (self.seq, self.result, self.message))


def item_error(seq: int, command: int, result: int, what: str) -> MissionItemError:
    """The error for item ``seq``: ``what`` is wrong with it, answered with ``result``."""
    return MissionItemError(seq, result, f"mission item {seq} ({command_name(command)}): {what}")


def _f32(v) -> float:
    """Round to float32 as the wire does (so stored items equal what a download returns)."""
    return float(np.float32(v))


@dataclass(frozen=True, slots=True, eq=False)
class MissionItem:
    """One mission item as ``MISSION_ITEM_INT`` carries it.

    ``frame`` MAV_FRAME, ``command`` MAV_CMD, ``current``/``autocontinue`` 0/1,
    ``param1..param4`` float (float32 on the wire), ``x``/``y`` int32: latitude/longitude in
    degE7 for global frames, metres*1e4 for local frames, the raw param5/param6 otherwise;
    ``z`` float: altitude (m, positive up) for global frames, down (m) for local NED, param7
    otherwise; ``mission_type`` MAV_MISSION_TYPE. Equality treats NaN (an unset parameter) as
    equal to NaN. Field ranges are checked at construction
    (``MissionItemError`` with ``MAV_MISSION_INVALID_PARAM5_X``/``6_Y`` for x/y outside int32,
    ``MAV_MISSION_ERROR`` for the others).
    """

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION

    def __post_init__(self) -> None:
        seq = _as_int(self.seq)
        seq = 0 if seq is None else seq
        for name, lo, hi in (
            ("seq", 0, 0xFFFF),
            ("frame", 0, 0xFF),
            ("command", 0, 0xFFFF),
            ("current", 0, 0xFF),
            ("autocontinue", 0, 0xFF),
            ("mission_type", 0, 0xFF),
        ):
            v = _as_int(getattr(self, name))
            if v is None or not lo <= v <= hi:
                raise MissionItemError(
                    seq,
                    mavlink.MAV_MISSION_ERROR,
                    f"mission item {self.seq!r}: {name} must be an integer in [{lo}, {hi}], "
                    f"got {getattr(self, name)!r}",
                )
            object.__setattr__(self, name, v)
        for name, result in (("x", mavlink.MAV_MISSION_INVALID_PARAM5_X), ("y", mavlink.MAV_MISSION_INVALID_PARAM6_Y)):
            v = _as_int(getattr(self, name))
            if v is None or not -_INT32 - 1 <= v <= _INT32:
                raise item_error(seq, self.command, result, f"{name} must be an int32, got {getattr(self, name)!r}")
            object.__setattr__(self, name, v)
        for name in ("param1", "param2", "param3", "param4", "z"):
            object.__setattr__(self, name, float(getattr(self, name)))

    def _key(self) -> tuple:
        return tuple(
            "nan" if isinstance(v, float) and math.isnan(v) else v
            for v in (
                self.seq,
                self.frame,
                self.command,
                self.current,
                self.autocontinue,
                self.param1,
                self.param2,
                self.param3,
                self.param4,
                self.x,
                self.y,
                self.z,
                self.mission_type,
            )
        )

    def __eq__(self, other) -> bool:
        if not isinstance(other, MissionItem):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    # -- MAVLink conversion -------------------------------------------------------------
    @classmethod
    def from_msg(cls, msg) -> MissionItem:
        """From a pymavlink ``MISSION_ITEM_INT`` or legacy ``MISSION_ITEM`` message.

        Legacy float ``x, y`` are encoded: degE7 for global frames, metres*1e4 for local
        frames, rounded as they are otherwise (NaN, i.e. unset, becomes 0). A non-finite or
        out-of-range global/local coordinate raises ``MissionItemError``
        (``MAV_MISSION_INVALID_PARAM5_X``/``6_Y``)."""
        kind = msg.get_type()
        if kind not in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            raise TypeError(f"MissionItem.from_msg needs MISSION_ITEM_INT or MISSION_ITEM, got {kind}")
        seq, frame, command = int(msg.seq), int(msg.frame), int(msg.command)
        if kind == "MISSION_ITEM_INT":
            x, y = int(msg.x), int(msg.y)
        else:
            x = _encode_xy(seq, frame, command, "x", msg.x, mavlink.MAV_MISSION_INVALID_PARAM5_X)
            y = _encode_xy(seq, frame, command, "y", msg.y, mavlink.MAV_MISSION_INVALID_PARAM6_Y)
        return cls(
            seq=seq,
            frame=frame,
            command=command,
            current=int(msg.current),
            autocontinue=int(msg.autocontinue),
            param1=msg.param1,
            param2=msg.param2,
            param3=msg.param3,
            param4=msg.param4,
            x=x,
            y=y,
            z=msg.z,
            mission_type=int(getattr(msg, "mission_type", 0) or 0),
        )

    def to_msg_fields(self) -> dict:
        """Fields of a ``MISSION_ITEM_INT`` (all but ``target_system``/``target_component``)."""
        return {
            "seq": self.seq,
            "frame": self.frame,
            "command": self.command,
            "current": self.current,
            "autocontinue": self.autocontinue,
            "param1": self.param1,
            "param2": self.param2,
            "param3": self.param3,
            "param4": self.param4,
            "x": self.x,
            "y": self.y,
            "z": self.z,
            "mission_type": self.mission_type,
        }

    def to_legacy_fields(self) -> dict:
        """Fields of a legacy ``MISSION_ITEM`` (float x, y decoded: degrees, metres, raw)."""
        fields = self.to_msg_fields()
        scale = 1e-7 if self.frame in _ALL_GLOBAL else 1e-4 if self.frame in _ALL_LOCAL else 1.0
        fields["x"], fields["y"] = self.x * scale, self.y * scale
        return fields

    def wire_rounded(self) -> MissionItem:
        """This item with its float fields rounded to float32, as a download returns it."""
        return MissionItem(
            self.seq,
            self.frame,
            self.command,
            self.current,
            self.autocontinue,
            _f32(self.param1),
            _f32(self.param2),
            _f32(self.param3),
            _f32(self.param4),
            self.x,
            self.y,
            _f32(self.z),
            self.mission_type,
        )


def _as_int(v) -> int | None:
    """``v`` as an int if it is an integral number, else None."""
    try:
        i = int(v)
    except (TypeError, ValueError, OverflowError):
        return None
    return i if i == v else None


def _encode_xy(seq, frame, command, name, value, result) -> int:
    v = float(value)
    if frame in _ALL_GLOBAL:
        scale = 1e7
    elif frame in _ALL_LOCAL:
        scale = 1e4
    else:
        if not math.isfinite(v):
            return 0  # an unset param5/6 of an item without a position
        scale = 1.0
    if not math.isfinite(v) or abs(v * scale) > _INT32:
        raise item_error(
            seq,
            command,
            result,
            f"{name} must be finite and fit int32 after scaling by {scale:g} ({frame_name(frame)}), got {value!r}",
        )
    return int(round(v * scale))
