"""The ground-station link: MAVLink 2 over UDP the way PX4 speaks it, beside the control loop.

:class:`GcsLink` runs one background thread that owns the UDP sockets, parses and answers
what ground stations send, keeps the parameter store and the mission protocol, and
streams telemetry from the newest :class:`~uam_fc.gcs.telemetry.Snapshot` at wall-clock
rates. It exchanges data with the control loop only through bounded structures:

* control -> link: :meth:`publish` (one slot, replaced), :meth:`reply` and
  :meth:`post_events` (a bounded deque; when full the oldest item is dropped and counted);
* link -> control: :meth:`take_requests` (a bounded deque of :class:`GcsRequest`: commands,
  new parameters, new missions; when full a command is answered
  ``MAV_RESULT_TEMPORARILY_REJECTED`` at once) and :attr:`offboard` (one slot, replaced).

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
import math
import select
import socket
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from ..commander import CommanderEvent, OffboardSetpoint, Reply
from ..config import ConfigError, Reader, load_yaml
from .commands import LINK_COMMANDS, mav_result, translate
from .geo import GeoHome
from .telemetry import DEFAULT_RATES_HZ, STREAMED, Snapshot, build, heartbeat

__all__ = ["Endpoint", "GcsConfig", "GcsRequest", "GcsLink", "parse_endpoint", "load_gcs_config",
           "gcs_config_from_dict", "default_gcs_path", "load_signing_key", "VERSION"]

VERSION = (0, 2, 0)
PEER_TIMEOUT_S = 10.0
MAX_STREAM_HZ = 100.0  # SET_MESSAGE_INTERVAL faster than this is served at this rate
_SEVERITY = {"emergency": 0, "alert": 1, "critical": 2, "error": 3, "warning": 4, "notice": 5, "info": 6, "debug": 7}
_MSG_IDS = {name: getattr(mavlink, f"MAVLINK_MSG_ID_{name}") for name in STREAMED}
_CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                 | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                 | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                 | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                 | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2)
_SIGNING_EPOCH = 1420070400  # 2015-01-01, MAVLink signing timestamps count 10 us from it


# ----------------------------------------------------------------------------------
# Configuration
# ----------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Endpoint:
    url: str
    kind: str  # "udp" | "udpin"
    bind: tuple[str, int]
    remote: tuple[str, int] | None


def _hostport(text: str, what: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host:
        raise ValueError(f"{what}: expected HOST:PORT, got {text!r}")
    try:
        p = int(port)
    except ValueError:
        raise ValueError(f"{what}: port {port!r} is not a number") from None
    if not 0 <= p <= 65535:
        raise ValueError(f"{what}: port {p} outside 0..65535")
    return host, p


def parse_endpoint(url: str) -> Endpoint:
    u = urlsplit(url)
    if u.scheme not in ("udp", "udpin"):
        raise ValueError(f"GCS endpoint {url!r}: scheme must be udp:// (send to) or udpin:// (listen)")
    addr = _hostport(u.netloc, f"GCS endpoint {url!r}")
    q = parse_qs(u.query, keep_blank_values=True)
    unknown = set(q) - {"bind"}
    if unknown:
        raise ValueError(f"GCS endpoint {url!r}: unknown option(s) {sorted(unknown)}; known: bind")
    if u.scheme == "udpin":
        if "bind" in q:
            raise ValueError(f"GCS endpoint {url!r}: udpin:// listens on its address; bind= is for udp://")
        return Endpoint(url, "udpin", addr, None)
    bind = _hostport(q["bind"][-1], f"GCS endpoint {url!r} bind") if "bind" in q else ("0.0.0.0", 0)
    return Endpoint(url, "udp", bind, addr)


@dataclass(frozen=True, slots=True)
class GcsConfig:
    """``config/gcs.yaml``. ``home``: the geodetic point of the NED origin (GLOBAL_POSITION_INT
    and mission coordinates); ``signing_key``: path of the MAVLink 2 signing key (32 bytes, raw
    or 64 hex digits) or None (signing off); ``params_overlay``: where PREFLIGHT_STORAGE saves
    changed parameters; ``stream_rates_hz``: per message, Hz (0: off)."""

    system_id: int = 1
    component_id: int = 1
    endpoints: tuple[Endpoint, ...] = ()
    home: GeoHome = GeoHome(47.397742, 8.545594, 488.0)
    signing_key: Path | None = None
    params_overlay: Path | None = None
    max_rx_frames_per_s: float = 2000.0
    request_queue: int = 64
    stream_rates_hz: dict = field(default_factory=lambda: dict(DEFAULT_RATES_HZ))
    source: str = "<defaults>"


DEFAULT_ENDPOINTS = ("udp://127.0.0.1:14550?bind=0.0.0.0:18570", "udp://127.0.0.1:14540?bind=0.0.0.0:14580")


def default_gcs_path() -> Path:
    return Path(__file__).resolve().parents[3] / "config" / "gcs.yaml"


def gcs_config_from_dict(data: Any, source: str = "<dict>", base_dir: Path | None = None) -> GcsConfig:
    r = Reader({} if data is None else data, source)
    base = Path(".") if base_dir is None else Path(base_dir)
    sysid = r.int("system_id", 1, ge=1, le=255)
    compid = r.int("component_id", 1, ge=1, le=255)
    raw = r.raw("endpoints", list(DEFAULT_ENDPOINTS))
    if not isinstance(raw, list) or not all(isinstance(x, str) for x in raw):
        r.fail(f"must be a list of endpoint URLs (udp://HOST:PORT?bind=HOST:PORT or udpin://HOST:PORT), got {raw!r}",
               "endpoints")
    eps = []
    for i, url in enumerate(raw):
        try:
            eps.append(parse_endpoint(url))
        except ValueError as exc:
            r.fail(str(exc), f"endpoints[{i}]")
    h = r.section("home", {})
    home = GeoHome(h.float("lat_deg", 47.397742, ge=-90.0, le=90.0), h.float("lon_deg", 8.545594, ge=-180.0, le=180.0),
                   h.float("alt_m", 488.0, ge=-500.0, le=9000.0))
    h.done()

    def path_of(key: str) -> Path | None:
        v = r.raw(key, None)
        if v is None:
            return None
        if not isinstance(v, str) or not v:
            r.fail(f"must be a file path or null, got {v!r}", key)
        return Path(v) if Path(v).is_absolute() else base / v

    key = path_of("signing_key")
    overlay = path_of("params_overlay")
    rate = r.float("max_rx_frames_per_s", 2000.0, gt=0.0, le=1e6)
    qlen = r.int("request_queue", 64, ge=1, le=10000)
    rates = dict(DEFAULT_RATES_HZ)
    s = r.section("stream_rates_hz", {})
    for name in STREAMED:
        rates[name] = s.float(name, rates[name], ge=0.0, le=500.0)
    s.done()
    r.done()
    return GcsConfig(system_id=sysid, component_id=compid, endpoints=tuple(eps), home=home, signing_key=key,
                     params_overlay=overlay, max_rx_frames_per_s=rate, request_queue=qlen, stream_rates_hz=rates,
                     source=source)


def load_gcs_config(path: str | Path | None = None) -> GcsConfig:
    path = default_gcs_path() if path is None else Path(path)
    return gcs_config_from_dict(load_yaml(path), str(path), path.parent)


def load_signing_key(path: Path) -> bytes:
    """32-byte key from a file: raw bytes, or 64 hex digits (whitespace ignored)."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ConfigError(f"{path}: signing key cannot be read: {exc.strerror}") from None
    text = data.strip()
    if len(text) == 64:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (ValueError, UnicodeDecodeError):
            pass
    if len(data) == 32:
        return data
    raise ConfigError(f"{path}: signing key must be 32 bytes or 64 hex digits, got {len(data)} bytes")


