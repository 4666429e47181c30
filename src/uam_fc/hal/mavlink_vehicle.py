"""MAVLink 2 vehicle link over TCP, PX4 SITL style (wire format: ``docs/links.md``).

The PLANT listens (default ``127.0.0.1:4560``, as PX4's simulator port) and the
CONTROLLER connects, reconnecting with bounded exponential backoff.

* plant -> controller: ``HIL_SENSOR`` (IMU, body FRD) and ``ODOMETRY`` (pose in
  ``MAV_FRAME_LOCAL_NED``, velocity in the child frame ``MAV_FRAME_BODY_FRD`` as the
  MAVLink definition prescribes: ``child_frame_id`` is the frame of the twist);
* controller -> plant: ``HIL_ACTUATOR_CONTROLS`` (motors 0..3 in [0, 1],
  ``MAV_MODE_FLAG_SAFETY_ARMED`` when armed, ``HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP``).

``time_usec`` carries the sample time ``t_s`` in integer microseconds. This module is the
only place that knows MAVLink field names, units and frames; callers see
:mod:`uam_fc.messages` only.

System ids (PX4 SITL convention): the plant sends as system 1, component 200
(``MAV_COMP_ID_IMU``, what PX4's Gazebo bridge uses); the controller as system 1,
component 1 (``MAV_COMP_ID_AUTOPILOT1``). Each side accepts only frames whose system id
is the configured peer's.

Framing is ours, not pymavlink's ``parse_char``: pymavlink discards a whole declared
frame length after a bad CRC, so a stray ``0xFD`` in garbage can swallow the valid frames
that follow (and in lockstep stall until more bytes arrive). Our framer tries every
start byte, CRC-checks each candidate and, when a candidate is incomplete, looks ahead
for a complete valid frame after it. Frames of messages outside the ``common`` dialect
cannot be CRC-checked and are discarded as noise. The three messages of a lockstep tick
are encoded and decoded by :mod:`uam_fc.hal.mavlink_codec` (one ``struct`` call a frame,
layouts from pymavlink's dialect); every other frame goes through pymavlink's ``decode``.

Both classes do all I/O inside their own calls (non-blocking sockets and ``select.poll``);
no background thread. Use each object from one thread.
"""

from __future__ import annotations

import errno
import contextlib
import math
import select
import socket
import struct
import time
from collections import deque

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from ..geometry import quat_rotate, quat_rotate_inv
from . import mavlink_codec as _codec
from ..messages import ActuatorCommand, ImuSample, VehicleState
from .base import (
    QUAT_NORM_TOLERANCE,
    LinkCounters,
    LinkEncodeError,
    LinkError,
    LinkStats,
    VehicleMessage,
    check_floats,
    check_motors,
    check_time,
    check_unit_quat,
    seq_gap,
)

__all__ = [
    "DEFAULT_HOST",
    "DEFAULT_PORT",
    "PLANT_SYSID",
    "PLANT_COMPID",
    "FC_SYSID",
    "FC_COMPID",
    "HIL_SENSOR_IMU_FIELDS",
    "MavlinkVehicleLink",
    "MavlinkPlantVehicleLink",
    "TlogWriter",
]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 4560
PLANT_SYSID = 1
PLANT_COMPID = mavlink2.MAV_COMP_ID_IMU  # 200
FC_SYSID = 1
FC_COMPID = mavlink2.MAV_COMP_ID_AUTOPILOT1  # 1

#: fields_updated bits of the accelerometer and gyro (bits 0..5); mag, baro, temperature
#: are not simulated, sent as zeros with their bits cleared.
HIL_SENSOR_IMU_FIELDS = (
    mavlink2.HIL_SENSOR_UPDATED_XACC
    | mavlink2.HIL_SENSOR_UPDATED_YACC
    | mavlink2.HIL_SENSOR_UPDATED_ZACC
    | mavlink2.HIL_SENSOR_UPDATED_XGYRO
    | mavlink2.HIL_SENSOR_UPDATED_YGYRO
    | mavlink2.HIL_SENSOR_UPDATED_ZGYRO
)

