"""The ground-station link: MAVLink 2 over UDP the way PX4 speaks it, beside the control loop.

:class:`GcsLink` (a :class:`~uam_fc.gcs.station.GroundStation`) runs one background thread
that owns the UDP sockets, dispatches what ground stations send to the services, and
streams telemetry from the newest :class:`~uam_fc.gcs.telemetry.Snapshot` at wall-clock
rates. Its rooms: :mod:`~uam_fc.gcs.config` (endpoints, YAML, key file),
:mod:`~uam_fc.gcs.udp_peers` (sockets, peers, signing, the receive budget, sending),
:mod:`~uam_fc.gcs.command_service`, :mod:`~uam_fc.gcs.param_service`,
:mod:`~uam_fc.gcs.mission_protocol` and :mod:`~uam_fc.gcs.offboard`; this module keeps
the thread, the dispatch, the queues to the loop and the streams. It exchanges data with
the control loop only through bounded structures:

* control -> link: :meth:`publish` (one slot, replaced), :meth:`reply` and
  :meth:`post_events` (a bounded deque; when full the oldest item is dropped and counted);
* link -> control: :meth:`take_requests` (a bounded deque of
  :class:`~uam_fc.gcs.station.GcsRequest`: commands, new parameters, new missions; when
  full a command is answered ``MAV_RESULT_TEMPORARILY_REJECTED`` at once) and :attr:`offboard` (one slot, replaced).

Nothing in the thread ever blocks the control loop: the loop never waits on a lock the
thread holds for longer than a deque operation. Received datagrams are parsed within a
budget (``max_rx_frames_per_s``); the excess is read, dropped and counted, so a flood costs
the process a bounded share of the interpreter. Bad frames (CRC, length, unknown ids,
failed signatures, non-finite fields) are counted in :meth:`stats` and dropped.

Endpoints (``GcsConfig.endpoints``), as URLs:

* ``udp://HOST:PORT[?bind=HOST:PORT]``: send to ``HOST:PORT`` from a socket bound to
  ``bind`` (default ``0.0.0.0:0``); PX4's defaults are ``udp://127.0.0.1:14550?bind=0.0.0.0:18570``
  (ground station) and ``udp://127.0.0.1:14540?bind=0.0.0.0:14580`` (API/offboard);
* ``udpin://HOST:PORT``: listen there and answer whoever talks.

On every endpoint, whoever sends us a valid frame is answered too (for 10 s after their
last frame), so a ground station on another host can connect to the bound port.
"""

from __future__ import annotations

import collections
import select
import threading
import time

from pymavlink.dialects.v20 import common as mavlink

from ..commander_types import CommanderEvent, OffboardSetpoint, Reply
from .command_service import CommandService
from .config import GcsConfig
from .offboard import decode_offboard
from .param_service import ParamService
from .station import GcsRequest
from .telemetry import STREAMED, Snapshot, build, heartbeat
from .udp_peers import Sender, UdpEndpoint, UdpPeers

__all__ = ["GcsLink"]