# ----------------------------------------------------------------------------------
# Requests to the control loop
# ----------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class GcsRequest:
    """``kind``: ``"command"`` (``payload`` a commander request, ``token`` for :meth:`GcsLink.reply`),
    ``"params"`` (``payload`` the new ControllerParams), ``"mission"`` (``payload`` the
    accepted items, a list of MissionItem; ``[]`` = cleared), ``"set_current"`` (item seq)."""

    kind: str
    payload: Any
    token: Any = None


@dataclass(slots=True)
class _Peer:
    addr: tuple
    parser: Any
    last_rx: float
    sysid: int = 0
    compid: int = 0
    permanent: bool = False


@dataclass(slots=True)
class _Ep:
    cfg: Endpoint
    sock: socket.socket
    enc: Any
    peers: dict
    period: dict  # stream -> s (0: off)
    due: dict


# ----------------------------------------------------------------------------------
# The link
# ----------------------------------------------------------------------------------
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
        self._key = load_signing_key(cfg.signing_key) if cfg.signing_key is not None else None
        self.mission = MissionServer(cfg.system_id, cfg.component_id,
                                     validate=mission_validate if mission_validate is not None else (lambda items: None))
        self._snap: Snapshot | None = None
        self._requests: collections.deque = collections.deque()
        self._slot_params: GcsRequest | None = None
        self._slot_mission: GcsRequest | None = None
        self._out: collections.deque = collections.deque(maxlen=1024)
        self.offboard: tuple[OffboardSetpoint, float] | None = None
        #: called (on the link thread) when a request or an offboard setpoint is queued, so
        #: a consumer can sleep until there is something to take instead of polling
        self.on_request = None
        self._eps: list[_Ep] = []
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._param_queue: collections.deque = collections.deque()  # (ep, addr, index) to send
        self._tokens = 0
        self._budget = cfg.max_rx_frames_per_s
        self._budget_t = clock()
        self.error: BaseException | None = None
        self._c = collections.Counter()
        self._text_id = 0
        for i, ep in enumerate(cfg.endpoints):
            self._eps.append(self._open(ep, i))

    # -- sockets ---------------------------------------------------------------------
    def _open(self, ep: Endpoint, link_id: int) -> _Ep:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 18)
            try:
                sock.bind(ep.bind)
            except OSError as exc:
                if ep.kind == "udp" and ep.bind[1] != 0:
                    sock.bind((ep.bind[0], 0))  # PX4's fixed local port is taken: any port will do
                    self._c["bind_fallback"] += 1
                else:
                    raise OSError(exc.errno, f"GCS endpoint {ep.url}: cannot bind {ep.bind[0]}:{ep.bind[1]}: {exc.strerror}") from None
            sock.setblocking(False)
        except BaseException:
            sock.close()
            raise
        enc = mavlink.MAVLink(None, srcSystem=self.cfg.system_id, srcComponent=self.cfg.component_id)
        enc.robust_parsing = True
        if self._key is not None:
            enc.signing.secret_key = self._key
            enc.signing.sign_outgoing = True
            enc.signing.link_id = link_id & 0xFF
            enc.signing.timestamp = int((time.time() - _SIGNING_EPOCH) * 1e5)
        peers = {}
        if ep.remote is not None:
            peers[ep.remote] = self._new_peer(ep.remote, permanent=True)
        now = self._clock()
        rates = self.cfg.stream_rates_hz
        period = {n: (1.0 / rates[n] if rates.get(n, 0.0) > 0.0 else 0.0) for n in STREAMED}
        return _Ep(ep, sock, enc, peers, period, {n: now for n in STREAMED})

    def _new_peer(self, addr, permanent=False) -> _Peer:
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True
        if self._key is not None:
            parser.signing.secret_key = self._key
            parser.signing.timestamp = int((time.time() - _SIGNING_EPOCH) * 1e5)
            parser.signing.allow_unsigned_callback = lambda mav, msg_id: False
            check = parser.check_signature

            def check_keeping_timestamps(msgbuf, src_system, src_component, _check=check, _sig=parser.signing):
                # pymavlink records the stream timestamp before it checks the hash: a forged
                # frame with a future timestamp would lock the real ground station out.
                before = dict(_sig.stream_timestamps)
                ok = _check(msgbuf, src_system, src_component)
                if not ok:
                    _sig.stream_timestamps = before
                return ok

            parser.check_signature = check_keeping_timestamps
        return _Peer(addr, parser, self._clock(), permanent=permanent)

    def local_addresses(self) -> list[tuple[str, int]]:
        return [e.sock.getsockname() for e in self._eps]

    # -- life cycle ------------------------------------------------------------------
    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="gcs-link", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for e in self._eps:
            e.sock.close()

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.close()

    # -- control-loop side (cheap, never blocks) -------------------------------------
    def publish(self, snap: Snapshot) -> None:
        self._snap = snap

    def take_requests(self, max_n: int = 8) -> list[GcsRequest]:
        out = []
        for slot in ("_slot_mission", "_slot_params"):  # the newest of each, never dropped
            req = getattr(self, slot)
            if req is not None:
                setattr(self, slot, None)
                out.append(req)
        q = self._requests
        while q and len(out) < max_n:
            out.append(q.popleft())
        return out

    def reply(self, token, reply: Reply) -> None:
        self._out.append(("ack", token, reply))

    def post_events(self, events: list[CommanderEvent]) -> None:
        for e in events:
            self._out.append(("event", e))

    def stats(self) -> dict:
        c = dict(self._c)
        c["peers"] = sum(len(e.peers) for e in self._eps)
        c["mission"] = self.mission.stats()
        return c

    # -- thread ----------------------------------------------------------------------
    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                now = self._clock()
                wait = self._next_due(now) - now
                socks = [e.sock for e in self._eps]
                if not socks:
                    self._stop.wait(0.1)
                    continue
                ready, _, _ = select.select(socks, [], [], min(max(wait, 0.0), 0.01))
                for e in self._eps:
                    if e.sock in ready:
                        self._receive(e)
                now = self._clock()
                self._drain_out()
                self._stream(now)
                self._send_params()
                for m in self.mission.poll(now):
                    if tuple(m.dst) == (0, 0):
                        self._broadcast(m.msg)
                    else:
                        self._send_to(m.msg, m.dst)
                self._expire(now)
        except BaseException as exc:  # keep the control loop alive; the error is reported in stats
            self.error = exc
            self._c["thread_errors"] += 1

    def _next_due(self, now: float) -> float:
        nxt = now + 0.01
        for e in self._eps:
            for n, p in e.period.items():
                if p > 0.0 and e.due[n] < nxt:
                    nxt = e.due[n]
        return nxt

    def _expire(self, now: float) -> None:
        for e in self._eps:
            for a in [a for a, p in e.peers.items() if not p.permanent and now - p.last_rx > PEER_TIMEOUT_S]:
                del e.peers[a]

    # -- receiving -------------------------------------------------------------------
    def _receive(self, e: _Ep) -> None:
        for _ in range(256):
            try:
                data, addr = e.sock.recvfrom(4096)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # ICMP port unreachable of an earlier send, and the like
                self._c["rx_socket_errors"] += 1
                continue
            now = self._clock()
            self._budget = min(self.cfg.max_rx_frames_per_s,
                               self._budget + (now - self._budget_t) * self.cfg.max_rx_frames_per_s)
            self._budget_t = now
            if self._budget < 1.0:
                self._c["rx_dropped_rate"] += 1
                continue
            self._budget -= 1.0
            self._c["rx_datagrams"] += 1
            peer = e.peers.get(addr)
            fresh = peer is None
            if fresh:
                peer = self._new_peer(addr)
            sig = peer.parser.signing
            bad0, rej0 = sig.badsig_count, sig.reject_count
            try:
                msgs = peer.parser.parse_buffer(data) or []
            except Exception:  # pymavlink raises on some malformed input even when robust
                self._c["rx_bad"] += 1
                peer.parser.buf, peer.parser.buf_index = bytearray(), 0
                continue
            if peer.parser.buf_len():  # a frame cut short: UDP never brings its rest, so it must not eat the next datagram
                self._c["rx_bad"] += 1
                peer.parser.buf, peer.parser.buf_index = bytearray(), 0
            if self._key is not None:
                d_bad = sig.badsig_count - bad0
                d_unsigned = (sig.reject_count - rej0) - d_bad  # a bad signature is also a rejection
                if d_bad:
                    self._c["rx_bad_signature"] += d_bad
                if d_unsigned > 0:
                    self._c["rx_unsigned"] += d_unsigned
            good = False
            for m in msgs:
                if m.get_type() == "BAD_DATA":
                    if "signature" not in str(getattr(m, "reason", "")):  # signature failures are counted above
                        self._c["rx_bad"] += 1
                    continue
                good = True
                self._c["rx_frames"] += 1
                try:
                    self._handle(e, peer, m)
                except (ValueError, TypeError, OverflowError, KeyError, IndexError, AttributeError):
                    self._c["rx_invalid"] += 1
            if good:
                peer.last_rx = now
                if fresh:
                    e.peers[addr] = peer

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

    def _handle(self, e: _Ep, peer: _Peer, m) -> None:
        t = m.get_type()
        peer.sysid, peer.compid = m.get_srcSystem(), m.get_srcComponent()
        dst = (e, peer.addr, peer.sysid, peer.compid)
        if t == "HEARTBEAT":
            self._c["rx_heartbeats"] += 1
            return
        if t in ("COMMAND_LONG", "COMMAND_INT"):
            if not self._addressed(m):
                return
            self._command(dst, m)
            return
        if t.startswith("PARAM_"):
            if self._addressed(m):
                self._param(dst, m)
            return
        if t.startswith("MISSION_"):
            if self._addressed(m, comp=False):
                for o in self.mission.handle(m, self._clock(), (peer.sysid, peer.compid)):
                    if tuple(o.dst) == (0, 0):
                        self._broadcast(o.msg)
                    else:
                        self._send_one(e, peer.addr, o.msg)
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
                self._send_one(e, peer.addr, mavlink.MAVLink_timesync_message(now_ns, m.ts1))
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

    # -- commands --------------------------------------------------------------------
    def _ack(self, dst, command: int, result: int, text: str = "") -> None:
        e, addr, sysid, compid = dst
        self._send_one(e, addr, mavlink.MAVLink_command_ack_message(command, result, 0, 0, sysid, compid))
        self._c[f"ack_{result}"] += 1
        if text and result != mavlink.MAV_RESULT_ACCEPTED:
            self._statustext(text, "warning" if result == mavlink.MAV_RESULT_UNSUPPORTED else "critical", only=(e, addr))

    def _command(self, dst, m) -> None:
        cmd = int(m.command)
        if m.get_type() == "COMMAND_INT":
            x, y = (m.x * 1e-7, m.y * 1e-7) if m.frame in (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT,
                                                           mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                                           mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) else (m.x, m.y)
            p = (m.param1, m.param2, m.param3, m.param4, float(x), float(y), m.z)
        else:
            p = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        p = tuple(float(v) for v in p)
        if cmd in LINK_COMMANDS:
            self._link_command(dst, cmd, p)
            return
        req = translate(cmd, p, self.cfg.home.alt_m)
        if isinstance(req, tuple):
            self._ack(dst, cmd, req[0], req[1])
            return
        if not self._push(GcsRequest("command", req, (dst, cmd))):
            self._ack(dst, cmd, mavlink.MAV_RESULT_TEMPORARILY_REJECTED, "command queue full")

    def _link_command(self, dst, cmd: int, p: tuple) -> None:
        e, addr = dst[0], dst[1]
        ok, bad, unsup = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_UNSUPPORTED
        if cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._ack(dst, cmd, ok)
            self._send_one(e, addr, self._autopilot_version())
            return
        if cmd in (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, mavlink.MAV_CMD_REQUEST_MESSAGE):
            if not math.isfinite(p[0]):
                self._ack(dst, cmd, bad, "message id must be finite")
                return
            msg_id = int(p[0])
            name = next((n for n, i in _MSG_IDS.items() if i == msg_id), None)
            if cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
                if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
                    self._ack(dst, cmd, ok)
                    self._send_one(e, addr, self._autopilot_version())
                    return
                if msg_id == getattr(mavlink, "MAVLINK_MSG_ID_PROTOCOL_VERSION", None):  # not in pymavlink 2.4.50 common
                    self._ack(dst, cmd, ok)
                    self._send_one(e, addr, mavlink.MAVLink_protocol_version_message(200, 100, 200, b"\0" * 8, b"\0" * 8))
                    return
                if name is None:
                    self._ack(dst, cmd, unsup, f"REQUEST_MESSAGE: message {msg_id} not available")
                    return
                snap = self._snap
                msgs = build(name, snap, self.cfg.home) if snap is not None else ([heartbeat(None)] if name == "HEARTBEAT" else [])
                self._ack(dst, cmd, ok if msgs else mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
                for m in msgs:
                    self._send_one(e, addr, m)
                return
            if name is None:
                self._ack(dst, cmd, unsup, f"message {msg_id} is not streamed")
                return
            if cmd == mavlink.MAV_CMD_GET_MESSAGE_INTERVAL:
                per = e.period[name]
                self._ack(dst, cmd, ok)
                us = min(int(per * 1e6), 2**31 - 1) if per > 0 else -1
                self._send_one(e, addr, mavlink.MAVLink_message_interval_message(msg_id, us))
                return
            interval = p[1]
            if not math.isfinite(interval) or interval < -1:
                self._ack(dst, cmd, bad, f"SET_MESSAGE_INTERVAL: interval {interval!r} us invalid")
                return
            if interval == -1:
                e.period[name] = 0.0
            elif interval == 0:
                r = self.cfg.stream_rates_hz.get(name, 0.0)
                e.period[name] = 1.0 / r if r > 0 else 0.0
            else:
                # at most MAX_STREAM_HZ, at least one per hour: a hostile request cannot make us flood
                e.period[name] = min(max(interval * 1e-6, 1.0 / MAX_STREAM_HZ), 3600.0)
            e.due[name] = self._clock()
            self._ack(dst, cmd, ok)
            return
        if cmd == mavlink.MAV_CMD_GET_HOME_POSITION:
            snap = self._snap
            msgs = build("HOME_POSITION", snap, self.cfg.home) if snap is not None else []
            self._ack(dst, cmd, ok if msgs else mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
            for m in msgs:
                self._send_one(e, addr, m)
            return
        if cmd == mavlink.MAV_CMD_PREFLIGHT_STORAGE:
            action = int(p[0]) if math.isfinite(p[0]) else -1
            if action == 0:
                self._ack(dst, cmd, ok)  # read: the values are already those of the files
            elif action == 1:
                if self.cfg.params_overlay is None:
                    self._ack(dst, cmd, bad, "no params_overlay file configured")
                    return
                try:
                    from .params import save_overlay

                    save_overlay(self.params, self.cfg.params_overlay)
                except OSError as exc:
                    self._ack(dst, cmd, mavlink.MAV_RESULT_FAILED, f"saving parameters failed: {exc}")
                    return
                self._ack(dst, cmd, ok)
                self._statustext(f"Parameters saved to {self.cfg.params_overlay}", "info")
            else:
                self._ack(dst, cmd, bad, f"PREFLIGHT_STORAGE param1 {p[0]!r}: 0 (read) or 1 (write)")
            return
        self._ack(dst, cmd, unsup)

    def _autopilot_version(self):
        v = (VERSION[0] << 24) | (VERSION[1] << 16) | (VERSION[2] << 8) | 0xFF  # FIRMWARE_VERSION_TYPE_OFFICIAL
        return mavlink.MAVLink_autopilot_version_message(
            _CAPABILITIES, v, v, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0x7541_4D00 | self.cfg.system_id, [0] * 18)

    # -- parameters ------------------------------------------------------------------
    def _param_value(self, index: int):
        from .params import encode_value, wire_name

        st = self.params
        name = st.names()[index]
        ptype = st.ptype(name)
        mtype = mavlink.MAV_PARAM_TYPE_INT32 if ptype == "INT32" else mavlink.MAV_PARAM_TYPE_REAL32
        return mavlink.MAVLink_param_value_message(wire_name(name).encode("ascii"), encode_value(ptype, st.get(name)),
                                                   mtype, st.count, index)

    def _param(self, dst, m) -> None:
        from .params import decode_value, parse_wire_name

        e, addr = dst[0], dst[1]
        st = self.params
        t = m.get_type()
        if t == "PARAM_REQUEST_LIST":
            self._param_queue.extend((e, addr, i) for i in range(st.count))
            return
        if t == "PARAM_REQUEST_READ":
            if m.param_index >= 0:
                if m.param_index >= st.count:
                    self._c["param_unknown"] += 1
                    return
                self._send_one(e, addr, self._param_value(m.param_index))
                return
            try:
                name = parse_wire_name(m.param_id)
                idx = st.index(name)
            except (ValueError, KeyError):
                self._c["param_unknown"] += 1
                return
            self._send_one(e, addr, self._param_value(idx))
            return
        if t == "PARAM_SET":
            try:
                name = parse_wire_name(m.param_id)
                idx = st.index(name)
            except (ValueError, KeyError):
                self._c["param_unknown"] += 1
                self._statustext(f"PARAM_SET: unknown parameter {m.param_id!r}", "warning", only=(e, addr))
                return
            ptype = st.ptype(name)
            want = mavlink.MAV_PARAM_TYPE_INT32 if ptype == "INT32" else mavlink.MAV_PARAM_TYPE_REAL32
            msg = None
            if m.param_type != want:
                msg = f"{name}: type {m.param_type} sent, the parameter is {ptype}"
            else:
                value = decode_value(ptype, m.param_value)
                if ptype == "FLOAT" and math.isfinite(value):  # the float32's shortest decimal: 0.3, not 0.30000001
                    value = float(np.format_float_positional(np.float32(value), unique=True, trim="0"))
                ok, msg = st.set(name, value)
                if ok:
                    msg = None
                    self._push(GcsRequest("params", st.controller_params(), name))
            # Counted first (a client that saw the echo reads the counter), then the value now
            # in force (the old one on refusal) goes to the sender and all, then why.
            self._c["param_refused" if msg is not None else "param_set"] += 1
            self._broadcast(self._param_value(idx))
            if msg is not None:
                self._statustext(f"Parameter refused: {msg}", "warning", only=(e, addr))
            return
        self._c["rx_ignored"] += 1

    def _send_params(self) -> None:
        for _ in range(min(len(self._param_queue), 40)):
            e, addr, i = self._param_queue.popleft()
            self._send_one(e, addr, self._param_value(i))

    # -- offboard ----------------------------------------------------------------------
    def _offboard(self, m) -> None:
        if m.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
            self._c["offboard_rejected"] += 1
            return
        tm = int(m.type_mask)
        pos = None if tm & 0b111 else (m.x, m.y, m.z)
        vel = None if tm & 0b111000 else (m.vx, m.vy, m.vz)
        acc = None if tm & 0b111000000 or tm & 512 else (m.afx, m.afy, m.afz)
        yaw = None if tm & 1024 else m.yaw
        yaw_rate = None if tm & 2048 else m.yaw_rate
        vals = [v for v in (*(pos or ()), *(vel or ()), *(acc or ()), yaw, yaw_rate) if v is not None]
        if (pos is None and vel is None) or not all(math.isfinite(v) for v in vals) \
                or (pos is not None and max(abs(v) for v in pos) > 1e4) or (vel is not None and max(abs(v) for v in vel) > 20.0):
            self._c["offboard_rejected"] += 1
            return
        self._c["offboard_setpoints"] += 1
        self.offboard = (OffboardSetpoint(pos, vel, acc, yaw, yaw_rate), self._clock())
        if self.on_request is not None:
            self.on_request()

    # -- sending -----------------------------------------------------------------------
    def _send_one(self, e: _Ep, addr, msg) -> None:
        try:
            buf = msg.pack(e.enc)
        except Exception:  # a message we built wrongly: count, never kill the thread
            self._c["tx_encode_errors"] += 1
            return
        e.enc.seq = (e.enc.seq + 1) % 256
        try:
            e.sock.sendto(buf, addr)
            self._c["tx_frames"] += 1
        except OSError:
            self._c["tx_errors"] += 1

    def _send_to(self, msg, dst) -> None:
        """Send to the peer(s) with system/component ``dst`` (as the mission server answers)."""
        for e in self._eps:
            for p in list(e.peers.values()):
                if (p.sysid, p.compid) == tuple(dst):
                    self._send_one(e, p.addr, msg)

    def _broadcast(self, msg) -> None:
        for e in self._eps:
            for a in list(e.peers):
                self._send_one(e, a, msg)

    def _statustext(self, text: str, severity: str = "info", only=None) -> None:
        sev = _SEVERITY.get(severity, 6)
        raw = text.encode("utf-8", "replace")
        if len(raw) <= 50:
            chunks, text_id = [raw], 0
        else:  # MAVLink 2: a long text in chunks of 50 bytes with one id (QGC and MAVSDK join them)
            chunks = [raw[i:i + 50] for i in range(0, min(len(raw), 50 * 20), 50)]
            self._text_id = text_id = self._text_id % 65535 + 1
        for seq, chunk in enumerate(chunks):
            msg = mavlink.MAVLink_statustext_message(sev, chunk, text_id, seq)
            if only is not None:
                self._send_one(only[0], only[1], msg)
            else:
                self._broadcast(msg)

    def _drain_out(self) -> None:
        while self._out:
            item = self._out.popleft()
            if item[0] == "ack":
                _, (dst, cmd), reply = item
                self._ack(dst, cmd, mav_result(reply.result), reply.text)
            else:
                ev: CommanderEvent = item[1]
                if ev.kind == "statustext":
                    self._statustext(ev.text, ev.severity)
                elif ev.kind == "item_reached":
                    self._broadcast(mavlink.MAVLink_mission_item_reached_message(ev.seq))

    def _stream(self, now: float) -> None:
        snap = self._snap
        home = self.cfg.home
        for e in self._eps:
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
                        self._send_one(e, a, m)