_STX_V2 = mavlink2.PROTOCOL_MARKER_V2  # 0xFD
_STX_V1 = mavlink2.PROTOCOL_MARKER_V1  # 0xFE
_HEADER_V2 = 10
_HEADER_V1 = 6
_CRC_LEN = 2
_SIGNATURE_LEN = mavlink2.MAVLINK_SIGNATURE_BLOCK_LEN  # 13
_IFLAG_SIGNED = mavlink2.MAVLINK_IFLAG_SIGNED

_MSG_HIL_SENSOR = mavlink2.MAVLINK_MSG_ID_HIL_SENSOR  # 107
_MSG_ODOMETRY = mavlink2.MAVLINK_MSG_ID_ODOMETRY  # 331
_MSG_HIL_ACTUATOR_CONTROLS = mavlink2.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS  # 93
_FAST_CODECS = _codec.CODECS
_HIL_SENSOR, _ODOMETRY, _HIL_ACT = _codec.HIL_SENSOR, _codec.ODOMETRY, _codec.HIL_ACTUATOR_CONTROLS


def _require_layout(cls, names: tuple[str, ...]) -> None:
    """The value tuples below are built and read by position: check the dialect's wire
    order once, at import, instead of trusting it silently."""
    if tuple(cls.ordered_fieldnames) != names:
        raise RuntimeError(f"pymavlink's {cls.msgname} wire order changed: {cls.ordered_fieldnames}")


_require_layout(mavlink2.MAVLink_hil_sensor_message, (
    "time_usec", "xacc", "yacc", "zacc", "xgyro", "ygyro", "zgyro", "xmag", "ymag", "zmag", "abs_pressure",
    "diff_pressure", "pressure_alt", "temperature", "fields_updated", "id"))  # fmt: skip
_require_layout(mavlink2.MAVLink_odometry_message, (
    "time_usec", "x", "y", "z", "q", "vx", "vy", "vz", "rollspeed", "pitchspeed", "yawspeed", "pose_covariance",
    "velocity_covariance", "frame_id", "child_frame_id", "reset_counter", "estimator_type", "quality"))  # fmt: skip
_require_layout(mavlink2.MAVLink_hil_actuator_controls_message, ("time_usec", "flags", "controls", "mode"))

_UINT64_MAX_S = (2**64 - 1) * 1e-6
_NAN42 = (math.nan,) * 42  # ODOMETRY's two covariances: unknown
_ZEROS12 = (0.0,) * 12  # HIL_ACTUATOR_CONTROLS' unused controls


def _time_usec(t_s: float) -> int:
    if t_s > _UINT64_MAX_S:
        raise LinkEncodeError(f"t_s={t_s!r} does not fit MAVLink's uint64 time_usec")
    return int(round(t_s * 1e6))


def _all_finite(vals) -> bool:
    for v in vals:
        if not math.isfinite(v):
            return False
    return True


