"""What both ends of the MAVLink vehicle link share: identities, the encoder's sequence,
the framer, counters, tlog and the current TCP stream (wire format: ``docs/links.md``).

PX4 SITL conventions: the PLANT listens (default ``127.0.0.1:4560``, as PX4's simulator
port, :mod:`~uam_fc.hal.mavlink_plant`) and the CONTROLLER connects
(:mod:`~uam_fc.hal.mavlink_vehicle`). The plant sends as system 1, component 200
(``MAV_COMP_ID_IMU``, what PX4's Gazebo bridge uses); the controller as system 1,
component 1 (``MAV_COMP_ID_AUTOPILOT1``). Each side accepts only MAVLink 2 frames whose
system id is the configured peer's.

Each endpoint does all I/O inside its own calls (non-blocking sockets and
``select.poll``); no background thread. Use each object from one thread.
"""

from __future__ import annotations

import contextlib
import socket
import struct

from pymavlink.dialects.v20 import common as mavlink2

from . import mavlink_codec as _codec
from .base import LinkCounters, LinkEncodeError, LinkError, LinkStats, seq_gap
from .mavlink_framer import MavlinkFramer
from .tcp_stream import TcpStream
from .tlog import TlogWriter

__all__ = [
    "DEFAULT_HOST",
    "DEFAULT_PORT",
    "PLANT_SYSID",
    "PLANT_COMPID",
    "FC_SYSID",
    "FC_COMPID",
    "MavlinkEndpoint",
]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 4560
PLANT_SYSID = 1
PLANT_COMPID = mavlink2.MAV_COMP_ID_IMU  # 200
FC_SYSID = 1
FC_COMPID = mavlink2.MAV_COMP_ID_AUTOPILOT1  # 1

_STX_V1 = _codec.STX_V1
_SEQ, _SYSID, _COMPID = _codec.V2_SEQ, _codec.V2_SYSID, _codec.V2_COMPID


class MavlinkEndpoint:
    """What both sides share: encoder, framer, counters, tlog, the current TCP stream."""

    def __init__(
        self,
        *,
        sysid: int,
        compid: int,
        peer_sysid: int,
        tlog_path,
        max_read_bytes: int,
        tx_buffer_bytes: int,
    ) -> None:
        for name, v in (("sysid", sysid), ("compid", compid), ("peer_sysid", peer_sysid)):
            if not (isinstance(v, int) and 0 <= v <= 255):
                raise ValueError(f"{name} must be an integer in [0, 255], got {v!r}")
        if max_read_bytes < 1 or tx_buffer_bytes < 300:
            raise ValueError("max_read_bytes must be >= 1 and tx_buffer_bytes >= 300")
        self._sysid, self._compid, self._seq = sysid, compid, 0
        self._peer_sysid = peer_sysid
        self._counters = LinkCounters()
        self._framer = MavlinkFramer(self._counters)
        self._max_read = int(max_read_bytes)
        self._tx_limit = int(tx_buffer_bytes)
        self._stream: TcpStream | None = None
        self._last_seq: dict[int, int] = {}  # peer component id -> last sequence number
        self._closed = False
        self._corked = False
        self._tlog = TlogWriter(tlog_path) if tlog_path is not None else None

    # -- shared helpers
    def stats(self) -> LinkStats:
        return self._counters.snapshot()

    @property
    def last_rx_monotonic_s(self) -> float | None:
        """``stats().last_rx_monotonic_s`` without building the snapshot (read every tick)."""
        return self._counters.last_rx_monotonic_s

    @property
    def connected(self) -> bool:
        return self._stream is not None

    def _pack(self, codec: _codec.WireCodec, values: tuple) -> bytes:
        try:
            frame = codec.encode(self._seq, self._sysid, self._compid, values)
        except (struct.error, OverflowError, TypeError, ValueError) as exc:
            raise LinkEncodeError(f"cannot encode {codec.name}: {exc}") from None
        self._seq = (self._seq + 1) & 0xFF
        return frame

    def _send_frame(self, frame: bytes) -> bool:
        if self._closed:
            raise LinkError("link is closed")
        if self._stream is None or not self._stream.queue(frame):
            self._counters.send_failed += 1
            return False
        self._counters.sent += 1
        if self._tlog is not None:
            self._tlog.write(frame)
            self._tlog.flush()
        if not self._corked:
            self._flush_stream()
        return True

    def _flush_stream(self) -> None:
        if self._stream is None:
            return
        try:
            self._stream.flush()
        except OSError:
            self._on_disconnect()

    @contextlib.contextmanager
    def batch(self):
        """Frames sent inside go out in one write at the end (one wake-up of the peer for,
        e.g., the ODOMETRY and HIL_SENSOR of one lockstep tick)."""
        self._corked = True
        try:
            yield self
        finally:
            self._corked = False
            self._flush_stream()

    def _receive(self, data: bytes) -> list:
        """Frame ``data``; return messages from the peer system that passed common checks."""
        out = []
        c = self._counters
        for msg, frame in self._framer.feed(data):
            if self._tlog is not None:
                self._tlog.write(frame)
            if frame[0] == _STX_V1:
                c.dropped_wrong_version += 1
                continue
            if frame[_SYSID] != self._peer_sysid:
                c.dropped_wrong_sysid += 1
                continue
            key = frame[_COMPID]
            c.lost += seq_gap(self._last_seq.get(key), frame[_SEQ], 256)
            self._last_seq[key] = frame[_SEQ]
            out.append(msg)
        if self._tlog is not None and data:
            self._tlog.flush()
        return out

    def _attach(self, sock: socket.socket) -> None:
        if self._stream is not None:
            self._stream.close()
        self._stream = TcpStream(sock, self._tx_limit, self._extra_poll_fds())
        self._framer.reset()
        self._last_seq.clear()
        self._counters.connects += 1

    def _extra_poll_fds(self) -> tuple[int, ...]:
        """Other fds a stream's waits must watch for input (the plant's listener)."""
        return ()

    def _on_disconnect(self) -> None:
        if self._stream is not None:
            self._stream.close()
            self._stream = None
        self._framer.reset()
        self._last_seq.clear()

    def _pump_stream(self, readable: set, writable: set) -> list:
        """Flush and read the current stream after a wait; returns accepted messages."""
        s = self._stream
        if s is None:
            return []
        if s.fd in writable and s.wants_write:
            try:
                s.flush()
            except OSError:
                self._on_disconnect()
                return []
        if s.fd not in readable:
            return []
        data, eof = s.recv_available(self._max_read)
        msgs = self._receive(data) if data else []
        if eof:
            self._on_disconnect()
        return msgs

    def close(self) -> None:
        self._closed = True
        self._on_disconnect()
        if self._tlog is not None:
            self._tlog.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
