"""The link's UDP side: sockets, the peers on them, MAVLink 2 signing, the receive budget, sending.

:class:`UdpPeers` opens one non-blocking socket per configured
:class:`~uam_fc.gcs.config.Endpoint` and keeps, per endpoint, the peers it talks to: the
configured remote (permanent) and whoever sent a valid frame in the last
:data:`PEER_TIMEOUT_S`. Each peer has its own parser, so a frame cut short by one peer
cannot spoil another's. With a signing key every outgoing frame is signed and an incoming
frame must carry a valid signature; a forged frame cannot move the peer's signing timestamp.
:class:`RxBudget` (a token bucket, as PX4's ``TokenBucketRateLimiter``) caps the datagrams
parsed per second: the excess is read, dropped and counted. Every count goes into the
``collections.Counter`` the link passes in (:meth:`~uam_fc.gcs.link.GcsLink.stats`).

What a frame means is not decided here: :meth:`UdpPeers.receive` hands each valid message to
the link's dispatcher with its :class:`Sender`.
"""

from __future__ import annotations

import collections
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from .config import Endpoint, GcsConfig, load_signing_key

__all__ = ["PEER_TIMEOUT_S", "Peer", "UdpEndpoint", "Sender", "RxBudget", "UdpPeers"]

PEER_TIMEOUT_S = 10.0
_SEVERITY = {"emergency": 0, "alert": 1, "critical": 2, "error": 3, "warning": 4, "notice": 5, "info": 6, "debug": 7}
_SIGNING_EPOCH = 1420070400  # 2015-01-01, MAVLink signing timestamps count 10 us from it
_STATUSTEXT_BYTES = 50  # STATUSTEXT.text
_STATUSTEXT_MAX_CHUNKS = 20


@dataclass(slots=True)
class Peer:
    """A MAVLink system we talk to on one endpoint. ``last_rx``: clock time (s) of its last
    valid frame; ``sysid``/``compid``: the ids it last sent from."""

    addr: tuple
    parser: Any
    last_rx: float
    sysid: int = 0
    compid: int = 0
    permanent: bool = False


@dataclass(slots=True)
class UdpEndpoint:
    """One open endpoint. ``peers``: address -> :class:`Peer`. ``period`` and ``due``: the
    link's stream schedule on this endpoint (stream name -> period s, 0 off; -> next due
    clock time s), kept here because SET_MESSAGE_INTERVAL changes it per endpoint."""

    cfg: Endpoint
    sock: socket.socket
    enc: Any
    peers: dict
    period: dict = field(default_factory=dict)
    due: dict = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Sender:
    """Who sent a frame: where to answer (``endpoint``, ``addr``) and its system/component ids."""

    endpoint: UdpEndpoint
    addr: tuple
    sysid: int
    compid: int


class RxBudget:
    """Token bucket: at most ``rate_per_s`` datagrams a second, bursts of up to ``rate_per_s``
    (the bucket starts full at ``now_s``)."""

    __slots__ = ("rate_per_s", "tokens", "t_s")

    def __init__(self, rate_per_s: float, now_s: float) -> None:
        self.rate_per_s = rate_per_s
        self.tokens = rate_per_s
        self.t_s = now_s

    def take(self, now_s: float) -> bool:
        """Spend one token at clock time ``now_s``; False (nothing spent) when the bucket is empty."""
        self.tokens = min(self.rate_per_s, self.tokens + (now_s - self.t_s) * self.rate_per_s)
        self.t_s = now_s
        if self.tokens < 1.0:
            return False
        self.tokens -= 1.0
        return True


