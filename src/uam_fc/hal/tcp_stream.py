"""A connected non-blocking TCP socket for the MAVLink links: bounded transmit buffer,
bounded reads, and waits on ``select.poll`` (no FD_SETSIZE limit, no thread).

Knows nothing of MAVLink; :mod:`~uam_fc.hal.mavlink_endpoint` owns one per connection.
"""

from __future__ import annotations

import math
import select
import socket

__all__ = ["TcpStream", "configure_socket", "wait_io"]

_POLL_READABLE = select.POLLIN | select.POLLHUP | select.POLLERR
_POLL_WRITABLE = select.POLLOUT | select.POLLERR


def wait_io(rsocks, wsocks, timeout_s: float) -> tuple[set, set]:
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


class TcpStream:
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
        returns the readable and writable fds, as :func:`wait_io`."""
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


def configure_socket(sock: socket.socket) -> None:
    """Non-blocking, and no Nagle."""
    sock.setblocking(False)
    # Lockstep exchanges one small frame per step: Nagle plus delayed ACKs would add ~40 ms.
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
