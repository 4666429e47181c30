"""Server side of the MAVLink mission protocol (https://mavlink.io/en/services/mission.html).

Pure state machine: no sockets, no clocks, no threads. The GCS link feeds every received
message to :meth:`MissionServer.handle` with the time ``now_s`` (s, monotonic, any origin)
and the sender ``src = (sysid, compid)``, and calls :meth:`MissionServer.poll` regularly
(e.g. at 10-50 Hz) for retries and timeouts; both return the :class:`OutMsg` list to send.
The flight mode reads accepted missions with :meth:`take_new_mission` and GCS requests to
jump with :meth:`take_set_current`; it reports progress with :meth:`mission_current_msg` /
:meth:`item_reached_msg`.

Behaviour (PX4 ``src/modules/mavlink/mavlink_mission.cpp`` where the spec leaves room):

* Addressing: a message is ours if ``target_system`` is our sysid and ``target_component`` is
  our compid, ``MAV_COMP_ID_MISSIONPLANNER`` (190) or 0 (PX4's ``CHECK_SYSID_COMPID_MISSION``);
  others are dropped and counted (``ignored``).
* Upload (mission type MISSION only): ``MISSION_COUNT`` -> ``MISSION_REQUEST_INT(0)``;
  each in-order item -> request the next; an out-of-order or duplicate item is dropped and the
  expected seq re-requested; after the last item ``validate(items)`` runs and the answer is
  ``MISSION_ACK`` ACCEPTED (the stored mission is replaced, :meth:`take_new_mission` returns
  it) or the ``MissionItemError.result`` (stored mission untouched). An item that cannot be
  decoded ends the upload with its error. Count 0 clears the mission (ACCEPTED); a count above
  ``max_items`` gets NO_SPACE. A GCS answering with legacy ``MISSION_ITEM`` is then asked
  with legacy ``MISSION_REQUEST``. No item within ``timeout_s`` of a request: the request is
  re-sent, up to ``retries`` times; then ``MISSION_ACK`` OPERATION_CANCELLED and back to
  idle (``timeouts``). The same GCS sending ``MISSION_COUNT`` again restarts its upload (PX4
  only does so before the first item); another GCS gets DENIED while an upload runs. A GCS
  that re-sends its last item after the upload ended (its ACK was lost) gets the ACK again.
* Download: ``MISSION_REQUEST_LIST`` -> ``MISSION_COUNT`` (with the mission's ``opaque_id``
  where the dialect has the field); ``MISSION_REQUEST_INT`` -> ``MISSION_ITEM_INT``, legacy
  ``MISSION_REQUEST`` -> ``MISSION_ITEM`` (as PX4; the spec now prefers answering it with
  ``MISSION_ITEM_INT``); a seq beyond the count -> ``MISSION_ACK`` INVALID_SEQUENCE; the GCS's
  ``MISSION_ACK`` ends it (``downloads`` when ACCEPTED after every item was sent). Several
  GCSs may download at once; a download idle for ``timeout_s * (retries + 1)`` is dropped.
  Requests without a preceding ``MISSION_REQUEST_LIST`` are ignored (as PX4).
* ``MISSION_CLEAR_ALL`` (MISSION or ALL): mission cleared, ACCEPTED, the caller is told
  (:meth:`take_new_mission` returns ``[]``); DENIED while another GCS uploads.
* ``MISSION_SET_CURRENT``: a valid seq is handed to the caller (:meth:`take_set_current`)
  and answered with a broadcast ``MISSION_CURRENT``; an invalid one with a broadcast
  ``STATUSTEXT`` (spec).
* FENCE / RALLY: this vehicle stores none. Download answers count 0, clear and count-0
  uploads are ACCEPTED, an upload with items gets UNSUPPORTED. Other mission types:
  UNSUPPORTED.

``opaque_id``: CRC-32 of the stored items (PX4's choice; 0 for an empty mission). pymavlink
2.4.50's ``common`` dialect predates the ``opaque_id`` / ``mission_id`` extension fields, so
they are filled only where the message class has them.
"""

from __future__ import annotations

import math
import struct
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from .mission_items import MissionItem, MissionItemError

__all__ = ["OutMsg", "MissionServer", "BROADCAST"]