class UdpPeers:
    """See the module docstring. ``counters``: where every count goes; ``clock``: wall clock
    (s) for peer expiry and the budget. Raises ConfigError (key file) or OSError (bind)."""

    def __init__(self, cfg: GcsConfig, counters: collections.Counter, clock: Callable[[], float]) -> None:
        self.cfg = cfg
        self._c = counters
        self._clock = clock
        self._key = load_signing_key(cfg.signing_key) if cfg.signing_key is not None else None
        self._budget = RxBudget(cfg.max_rx_frames_per_s, clock())
        self._text_id = 0
        self.endpoints: list[UdpEndpoint] = []
        for i, ep in enumerate(cfg.endpoints):
            self.endpoints.append(self._open(ep, i))

    # -- sockets and peers -------------------------------------------------------------
    def _open(self, ep: Endpoint, link_id: int) -> UdpEndpoint:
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
                    raise OSError(
                        exc.errno, f"GCS endpoint {ep.url}: cannot bind {ep.bind[0]}:{ep.bind[1]}: {exc.strerror}"
                    ) from None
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
        return UdpEndpoint(ep, sock, enc, peers)

    def _new_peer(self, addr, permanent=False) -> Peer:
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
        return Peer(addr, parser, self._clock(), permanent=permanent)

    def local_addresses(self) -> list[tuple[str, int]]:
        return [e.sock.getsockname() for e in self.endpoints]

    def peer_count(self) -> int:
        return sum(len(e.peers) for e in self.endpoints)

    def expire(self, now: float) -> None:
        """Forget the peers (not the configured remotes) silent for over :data:`PEER_TIMEOUT_S`."""
        for e in self.endpoints:
            for a in [a for a, p in e.peers.items() if not p.permanent and now - p.last_rx > PEER_TIMEOUT_S]:
                del e.peers[a]

    def close(self) -> None:
        for e in self.endpoints:
            e.sock.close()

    # -- receiving -------------------------------------------------------------------
    def receive(self, e: UdpEndpoint, handle: Callable[[Sender, Any], None]) -> None:
        """Read what is waiting on ``e`` (at most 256 datagrams) and pass each valid message
        to ``handle``; a datagram with a valid frame makes (or keeps) its sender a peer. A
        ``handle`` raising ValueError, TypeError, OverflowError, KeyError, IndexError or
        AttributeError (a field it could not use) is counted ``rx_invalid``."""
        for _ in range(256):
            try:
                data, addr = e.sock.recvfrom(4096)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # ICMP port unreachable of an earlier send, and the like
                self._c["rx_socket_errors"] += 1
                continue
            now = self._clock()
            if not self._budget.take(now):
                self._c["rx_dropped_rate"] += 1
                continue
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
            if (
                peer.parser.buf_len()
            ):  # a frame cut short: UDP never brings its rest, so it must not eat the next datagram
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
                peer.sysid, peer.compid = m.get_srcSystem(), m.get_srcComponent()
                try:
                    handle(Sender(e, peer.addr, peer.sysid, peer.compid), m)
                except (ValueError, TypeError, OverflowError, KeyError, IndexError, AttributeError):
                    self._c["rx_invalid"] += 1
            if good:
                peer.last_rx = now
                if fresh:
                    e.peers[addr] = peer

    # -- sending -----------------------------------------------------------------------
    def send_one(self, e: UdpEndpoint, addr, msg) -> None:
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

    def reply(self, to: Sender, msg) -> None:
        self.send_one(to.endpoint, to.addr, msg)

    def send_to(self, msg, dst) -> None:
        """Send to the peer(s) with system/component ``dst`` (as the mission server answers)."""
        for e in self.endpoints:
            for p in list(e.peers.values()):
                if (p.sysid, p.compid) == tuple(dst):
                    self.send_one(e, p.addr, msg)

    def broadcast(self, msg) -> None:
        for e in self.endpoints:
            for a in list(e.peers):
                self.send_one(e, a, msg)

    def statustext(self, text: str, severity: str = "info", only: Sender | None = None) -> None:
        """STATUSTEXT to every peer, or ``only`` to one. ``severity``: a MAV_SEVERITY name in
        lower case (unknown: info)."""
        sev = _SEVERITY.get(severity, 6)
        raw = text.encode("utf-8", "replace")
        n = _STATUSTEXT_BYTES
        if len(raw) <= n:
            chunks, text_id = [raw], 0
        else:  # MAVLink 2: a long text in chunks of 50 bytes with one id (QGC and MAVSDK join them)
            chunks = [raw[i : i + n] for i in range(0, min(len(raw), n * _STATUSTEXT_MAX_CHUNKS), n)]
            self._text_id = text_id = self._text_id % 65535 + 1
        for seq, chunk in enumerate(chunks):
            msg = mavlink.MAVLink_statustext_message(sev, chunk, text_id, seq)
            if only is not None:
                self.reply(only, msg)
            else:
                self.broadcast(msg)