class GcsLink:
    """See the module docstring.

    Args:
        cfg: endpoints, ids, home, signing, rates.
        params: a :class:`~uam_fc.gcs.params.ParamStore` (owned by the link thread from
            :meth:`start` on; the control loop gets new values as ``"params"`` requests).
        mission_validate: callable(items) raising MissionItemError for a mission the
            vehicle cannot fly (run on upload).
        clock: wall clock for stream timing, peer expiry and offboard stamps
            (default ``time.monotonic``).
    """

    def __init__(self, cfg: GcsConfig, params, *, mission_validate=None, clock=time.monotonic) -> None:
        from .mission_protocol import MissionServer

        self.cfg = cfg
        self.params = params
        self._clock = clock
        self.mission = MissionServer(
            cfg.system_id,
            cfg.component_id,
            validate=mission_validate if mission_validate is not None else (lambda items: None),
        )
        self._snap: Snapshot | None = None
        self._requests: collections.deque = collections.deque()
        self._slot_params: GcsRequest | None = None
        self._slot_mission: GcsRequest | None = None
        self._out: collections.deque = collections.deque(maxlen=1024)
        self.offboard: tuple[OffboardSetpoint, float] | None = None
        #: called (on the link thread) when a request or an offboard setpoint is queued, so
        #: a consumer can sleep until there is something to take instead of polling
        self.on_request = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.error: BaseException | None = None
        self._c = collections.Counter()
        self._peers = UdpPeers(cfg, self._c, clock)  # loads the key, binds the sockets
        now = clock()
        for e in self._peers.endpoints:
            self._schedule_streams(e, now)
        self._command_service = CommandService(
            cfg, self._peers, self._c, params=params, push=self._push, snapshot=lambda: self._snap, clock=clock
        )
        self._param_service = ParamService(params, self._peers, self._c, self._push)

    def _schedule_streams(self, e: UdpEndpoint, now: float) -> None:
        rates = self.cfg.stream_rates_hz
        e.period.update({n: (1.0 / rates[n] if rates.get(n, 0.0) > 0.0 else 0.0) for n in STREAMED})
        e.due.update({n: now for n in STREAMED})

    def local_addresses(self) -> list[tuple[str, int]]:
        return self._peers.local_addresses()

    @property
    def alive(self) -> bool:
        """The link thread is running (started, not yet stopped or dead)."""
        return self._thread is not None and self._thread.is_alive()

    @property
    def queued_requests(self) -> int:
        """Requests waiting in the bounded queue for :meth:`take_requests` (the newest
        parameter and mission requests wait in slots of their own, not counted here)."""
        return len(self._requests)

    # -- life cycle ------------------------------------------------------------------
    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="gcs-link", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._peers.close()

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.close()

    # -- control-loop side (cheap, never blocks) -------------------------------------
    def publish(self, snap: Snapshot) -> None:
        self._snap = snap

    def take_requests(self, max_count: int = 8) -> list[GcsRequest]:
        out = []
        for slot in ("_slot_mission", "_slot_params"):  # the newest of each, never dropped
            req = getattr(self, slot)
            if req is not None:
                setattr(self, slot, None)
                out.append(req)
        q = self._requests
        while q and len(out) < max_count:
            out.append(q.popleft())
        return out

    def reply(self, token, reply: Reply) -> None:
        self._out.append(("ack", token, reply))

    def post_events(self, events: list[CommanderEvent]) -> None:
        for e in events:
            self._out.append(("event", e))

    def stats(self) -> dict:
        c = dict(self._c)
        c["peers"] = self._peers.peer_count()
        c["mission"] = self.mission.stats()
        return c

    # -- thread ----------------------------------------------------------------------
    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                now = self._clock()
                wait = self._next_due(now) - now
                socks = [e.sock for e in self._peers.endpoints]
                if not socks:
                    self._stop.wait(0.1)
                    continue
                ready, _, _ = select.select(socks, [], [], min(max(wait, 0.0), 0.01))
                for e in self._peers.endpoints:
                    if e.sock in ready:
                        self._peers.receive(e, self._handle)
                now = self._clock()
                self._drain_out()
                self._stream(now)
                self._param_service.send_queued()
                for m in self.mission.poll(now):
                    if tuple(m.dst) == (0, 0):
                        self._peers.broadcast(m.msg)
                    else:
                        self._peers.send_to(m.msg, m.dst)
                self._peers.expire(now)
        except BaseException as exc:  # keep the control loop alive; the error is reported in stats
            self.error = exc
            self._c["thread_errors"] += 1

    def _next_due(self, now: float) -> float:
        nxt = now + 0.01
        for e in self._peers.endpoints:
            for n, p in e.period.items():
                if p > 0.0 and e.due[n] < nxt:
                    nxt = e.due[n]
        return nxt

    # -- dispatch ---------------------------------------------------------------------
    def _addressed(self, m, comp: bool = True) -> bool:
        ts = getattr(m, "target_system", 0)
        if ts not in (0, self.cfg.system_id):
            self._c["rx_other_target"] += 1
            return False
        if comp:
            tc = getattr(m, "target_component", 0)
            if tc not in (0, self.cfg.component_id):
                self._c["rx_other_target"] += 1
                return False
        return True

    def _handle(self, sender: Sender, m) -> None:
        """One valid message from ``sender``: to the service that answers it."""
        t = m.get_type()
        if t == "HEARTBEAT":
            self._c["rx_heartbeats"] += 1
            return
        if t in ("COMMAND_LONG", "COMMAND_INT"):
            if not self._addressed(m):
                return
            self._command_service.handle(sender, m)
            return
        if t.startswith("PARAM_"):
            if self._addressed(m):
                self._param_service.handle(sender, m)
            return
        if t.startswith("MISSION_"):
            if self._addressed(m, comp=False):
                for o in self.mission.handle(m, self._clock(), (sender.sysid, sender.compid)):
                    if tuple(o.dst) == (0, 0):
                        self._peers.broadcast(o.msg)
                    else:
                        self._peers.reply(sender, o.msg)
                items = self.mission.take_new_mission()
                if items is not None:
                    self._push(GcsRequest("mission", items))
                cur = self.mission.take_set_current()
                if cur is not None:
                    self._push(GcsRequest("set_current", cur))
            return
        if t == "SET_POSITION_TARGET_LOCAL_NED":
            if self._addressed(m):
                self._offboard(m)
            return
        if t == "TIMESYNC":
            if m.tc1 == 0:
                now_ns = int(self._clock() * 1e9)
                self._peers.reply(sender, mavlink.MAVLink_timesync_message(now_ns, m.ts1))
            return
        self._c["rx_ignored"] += 1

    def _push(self, req: GcsRequest) -> bool:
        if req.kind == "params":  # each carries the whole parameter set: only the newest matters
            self._slot_params = req
        elif req.kind == "mission":
            self._slot_mission = req
        elif len(self._requests) >= self.cfg.request_queue:
            self._c["requests_dropped"] += 1
            return False
        else:
            self._requests.append(req)
        if self.on_request is not None:
            self.on_request()
        return True

    # -- offboard ----------------------------------------------------------------------
    def _offboard(self, m) -> None:
        sp = decode_offboard(m)
        if sp is None:
            self._c["offboard_rejected"] += 1
            return
        self._c["offboard_setpoints"] += 1
        self.offboard = (sp, self._clock())
        if self.on_request is not None:
            self.on_request()

    # -- sending -----------------------------------------------------------------------
    def _drain_out(self) -> None:
        while self._out:
            item = self._out.popleft()
            if item[0] == "ack":
                _, token, reply = item
                self._command_service.answer(token, reply)
            else:
                ev: CommanderEvent = item[1]
                if ev.kind == "statustext":
                    self._peers.statustext(ev.text, ev.severity)
                elif ev.kind == "item_reached":
                    self._peers.broadcast(mavlink.MAVLink_mission_item_reached_message(ev.seq))

    def _stream(self, now: float) -> None:
        snap = self._snap
        home = self.cfg.home
        for e in self._peers.endpoints:
            if not e.peers:
                continue
            for name, per in e.period.items():
                if per <= 0.0 or now < e.due[name]:
                    continue
                nxt = e.due[name] + per
                e.due[name] = nxt if nxt > now else now + per  # no bursts after a stall
                if snap is None:
                    msgs = [heartbeat(None)] if name == "HEARTBEAT" else []
                else:
                    msgs = build(name, snap, home)
                for m in msgs:
                    for a in list(e.peers):
                        self._peers.send_one(e, a, m)