class TlogWriter:
    """Writes MAVLink frames in the ``.tlog`` format: each frame prefixed with its capture
    time as an 8-byte big-endian count of microseconds since the UNIX epoch.

    The stamps come from ``time.monotonic_ns()`` offset by one wall-clock reading taken
    at open, so they never run backwards within a file and still read as dates in
    MAVProxy / ``mavlogdump.py``. Flushed at most every ``FLUSH_PERIOD_S`` (and at close), so a
    crash loses at most that much and a lockstep tick costs no write system call.
    """

    def __init__(self, path) -> None:
        try:
            self._f = open(path, "wb")
        except OSError as exc:
            raise LinkError(f"cannot open tlog {path!s}: {exc}") from None
        self.path = path
        self._offset_ns = time.time_ns() - time.monotonic_ns()
        self._pack = struct.Struct(">Q").pack
        self._flushed = -math.inf  # the first batch is written at once

    def write(self, frame: bytes) -> None:
        self._f.write(self._pack((time.monotonic_ns() + self._offset_ns) // 1000) + frame)

    FLUSH_PERIOD_S = 0.5

    def flush(self) -> None:
        now = time.monotonic()
        if now - self._flushed >= self.FLUSH_PERIOD_S:
            self._f.flush()
            self._flushed = now

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()


class _Framer:
    """Splits a byte stream into CRC-checked MAVLink frames, counting what it discards."""

    def __init__(self, counters: LinkCounters) -> None:
        self._buf = bytearray()
        self._decoder = mavlink2.MAVLink(None)
        self._c = counters
        self._in_garbage = False

    def reset(self) -> None:
        self._buf = bytearray()
        self._in_garbage = False

    def _discard(self, n: int) -> None:
        self._c.bytes_discarded += n
        if not self._in_garbage:
            self._c.dropped_malformed += 1
            self._in_garbage = True

    @staticmethod
    def _frame_len(buf: bytearray, pos: int, n: int) -> int | None:
        """Declared length of the frame starting at ``pos``; None if its header is not in
        yet; 0 if the header is impossible (unknown incompatibility flags)."""
        if buf[pos] == _STX_V2:
            if n - pos < _HEADER_V2:
                return None
            incompat = buf[pos + 2]
            if incompat & ~_IFLAG_SIGNED:
                return 0
            sig = _SIGNATURE_LEN if incompat & _IFLAG_SIGNED else 0
            return _HEADER_V2 + buf[pos + 1] + _CRC_LEN + sig
        if n - pos < _HEADER_V1:
            return None
        return _HEADER_V1 + buf[pos + 1] + _CRC_LEN

    def _decode(self, buf: bytearray, pos: int, flen: int):
        if buf[pos] == _STX_V2:
            codec = _FAST_CODECS.get(buf[pos + 7] | (buf[pos + 8] << 8) | (buf[pos + 9] << 16))
            if codec is not None:
                return codec.decode(buf, pos, flen)
        try:
            msg = self._decoder.decode(bytearray(buf[pos : pos + flen]))
        except Exception:  # MAVError (CRC, length) or anything pymavlink raises on junk
            return None
        if isinstance(msg, (mavlink2.MAVLink_unknown, mavlink2.MAVLink_bad_data)):
            return None
        return msg

    def _next_stx(self, buf: bytearray, start: int, n: int) -> int:
        a = buf.find(_STX_V2, start)
        b = buf.find(_STX_V1, start)
        if a < 0:
            return b if b >= 0 else n
        return a if b < 0 else min(a, b)

    def _lookahead(self, buf: bytearray, start: int, n: int) -> int | None:
        """Start of the first complete, valid frame at or after ``start``, if any."""
        j = self._next_stx(buf, start, n)
        while j < n:
            flen = self._frame_len(buf, j, n)
            if flen is None:
                return None
            if flen and j + flen <= n and self._decode(buf, j, flen) is not None:
                return j
            j = self._next_stx(buf, j + 1, n)
        return None

    def feed(self, data: bytes) -> list[tuple[object, bytes]]:
        """Add received bytes; return the (message, raw frame) pairs completed by them."""
        buf = self._buf
        buf += data
        n = len(buf)
        pos = 0
        out = []
        while pos < n:
            b = buf[pos]
            if b != _STX_V2 and b != _STX_V1:
                j = self._next_stx(buf, pos, n)
                self._discard(j - pos)
                pos = j
                continue
            flen = self._frame_len(buf, pos, n)
            if flen is None:
                break
            if flen == 0:
                self._discard(1)
                pos += 1
                continue
            if pos + flen > n:
                j = self._lookahead(buf, pos + 1, n)
                if j is None:
                    break  # wait for the rest of this frame
                self._discard(j - pos)
                pos = j
                continue
            msg = self._decode(buf, pos, flen)
            if msg is None:
                self._discard(1)  # not a frame here: resynchronise on the next byte
                pos += 1
                continue
            out.append((msg, bytes(buf[pos : pos + flen])))
            self._in_garbage = False
            pos += flen
        del buf[:pos]
        return out


_POLL_READABLE = select.POLLIN | select.POLLHUP | select.POLLERR
_POLL_WRITABLE = select.POLLOUT | select.POLLERR


def _wait_io(rsocks, wsocks, timeout_s: float) -> tuple[set, set]:
    """``select.poll`` on sockets (no FD_SETSIZE limit); returns readable, writable fds."""
    masks: dict[int, int] = {}
    for s in rsocks:
        masks[s.fileno()] = select.POLLIN
    for s in wsocks:
        masks[s.fileno()] = masks.get(s.fileno(), 0) | select.POLLOUT
    p = select.poll()
    for fd, mask in masks.items():
        p.register(fd, mask)
    return _poll_events(p, timeout_s)


def _poll_events(p: select.poll, timeout_s: float) -> tuple[set, set]:
    """Wait on ``p`` up to ``timeout_s`` (rounded up to whole ms); readable, writable fds."""
    ms = 0 if timeout_s <= 0.0 else max(1, math.ceil(timeout_s * 1000.0))
    readable, writable = set(), set()
    for fd, ev in p.poll(ms):
        if ev & _POLL_READABLE:
            readable.add(fd)
        if ev & _POLL_WRITABLE:
            writable.add(fd)
    return readable, writable


class _TcpStream:
    """A connected non-blocking TCP socket with a bounded transmit buffer.

    It keeps one ``select.poll`` object for its life (its own fd, plus ``extra_fds`` for
    reading, e.g. the plant's listener), re-registered only when the wish to write
    changes: a lockstep tick waits on it twice, and building a poll set each time showed.
    """

    def __init__(self, sock: socket.socket, tx_limit: int, extra_fds: tuple[int, ...] = ()) -> None:
        self.sock = sock
        self.fd = sock.fileno()
        self._tx = bytearray()
        self._tx_limit = tx_limit
        self._poller = select.poll()
        self._poller.register(self.fd, select.POLLIN)
        for fd in extra_fds:
            self._poller.register(fd, select.POLLIN)
        self._polled_write = False

    def wait(self, timeout_s: float) -> tuple[set, set]:
        """Wait up to ``timeout_s`` for input (and output room when data is queued);
        returns the readable and writable fds, as :func:`_wait_io`."""
        want_write = bool(self._tx)
        if want_write != self._polled_write:
            self._poller.modify(self.fd, select.POLLIN | select.POLLOUT if want_write else select.POLLIN)
            self._polled_write = want_write
        return _poll_events(self._poller, timeout_s)

    @property
    def wants_write(self) -> bool:
        return bool(self._tx)

    def queue(self, frame: bytes) -> bool:
        if len(self._tx) + len(frame) > self._tx_limit:
            return False
        self._tx += frame
        return True

    def flush(self) -> None:
        """Send what the kernel accepts now; raises OSError if the connection broke."""
        while self._tx:
            try:
                n = self.sock.send(self._tx)
            except (BlockingIOError, InterruptedError):
                return
            del self._tx[:n]

    def recv_available(self, max_bytes: int) -> tuple[bytes, bool]:
        """Bytes readable now (up to ``max_bytes``) and whether the peer closed. Called after
        poll said readable: one ``recv`` usually takes all; only a full read tries again."""
        chunks = []
        total = 0
        while total < max_bytes:
            want = min(65536, max_bytes - total)
            try:
                data = self.sock.recv(want)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                return b"".join(chunks), True
            if not data:
                return b"".join(chunks), True
            chunks.append(data)
            total += len(data)
            if len(data) < want:
                break  # drained; what arrives meanwhile is read after the next poll
        return chunks[0] if len(chunks) == 1 else b"".join(chunks), False

    def close(self) -> None:
        try:
            self.sock.close()
        except OSError:
            pass


def _configure(sock: socket.socket) -> None:
    sock.setblocking(False)
    # Lockstep exchanges one small frame per step: Nagle plus delayed ACKs would add ~40 ms.
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)


class _MavlinkEndpoint:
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
        self._framer = _Framer(self._counters)
        self._max_read = int(max_read_bytes)
        self._tx_limit = int(tx_buffer_bytes)
        self._stream: _TcpStream | None = None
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
            # MAVLink 2 header: seq, sysid, compid at bytes 4, 5, 6
            if frame[5] != self._peer_sysid:
                c.dropped_wrong_sysid += 1
                continue
            key = frame[6]
            c.lost += seq_gap(self._last_seq.get(key), frame[4], 256)
            self._last_seq[key] = frame[4]
            out.append(msg)
        if self._tlog is not None and data:
            self._tlog.flush()
        return out

    def _attach(self, sock: socket.socket) -> None:
        if self._stream is not None:
            self._stream.close()
        self._stream = _TcpStream(sock, self._tx_limit, self._extra_poll_fds())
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


class MavlinkVehicleLink(_MavlinkEndpoint):
    """Controller side: connects to the plant, yields VehicleState/ImuSample, sends motors.

    Args:
        host, port: the plant's listening address (default 127.0.0.1:4560).
        sysid, compid: our MAVLink identity (default 1 / 1, MAV_COMP_ID_AUTOPILOT1).
        plant_sysid: frames from any other system id are dropped (default 1).
        lockstep: set ``HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP`` in every command.
        tlog_path: if given, every received and sent frame is written there (.tlog).
        backoff_initial_s, backoff_max_s: reconnect delays, doubling after each failure.
        connect_timeout_s: give up a pending connect after this long.
        max_read_bytes: at most this much is read per :meth:`poll` (bounds a tick; the
            rest waits in the kernel).

    Connection attempts and reads happen inside :meth:`poll` and :meth:`send_actuators`,
    never blocking longer than the ``timeout_s`` given to :meth:`poll`.
    """

    def __init__(
        self,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        *,
        sysid: int = FC_SYSID,
        compid: int = FC_COMPID,
        plant_sysid: int = PLANT_SYSID,
        lockstep: bool = True,
        tlog_path=None,
        backoff_initial_s: float = 0.05,
        backoff_max_s: float = 1.0,
        connect_timeout_s: float = 1.0,
        max_read_bytes: int = 1 << 16,
        tx_buffer_bytes: int = 1 << 16,
    ) -> None:
        if not (0 < backoff_initial_s <= backoff_max_s):
            raise ValueError("need 0 < backoff_initial_s <= backoff_max_s")
        try:
            info = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
        except (OSError, UnicodeError) as exc:
            raise LinkError(f"cannot resolve {host}:{port}: {exc}") from None
        super().__init__(
            sysid=sysid,
            compid=compid,
            peer_sysid=plant_sysid,
            tlog_path=tlog_path,
            max_read_bytes=max_read_bytes,
            tx_buffer_bytes=tx_buffer_bytes,
        )
        self._family, self._addr = info[0], info[4]
        self._flags = mavlink2.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP if lockstep else 0
        self._backoff0 = float(backoff_initial_s)
        self._backoff_max = float(backoff_max_s)
        self._backoff = self._backoff0
        self._connect_timeout = float(connect_timeout_s)
        self._pending_sock: socket.socket | None = None
        self._pending_since = 0.0
        self._next_attempt = 0.0
        self._reset_counter: int | None = None

    @property
    def address(self) -> tuple:
        return self._addr

    @property
    def reset_counter(self) -> int | None:
        """Last ODOMETRY ``reset_counter`` seen (None before the first): a change means the
        plant reset its state and estimators should reset too."""
        return self._reset_counter

    # -- connection state machine
    def _start_connect(self, now: float) -> None:
        try:
            sock = socket.socket(self._family, socket.SOCK_STREAM)
        except OSError:  # out of descriptors: try again later
            self._schedule_retry(now)
            return
        try:
            _configure(sock)
            err = sock.connect_ex(self._addr)
        except OSError as exc:
            err = exc.errno or errno.ECONNREFUSED
        if err == 0:
            self._connected(sock)
        elif err in (errno.EINPROGRESS, errno.EWOULDBLOCK, errno.EALREADY, errno.EAGAIN):
            self._pending_sock = sock
            self._pending_since = now
        else:
            sock.close()
            self._schedule_retry(now)

    def _schedule_retry(self, now: float) -> None:
        self._next_attempt = now + self._backoff
        self._backoff = min(2.0 * self._backoff, self._backoff_max)

    def _connected(self, sock: socket.socket) -> None:
        self._pending_sock = None
        self._backoff = self._backoff0
        self._attach(sock)

    def _on_disconnect(self) -> None:
        was = self._stream is not None
        super()._on_disconnect()
        if was:
            self._next_attempt = time.monotonic() + self._backoff0

    def close(self) -> None:
        if self._pending_sock is not None:
            self._pending_sock.close()
            self._pending_sock = None
        super().close()

    def _service(self, wait_s: float) -> list:
        """One round of I/O, waiting at most ``wait_s``; returns accepted MAVLink messages."""
        now = time.monotonic()
        if self._stream is None and self._pending_sock is None:
            if now < self._next_attempt:
                if wait_s > 0.0:
                    time.sleep(min(wait_s, self._next_attempt - now))
                return []
            self._start_connect(now)
            return []
        if self._pending_sock is not None:
            sock = self._pending_sock
            _, w = _wait_io((), (sock,), wait_s)
            if sock.fileno() in w:
                err = sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
                if err == 0:
                    self._connected(sock)
                    return []
                sock.close()
                self._pending_sock = None
                self._schedule_retry(time.monotonic())
            elif time.monotonic() - self._pending_since > self._connect_timeout:
                sock.close()
                self._pending_sock = None
                self._schedule_retry(time.monotonic())
            return []
        r, w = self._stream.wait(wait_s)
        return self._pump_stream(r, w)

    # -- VehicleLink API
    def poll(self, timeout_s: float = 0.0) -> list[VehicleMessage]:
        """VehicleState / ImuSample received since the last call, in arrival order.

        Waits up to ``timeout_s`` for the first message if none is ready; also drives
        (re)connection. Never raises on bad input: it is dropped and counted.
        """
        if self._closed:
            return []
        timeout_s = max(0.0, timeout_s)
        deadline = time.monotonic() + timeout_s
        out: list[VehicleMessage] = []
        wait = timeout_s  # poll returns at once when data is there already
        while True:
            for msg in self._service(wait):
                try:
                    m = self._convert(msg)
                except Exception:  # a field pymavlink decoded into something unusable
                    self._counters.dropped_malformed += 1
                    continue
                if m is not None:
                    out.append(m)
            remaining = deadline - time.monotonic()
            if out or remaining <= 0.0:
                return out
            wait = remaining

    def _convert(self, msg) -> VehicleMessage | None:
        c = self._counters
        mid = msg.get_msgId()
        if mid == _MSG_HIL_SENSOR:
            # time_usec, xacc, yacc, zacc, xgyro, ygyro, zgyro, ..., fields_updated, id
            v = msg.values
            vals = v[1:7]
            if not _all_finite(vals):
                c.dropped_nonfinite += 1
                return None
            if v[14] & HIL_SENSOR_IMU_FIELDS != HIL_SENSOR_IMU_FIELDS:
                c.dropped_invalid += 1
                return None
            t_s = v[0] * 1e-6
            c.accept(t_s)
            return ImuSample(
                t_s=t_s,
                omega_frd=np.array(vals[3:]),
                specific_force_frd=np.array(vals[:3]),
            )
        if mid == _MSG_ODOMETRY:
            # time_usec, x, y, z, q[4], vx, vy, vz, rollspeed, pitchspeed, yawspeed,
            # 42 covariances, frame_id, child_frame_id, reset_counter, estimator_type, quality
            v = msg.values
            vals = v[1:14]
            if not _all_finite(vals):
                c.dropped_nonfinite += 1
                return None
            qw, qx, qy, qz = vals[3:7]
            n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            child = v[57]
            if (
                v[56] != mavlink2.MAV_FRAME_LOCAL_NED
                or child not in (mavlink2.MAV_FRAME_BODY_FRD, mavlink2.MAV_FRAME_LOCAL_NED)
                or abs(n - 1.0) > QUAT_NORM_TOLERANCE
            ):
                c.dropped_invalid += 1
                return None
            q_wxyz = np.array((qw / n, qx / n, qy / n, qz / n))
            vel = vals[7:10]
            if child == mavlink2.MAV_FRAME_BODY_FRD:
                v_ned = quat_rotate(q_wxyz, vel)
            else:
                v_ned = np.array(vel)
            self._reset_counter = v[58]
            t_s = v[0] * 1e-6
            c.accept(t_s)
            return VehicleState(
                t_s=t_s,
                p_ned=np.array(vals[0:3]),
                v_ned=v_ned,
                q_wxyz=q_wxyz,
                omega_frd=np.array(vals[10:13]),
            )
        c.ignored += 1
        return None

    def send_actuators(self, cmd: ActuatorCommand) -> bool:
        """Send ``cmd`` as HIL_ACTUATOR_CONTROLS; False (counted) if not connected.

        Raises :class:`LinkEncodeError` for non-finite motors, motors outside [0, 1] or a
        negative time: those are bugs of the caller, not link noise.
        """
        if self._closed:
            raise LinkError("link is closed")
        motors = check_motors(cmd.motors)
        mode = mavlink2.MAV_MODE_FLAG_HIL_ENABLED
        if cmd.armed:
            mode |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
        # time_usec, flags, controls[16], mode
        frame = self._pack(_HIL_ACT, (_time_usec(check_time(cmd.t_s, "ActuatorCommand")), self._flags,
                                      *motors, *_ZEROS12, mode))  # fmt: skip
        if self._stream is None:
            self._service(0.0)  # a send is also a chance to (re)connect
        return self._send_frame(frame)


class MavlinkPlantVehicleLink(_MavlinkEndpoint):
    """Plant side: listens for the controller, sends ODOMETRY and HIL_SENSOR, receives
    HIL_ACTUATOR_CONTROLS.

    Args:
        host, port: listen address (default 127.0.0.1:4560; port 0 picks a free port, see
            :attr:`port`). Binding fails with :class:`LinkError`.
        sysid, compid: our identity (default 1 / 200, PX4 SITL's simulator).
        fc_sysid: actuator frames from any other system id are dropped (default 1).
        tlog_path: optional .tlog of every frame received and sent.
        queue_len: bound of the received-command queue (oldest dropped and counted).

    A new connection replaces the current one, so a restarted controller is served at
    once. Sending while no controller is connected returns False and counts
    ``send_failed``.
    """

    def __init__(
        self,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        *,
        sysid: int = PLANT_SYSID,
        compid: int = PLANT_COMPID,
        fc_sysid: int = FC_SYSID,
        tlog_path=None,
        queue_len: int = 256,
        max_read_bytes: int = 1 << 16,
        tx_buffer_bytes: int = 1 << 20,
    ) -> None:
        if queue_len < 1:
            raise ValueError(f"queue_len must be >= 1, got {queue_len}")
        super().__init__(
            sysid=sysid,
            compid=compid,
            peer_sysid=fc_sysid,
            tlog_path=None,
            max_read_bytes=max_read_bytes,
            tx_buffer_bytes=tx_buffer_bytes,
        )
        try:
            info = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
            lst = socket.socket(info[0], socket.SOCK_STREAM)
            try:
                lst.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                lst.bind(info[4])
                lst.listen(4)
                lst.setblocking(False)
            except OSError:
                lst.close()
                raise
        except (OSError, UnicodeError) as exc:
            raise LinkError(f"cannot listen on {host}:{port}: {exc}") from None
        self._listener = lst
        if tlog_path is not None:
            self._tlog = TlogWriter(tlog_path)
        self._pending: deque[ActuatorCommand] = deque()
        self._queue_len = int(queue_len)
        self._peer_lockstep: bool | None = None
        self._reset_counter = 0

    @property
    def port(self) -> int:
        """The bound TCP port (useful with ``port=0``)."""
        return self._listener.getsockname()[1]

    @property
    def peer_lockstep(self) -> bool | None:
        """Lockstep flag of the last HIL_ACTUATOR_CONTROLS received (None before any)."""
        return self._peer_lockstep

    def notify_reset(self) -> None:
        """Increment ODOMETRY's ``reset_counter``: call after teleporting the vehicle."""
        self._reset_counter = (self._reset_counter + 1) % 256

    def _accept(self) -> None:
        while True:
            try:
                sock, _ = self._listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            try:
                _configure(sock)
            except OSError:  # the peer is already gone
                sock.close()
                continue
            self._attach(sock)

    def _extra_poll_fds(self) -> tuple[int, ...]:
        return (self._listener.fileno(),)  # a new controller replaces the current one

    def _service(self, wait_s: float) -> None:
        lfd = self._listener.fileno()
        s = self._stream
        if s is None:
            r, w = _wait_io((self._listener,), (), wait_s)
        else:
            r, w = s.wait(wait_s)
        if lfd in r:
            self._accept()
            if self._stream is not s:
                return  # new peer: read it on the next round
        for msg in self._pump_stream(r, w):
            try:
                self._convert(msg)
            except Exception:  # a field pymavlink decoded into something unusable
                self._counters.dropped_malformed += 1

    def _convert(self, msg) -> None:
        c = self._counters
        if msg.get_msgId() != _MSG_HIL_ACTUATOR_CONTROLS:
            c.ignored += 1
            return
        v = msg.values  # time_usec, flags, controls[16], mode
        motors = v[2:6]
        if not _all_finite(motors):
            c.dropped_nonfinite += 1
            return
        for u in motors:
            if not 0.0 <= u <= 1.0:
                c.dropped_invalid += 1
                return
        t_s = v[0] * 1e-6
        cmd = ActuatorCommand(
            t_s=t_s,
            motors=np.array(motors),
            armed=bool(v[18] & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED),
        )
        self._peer_lockstep = bool(v[1] & mavlink2.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP)
        c.accept(t_s)
        if len(self._pending) >= self._queue_len:
            self._pending.popleft()
            c.dropped_overflow += 1
        self._pending.append(cmd)

    # -- PlantVehicleLink API
    def wait_connected(self, timeout_s: float) -> bool:
        """Wait until a controller is connected (True) or ``timeout_s`` passed (False)."""
        deadline = time.monotonic() + max(0.0, timeout_s)
        while self._stream is None and not self._closed:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                return False
            self._service(remaining)
        return self._stream is not None

    def poll_actuators(self) -> list[ActuatorCommand]:
        if self._closed:
            return []
        self._service(0.0)
        out = list(self._pending)
        self._pending.clear()
        return out

    def wait_actuators(self, timeout_s: float) -> ActuatorCommand | None:
        """The next command in arrival order, waiting up to ``timeout_s``; None on timeout."""
        if self._closed:
            return None
        timeout_s = max(0.0, timeout_s)
        deadline = time.monotonic() + timeout_s
        wait = timeout_s  # poll returns at once when data is there already
        while True:
            if self._pending:
                return self._pending.popleft()
            self._service(wait)
            if self._pending:
                return self._pending.popleft()
            wait = deadline - time.monotonic()
            if wait <= 0.0:
                return None

    def send_state(self, state: VehicleState) -> bool:
        """Send ``state`` as ODOMETRY (velocity rotated into body FRD, covariances unknown)."""
        if self._closed:
            raise LinkError("link is closed")
        t_us = _time_usec(check_time(state.t_s, "VehicleState"))
        p = check_floats(state.p_ned, 3, "VehicleState.p_ned")
        v = check_floats(state.v_ned, 3, "VehicleState.v_ned")
        q = check_unit_quat(state.q_wxyz, "VehicleState.q_wxyz")
        w = check_floats(state.omega_frd, 3, "VehicleState.omega_frd")
        v_frd = quat_rotate_inv(q, v).tolist()
        return self._send_state_frame(self._pack(_ODOMETRY, (
            t_us, *p, *q, *v_frd, *w, *_NAN42,
            mavlink2.MAV_FRAME_LOCAL_NED, mavlink2.MAV_FRAME_BODY_FRD, self._reset_counter,
            mavlink2.MAV_ESTIMATOR_TYPE_MOCAP, 100,
        )))  # fmt: skip

    def send_imu(self, imu: ImuSample) -> bool:
        """Send ``imu`` as HIL_SENSOR (accelerometer and gyro; mag/baro zero, bits clear)."""
        if self._closed:
            raise LinkError("link is closed")
        t_us = _time_usec(check_time(imu.t_s, "ImuSample"))
        a = check_floats(imu.specific_force_frd, 3, "ImuSample.specific_force_frd")
        w = check_floats(imu.omega_frd, 3, "ImuSample.omega_frd")
        # time_usec, acc, gyro, mag[3], abs/diff pressure, pressure_alt, temperature, fields_updated, id
        return self._send_state_frame(self._pack(_HIL_SENSOR, (
            t_us, *a, *w, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, HIL_SENSOR_IMU_FIELDS, 0,
        )))  # fmt: skip

    def _send_state_frame(self, frame: bytes) -> bool:
        if self._stream is None:
            self._service(0.0)  # pick up a controller that connected meanwhile
        return self._send_frame(frame)

    def close(self) -> None:
        super().close()
        try:
            self._listener.close()
        except OSError:
            pass