BROADCAST = (0, 0)  # OutMsg.dst of messages meant for every ground station
_MISSION = mavlink.MAV_MISSION_TYPE_MISSION
_FENCE = mavlink.MAV_MISSION_TYPE_FENCE
_RALLY = mavlink.MAV_MISSION_TYPE_RALLY
_ALL = mavlink.MAV_MISSION_TYPE_ALL


@dataclass(frozen=True, slots=True)
class OutMsg:
    """A message to send: ``msg`` a pymavlink message object, ``dst`` the ``(sysid, compid)``
    it answers (:data:`BROADCAST` for MISSION_CURRENT / STATUSTEXT)."""

    msg: object
    dst: tuple[int, int]


def _build(cls, **fields):
    """Instantiate a pymavlink message class, dropping extension fields it does not know."""
    return cls(**{k: v for k, v in fields.items() if k in cls.fieldnames})


class _Upload:
    __slots__ = ("partner", "count", "items", "expected", "last_sent_s", "retries_left", "legacy")

    def __init__(self, partner, count, now_s, retries):
        self.partner, self.count = partner, count
        self.items: list[MissionItem] = []
        self.expected = 0
        self.last_sent_s = now_s
        self.retries_left = retries
        self.legacy = False


class _Download:
    __slots__ = ("mission_type", "count", "sent_max", "last_s")

    def __init__(self, mission_type, count, now_s):
        self.mission_type, self.count = mission_type, count
        self.sent_max = -1
        self.last_s = now_s


class MissionServer:
    """Mission protocol endpoint of the vehicle ``(sysid, compid)``.

    ``timeout_s`` (s, > 0): wait for an item before re-requesting it (the spec recommends
    250 ms for items, PX4 re-requests after 250 ms; 0.5 s suits lossy UDP links to a slow GCS);
    ``retries`` (>= 0): re-requests before the upload is cancelled; ``max_items``: largest
    mission accepted (1..65535); ``validate(items)``: called with the complete upload, raises
    :class:`~uam_fc.gcs.mission_items.MissionItemError` to reject it (e.g. a closure over
    :func:`~uam_fc.gcs.mission_items.items_to_plan`); any other exception also rejects it
    (MAV_MISSION_ERROR, kept in :attr:`last_error`).
    """

    def __init__(
        self,
        sysid: int,
        compid: int,
        *,
        timeout_s: float = 0.5,
        retries: int = 5,
        max_items: int = 500,
        validate: Callable[[list[MissionItem]], None] | None = None,
    ):
        for name, v in (("sysid", sysid), ("compid", compid)):
            if int(v) != v or not 1 <= int(v) <= 255:
                raise ValueError(f"{name} must be an integer in [1, 255], got {v!r}")
        if not (math.isfinite(float(timeout_s)) and timeout_s > 0.0):
            raise ValueError(f"timeout_s must be finite and > 0, got {timeout_s!r}")
        if int(retries) != retries or retries < 0:
            raise ValueError(f"retries must be an integer >= 0, got {retries!r}")
        if int(max_items) != max_items or not 1 <= max_items <= 0xFFFF:
            raise ValueError(f"max_items must be an integer in [1, 65535], got {max_items!r}")
        self.sysid, self.compid = int(sysid), int(compid)
        self.timeout_s, self.retries, self.max_items = float(timeout_s), int(retries), int(max_items)
        self._validate = validate
        self._mission: tuple[MissionItem, ...] = ()
        self._opaque_id = 0
        self._current_seq = 0
        self._upload: _Upload | None = None
        self._downloads: dict[tuple[int, int], _Download] = {}
        self._last_upload: tuple[tuple[int, int], int, int] | None = None  # (partner, count, ack result)
        self._new_mission: list[MissionItem] | None = None
        self._set_current: int | None = None
        self.last_error: BaseException | None = None
        self._stats = dict(uploads=0, downloads=0, clears=0, rejected=0, timeouts=0, retries=0, ignored=0)

    # -- caller interface ---------------------------------------------------------------
    @property
    def mission(self) -> tuple[MissionItem, ...]:
        """The stored (last accepted) mission."""
        return self._mission

    @property
    def opaque_id(self) -> int:
        """32-bit id of the stored mission (CRC-32 of its items; 0 when empty)."""
        return self._opaque_id

    @property
    def current_seq(self) -> int:
        return self._current_seq

    @property
    def busy(self) -> bool:
        """An upload is in progress."""
        return self._upload is not None

    def take_new_mission(self) -> list[MissionItem] | None:
        """The mission accepted (or cleared: ``[]``) since the last call, else None."""
        m, self._new_mission = self._new_mission, None
        return m

    def take_set_current(self) -> int | None:
        """The seq a GCS asked to continue from (MISSION_SET_CURRENT) since the last call."""
        s, self._set_current = self._set_current, None
        return s

    def set_current(self, seq: int) -> None:
        """The flight mode's current item (reported in MISSION_CURRENT and item downloads)."""
        if int(seq) != seq or seq < 0:
            raise ValueError(f"seq must be an integer >= 0, got {seq!r}")
        self._current_seq = int(seq)

    def stats(self) -> dict[str, int]:
        """Counters: ``uploads`` accepted (incl. count 0), ``downloads`` completed, ``clears``,
        ``rejected`` (error/denied answers, not cancellations), ``timeouts`` (uploads
        cancelled, downloads dropped), ``retries`` (re-sent requests), ``ignored`` (not
        addressed to us, not from the transfer partner, or no transfer to belong to)."""
        return dict(self._stats)

    def mission_current_msg(self, seq: int | None = None) -> OutMsg:
        """A broadcast MISSION_CURRENT for ``seq`` (default: :attr:`current_seq`)."""
        seq = self._current_seq if seq is None else int(seq)
        total = len(self._mission) if self._mission else 0xFFFF  # PX4: UINT16_MAX without a mission
        return OutMsg(
            _build(
                mavlink.MAVLink_mission_current_message,
                seq=seq,
                total=total,
                mission_state=0,
                mission_mode=0,
                mission_id=self._opaque_id,
            ),
            BROADCAST,
        )

    def item_reached_msg(self, seq: int) -> OutMsg:
        """A broadcast MISSION_ITEM_REACHED."""
        return OutMsg(mavlink.MAVLink_mission_item_reached_message(int(seq)), BROADCAST)

    # -- protocol -----------------------------------------------------------------------
    def handle(self, msg, now_s: float, src: tuple[int, int]) -> list[OutMsg]:
        """Process one received message; returns the messages to send. Non-mission messages
        are left alone (``[]``, not counted)."""
        handler = self._HANDLERS.get(msg.get_type())
        if handler is None:
            return []
        src = (int(src[0]), int(src[1]))
        if msg.target_system != self.sysid or msg.target_component not in (
            self.compid,
            mavlink.MAV_COMP_ID_MISSIONPLANNER,
            mavlink.MAV_COMP_ID_ALL,
        ):
            self._stats["ignored"] += 1
            return []
        return handler(self, msg, float(now_s), src)

    def poll(self, now_s: float) -> list[OutMsg]:
        """Retries and timeouts due at ``now_s``; returns the messages to send."""
        out: list[OutMsg] = []
        up = self._upload
        if up is not None and now_s - up.last_sent_s >= self.timeout_s:
            if up.retries_left > 0:
                up.retries_left -= 1
                self._stats["retries"] += 1
                out.append(self._request(up, now_s))
            else:
                self._upload = None
                self._stats["timeouts"] += 1
                out.append(self._ack(up.partner, mavlink.MAV_MISSION_OPERATION_CANCELLED, _MISSION))
        idle_limit = self.timeout_s * (self.retries + 1)
        for partner in [p for p, d in self._downloads.items() if now_s - d.last_s >= idle_limit]:
            del self._downloads[partner]
            self._stats["timeouts"] += 1
        return out

    # -- message builders -----------------------------------------------------------------
    def _ack(self, dst, result: int, mission_type: int, opaque_id: int = 0) -> OutMsg:
        if result not in (mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_OPERATION_CANCELLED):
            self._stats["rejected"] += 1
        return OutMsg(
            _build(
                mavlink.MAVLink_mission_ack_message,
                target_system=dst[0],
                target_component=dst[1],
                type=result,
                mission_type=mission_type,
                opaque_id=opaque_id,
            ),
            dst,
        )

    def _request(self, up: _Upload, now_s: float) -> OutMsg:
        up.last_sent_s = now_s
        cls = mavlink.MAVLink_mission_request_message if up.legacy else mavlink.MAVLink_mission_request_int_message
        return OutMsg(cls(up.partner[0], up.partner[1], up.expected, _MISSION), up.partner)

    def _count(self, dst, count: int, mission_type: int, opaque_id: int) -> OutMsg:
        return OutMsg(
            _build(
                mavlink.MAVLink_mission_count_message,
                target_system=dst[0],
                target_component=dst[1],
                count=count,
                mission_type=mission_type,
                opaque_id=opaque_id,
            ),
            dst,
        )

    def _statustext(self, text: str) -> OutMsg:
        return OutMsg(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_WARNING, text.encode()[:50]), BROADCAST)

    # -- handlers -----------------------------------------------------------------------
    def _on_count(self, msg, now_s, src) -> list[OutMsg]:
        mtype, count = int(getattr(msg, "mission_type", 0) or 0), int(msg.count)
        up = self._upload
        if up is not None and up.partner != src:
            return [self._ack(src, mavlink.MAV_MISSION_DENIED, mtype)]
        self._downloads.pop(src, None)
        if mtype in (_FENCE, _RALLY):
            if count == 0:
                return [self._ack(src, mavlink.MAV_MISSION_ACCEPTED, mtype)]
            return [self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, mtype)]
        if mtype != _MISSION:
            return [self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, mtype)]
        self._upload = None  # the same partner starting over
        if count > self.max_items:
            return [self._ack(src, mavlink.MAV_MISSION_NO_SPACE, mtype)]
        if count == 0:
            self._store([])
            self._stats["uploads"] += 1
            self._last_upload = None
            return [self._ack(src, mavlink.MAV_MISSION_ACCEPTED, mtype, self._opaque_id)]
        self._upload = _Upload(src, count, now_s, self.retries)
        self._last_upload = None
        return [self._request(self._upload, now_s)]

    def _on_item(self, msg, now_s, src) -> list[OutMsg]:
        mtype = int(getattr(msg, "mission_type", 0) or 0)
        up = self._upload
        if up is None:
            last = self._last_upload
            if last is not None and last[0] == src and int(msg.seq) == last[1] - 1:
                return [self._ack(src, last[2], mtype, self._opaque_id if last[2] == 0 else 0)]  # our ACK was lost
            self._stats["ignored"] += 1
            return [self._ack(src, mavlink.MAV_MISSION_ERROR, mtype)] if mtype == _MISSION else []
        if src != up.partner:
            self._stats["ignored"] += 1
            return []
        if mtype != _MISSION:
            self._upload = None
            return [self._ack(src, mavlink.MAV_MISSION_ERROR, mtype)]
        if int(msg.seq) != up.expected:
            return [self._request(up, now_s)]  # out of order or duplicate: drop, ask again
        up.legacy = msg.get_type() == "MISSION_ITEM"
        try:
            item = MissionItem.from_msg(msg)
        except MissionItemError as exc:
            self.last_error = exc
            return [self._finish(up, exc.result)]
        up.items.append(item)
        up.expected += 1
        up.retries_left = self.retries
        if up.expected < up.count:
            return [self._request(up, now_s)]
        try:
            if self._validate is not None:
                self._validate(list(up.items))
        except MissionItemError as exc:
            self.last_error = exc
            return [self._finish(up, exc.result)]
        except Exception as exc:  # a validator bug must not take the link down
            self.last_error = exc
            return [self._finish(up, mavlink.MAV_MISSION_ERROR)]
        self._store(up.items)
        self._stats["uploads"] += 1
        return [self._finish(up, mavlink.MAV_MISSION_ACCEPTED)]

    def _finish(self, up: _Upload, result: int) -> OutMsg:
        self._upload = None
        self._last_upload = (up.partner, up.count, result)
        return self._ack(up.partner, result, _MISSION, self._opaque_id if result == 0 else 0)

    def _on_request_list(self, msg, now_s, src) -> list[OutMsg]:
        mtype = int(getattr(msg, "mission_type", 0) or 0)
        up = self._upload
        if up is not None:
            if up.partner != src:
                return [self._ack(src, mavlink.MAV_MISSION_DENIED, mtype)]
            self._upload = None  # the uploader gave up and reads back instead
        if mtype in (_FENCE, _RALLY):
            self._downloads.pop(src, None)
            return [self._count(src, 0, mtype, 0)]
        if mtype != _MISSION:
            return [self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, mtype)]
        count = len(self._mission)
        if count:
            self._downloads[src] = _Download(mtype, count, now_s)
        else:
            self._downloads.pop(src, None)
        return [self._count(src, count, mtype, self._opaque_id)]

    def _on_request(self, msg, now_s, src) -> list[OutMsg]:
        mtype = int(getattr(msg, "mission_type", 0) or 0)
        dl = self._downloads.get(src)
        if dl is None or dl.mission_type != mtype:
            self._stats["ignored"] += 1
            return []
        seq = int(msg.seq)
        if seq >= dl.count or seq >= len(self._mission):
            del self._downloads[src]
            return [self._ack(src, mavlink.MAV_MISSION_INVALID_SEQUENCE, mtype)]
        dl.last_s = now_s
        dl.sent_max = max(dl.sent_max, seq)
        item = self._mission[seq]
        current = 1 if seq == self._current_seq else 0
        if msg.get_type() == "MISSION_REQUEST":
            fields = item.to_legacy_fields()
            cls = mavlink.MAVLink_mission_item_message
        else:
            fields = item.to_msg_fields()
            cls = mavlink.MAVLink_mission_item_int_message
        fields.update(target_system=src[0], target_component=src[1], current=current)
        return [OutMsg(cls(**fields), src)]

    def _on_ack(self, msg, now_s, src) -> list[OutMsg]:
        dl = self._downloads.pop(src, None)
        if dl is not None:
            if int(msg.type) == mavlink.MAV_MISSION_ACCEPTED and dl.sent_max == dl.count - 1:
                self._stats["downloads"] += 1
            return []
        up = self._upload
        if up is not None and up.partner == src and int(msg.type) != mavlink.MAV_MISSION_ACCEPTED:
            self._upload = None  # the GCS cancelled its upload
            return []
        self._stats["ignored"] += 1
        return []

    def _on_clear_all(self, msg, now_s, src) -> list[OutMsg]:
        mtype = int(getattr(msg, "mission_type", 0) or 0)
        up = self._upload
        if up is not None and up.partner != src:
            return [self._ack(src, mavlink.MAV_MISSION_DENIED, mtype)]
        if mtype not in (_MISSION, _FENCE, _RALLY, _ALL):
            return [self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, mtype)]
        self._upload = None
        self._downloads.pop(src, None)
        if mtype in (_MISSION, _ALL):
            self._store([])
            self._stats["clears"] += 1
            self._last_upload = None
        return [self._ack(src, mavlink.MAV_MISSION_ACCEPTED, mtype)]

    def _on_set_current(self, msg, now_s, src) -> list[OutMsg]:
        seq = int(msg.seq)
        if seq >= len(self._mission):
            self._stats["rejected"] += 1
            return [self._statustext(f"Mission: set current {seq} not in mission of {len(self._mission)}")]
        self._current_seq = seq
        self._set_current = seq
        return [self.mission_current_msg(seq)]

    _HANDLERS = {
        "MISSION_COUNT": _on_count,
        "MISSION_ITEM_INT": _on_item,
        "MISSION_ITEM": _on_item,
        "MISSION_REQUEST_LIST": _on_request_list,
        "MISSION_REQUEST_INT": _on_request,
        "MISSION_REQUEST": _on_request,
        "MISSION_ACK": _on_ack,
        "MISSION_CLEAR_ALL": _on_clear_all,
        "MISSION_SET_CURRENT": _on_set_current,
    }

    # -- storage ------------------------------------------------------------------------
    def _store(self, items: Sequence[MissionItem]) -> None:
        self._mission = tuple(items)
        self._opaque_id = mission_opaque_id(self._mission)
        self._current_seq = 0
        self._new_mission = list(self._mission)
        self._downloads.clear()


def mission_opaque_id(items: Sequence[MissionItem]) -> int:
    """CRC-32 over each item's frame, command, autocontinue, params 1-4 (float32), x, y
    (int32) and z (float32), as PX4's ``crc32_for_mission_item``; 0 for an empty mission."""
    crc = 0
    for it in items:
        head = struct.pack("<BHB", it.frame, it.command, it.autocontinue)
        params = np.array((it.param1, it.param2, it.param3, it.param4), dtype="<f4").tobytes()
        tail = struct.pack("<ii", it.x, it.y) + np.array((it.z,), dtype="<f4").tobytes()
        crc = zlib.crc32(head + params + tail, crc)
    return crc


__all__.append("mission_opaque_id")
