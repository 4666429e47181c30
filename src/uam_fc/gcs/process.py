"""The ground-station link in its own process, so a flood cannot take the interpreter from the loop.

:class:`GcsProcess` is a :class:`~uam_fc.gcs.station.GroundStation`, as
:class:`~uam_fc.gcs.link.GcsLink` is (:meth:`publish`, :meth:`take_requests`, :meth:`reply`,
:meth:`post_events`, :attr:`offboard`, :meth:`stats`, :meth:`start`, :meth:`close`;
and :meth:`launch` / :meth:`wait_ready` to start in two steps), and runs the real
``GcsLink`` in a child process (``multiprocessing`` "spawn": no fork of a process whose
Zenoh runtime may already run). Between them: one ``AF_UNIX`` ``SOCK_SEQPACKET`` socket pair,
pickled messages, **non-blocking on the control side**: a message that does not fit in the
socket buffer is dropped and counted (``bridge_dropped``), never waited for; the control
loop reads at most ``max_count`` messages per call. In a thread, the link's Python work would
share the global interpreter lock with the control tick (measured: overruns 1.3 % and wake
lateness p99 1.2 ms under a 1000 frames/s flood, ``bench/bench_gcs.py``); in a process it
shares only the CPU.

The child exits when the socket pair closes (the onboard process ended, however it ended)
or on the ``stop`` message; :meth:`close` then collects its final counters.

Wire (both directions, one pickled tuple per packet):
parent -> child: ``("snap", Snapshot)``, ``("reply", token_id, Reply)``,
``("events", [CommanderEvent])``, ``("stop",)``;
child -> parent: ``("req", GcsRequest)`` (command tokens replaced by integer ids),
``("offboard", OffboardSetpoint, wall_s)``, ``("stats", dict)`` (twice a second and at the end),
``("error", text)`` (the child could not start).
"""

from __future__ import annotations

import collections
import multiprocessing
import os
import pickle
import select
import socket
import time

from .config import GcsConfig
from .station import GcsRequest

__all__ = ["GcsProcess", "make_link"]

_STATS_PERIOD_S = 0.5
CHILD_NICE = 10  # the link process's niceness increment
_MAX_PACKET = 1 << 20


class GcsProcess:
    """See the module docstring. ``cfg``: the link configuration; ``cp``: the ControllerParams
    the parameter store starts from (the child builds its own ``ParamStore`` and mission
    validator from them). ``start_timeout_s``: the child must report ready within this."""

    def __init__(self, cfg: GcsConfig, cp, *, start_timeout_s: float = 20.0) -> None:
        self.cfg = cfg
        self._cp = cp
        self._start_timeout = float(start_timeout_s)
        self._sock, child_sock = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self._sock.setblocking(False)
        ctx = multiprocessing.get_context("spawn")
        self._proc = ctx.Process(target=_child_main, args=(child_sock, cfg, cp), name="uam-gcs", daemon=True)
        self._child_sock = child_sock
        self.offboard = None
        self._pending: collections.deque = collections.deque()
        self._stats: dict = {}
        self._c = collections.Counter()
        self.error: str | None = None
        self._closed = False
        self._launched = 0.0

    # -- life cycle ---------------------------------------------------------------------
    def start(self) -> None:
        """Start the child and wait until its sockets are bound (raises OSError if it cannot)."""
        self.launch()
        self.wait_ready()

    def launch(self) -> None:
        """Start the child without waiting for it: a new interpreter takes ~1 s to import
        and bind, which the caller can spend opening its other links; then :meth:`wait_ready`."""
        if self._proc.pid is None:
            self._proc.start()
            self._child_sock.close()
            self._launched = time.monotonic()

    @property
    def pid(self) -> int | None:
        """The child's process id (None before :meth:`launch`)."""
        return self._proc.pid

    @property
    def alive(self) -> bool:
        """The child is running (reaps it once it has exited)."""
        return self._proc.is_alive()

    def wait_ready(self) -> None:
        """Wait until the launched child's sockets are bound (raises OSError if it cannot);
        the start timeout counts from :meth:`launch`."""
        deadline = self._launched + self._start_timeout
        while time.monotonic() < deadline:
            r, _, _ = select.select([self._sock], [], [], 0.05)
            if r:
                self._receive(16)
                if self.error is not None:
                    self.close()
                    raise OSError(f"ground-station link: {self.error}")
                if self._stats:
                    return
            if not self._proc.is_alive():
                raise OSError(f"ground-station link process exited with code {self._proc.exitcode}")
        self.close()
        raise OSError(f"ground-station link process not ready within {self._start_timeout:g} s")

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._proc.pid is None:  # never started
            self._sock.close()
            self._child_sock.close()
            return
        self._send(("stop",))
        deadline = time.monotonic() + 2.0
        while self._proc.is_alive() and time.monotonic() < deadline:
            r, _, _ = select.select([self._sock], [], [], 0.05)
            if r and self._receive(64, final=True):
                break
        self._proc.join(timeout=max(0.0, deadline - time.monotonic()))
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=2.0)
        self._sock.close()

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.close()

    # -- control-loop side ------------------------------------------------------------------
    def publish(self, snap) -> None:
        self._send(("snap", snap))

    def reply(self, token, reply) -> None:
        self._send(("reply", token, reply))

    def post_events(self, events) -> None:
        if events:
            self._send(("events", list(events)))

    def take_requests(self, max_count: int = 8) -> list[GcsRequest]:
        if not self._pending:
            self._receive(max_count)
        out = []
        while self._pending and len(out) < max_count:
            out.append(self._pending.popleft())
        return out

    def stats(self) -> dict:
        """The child's newest counters (sent twice a second) and the bridge's own."""
        if not self._closed:
            self._receive(64)  # requests read here wait in the pending queue for take_requests
        d = dict(self._stats)
        d.update({k: v for k, v in self._c.items()})
        d["process_alive"] = self._proc.is_alive()
        if self.error is not None:
            d["process_error"] = self.error
        return d

    # -- plumbing ---------------------------------------------------------------------------
    def _send(self, msg) -> None:
        if self._closed and msg[0] != "stop":
            return
        try:
            self._sock.send(pickle.dumps(msg, pickle.HIGHEST_PROTOCOL))
        except (BlockingIOError, InterruptedError):
            self._c["bridge_dropped"] += 1
        except OSError:
            self._c["bridge_errors"] += 1

    def _receive(self, max_count: int, final: bool = False) -> bool:
        """Read up to ``max_count`` packets; True once the child's final stats came (``final``)."""
        for _ in range(max_count):
            try:
                data = self._sock.recv(_MAX_PACKET)
            except (BlockingIOError, InterruptedError):
                return False
            except OSError:
                self._c["bridge_errors"] += 1
                return False
            if not data:
                return final
            try:
                msg = pickle.loads(data)
            except Exception:
                self._c["bridge_bad"] += 1
                continue
            kind = msg[0]
            if kind == "req":
                self._pending.append(msg[1])
            elif kind == "offboard":
                self.offboard = (msg[1], msg[2])
            elif kind == "stats":
                self._stats = msg[1]
                if final and msg[2]:
                    return True
            elif kind == "error":
                self.error = msg[1]
        return False


# ----------------------------------------------------------------------------------
# The child
# ----------------------------------------------------------------------------------
def _child_main(sock: socket.socket, cfg: GcsConfig, cp) -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when we stop
    try:  # best effort: when the CPU is short, the kernel runs the control loop first
        os.nice(CHILD_NICE)
    except OSError:
        pass
    try:
        link = make_link(cfg, cp)
    except Exception as exc:  # a port that cannot be bound, a bad key file...
        _send_blocking(sock, ("error", f"{type(exc).__name__}: {exc}"))
        return
    # The link thread wakes this loop through a pipe when it queued something; otherwise
    # it sleeps until a snapshot comes or the stats are due (no fixed-rate polling: on two
    # cores every wake-up is taken from the control loop's processes).
    wake_r, wake_w = os.pipe()
    os.set_blocking(wake_r, False)
    os.set_blocking(wake_w, False)

    def wake() -> None:
        try:
            os.write(wake_w, b"\0")
        except (BlockingIOError, InterruptedError):  # the pipe is full: a wake-up is pending
            pass

    link.on_request = wake
    link.start()
    tokens: dict[int, object] = {}
    next_id = 0
    last_off = None
    next_stats = 0.0
    try:
        _send_blocking(sock, ("stats", link.stats(), False))
        while True:
            ready, _, _ = select.select([sock, wake_r], [], [], max(0.0, next_stats - time.monotonic()))
            if wake_r in ready:
                try:
                    while os.read(wake_r, 4096):
                        pass
                except (BlockingIOError, InterruptedError):
                    pass
            r = sock in ready
            stop = False
            while r:
                try:
                    data = sock.recv(_MAX_PACKET, socket.MSG_DONTWAIT)
                except (BlockingIOError, InterruptedError):
                    break
                if not data:
                    stop = True  # the onboard process is gone
                    break
                msg = pickle.loads(data)
                kind = msg[0]
                if kind == "snap":
                    link.publish(msg[1])
                elif kind == "reply":
                    token = tokens.pop(msg[1], None)
                    if token is not None:
                        link.reply(token, msg[2])
                elif kind == "events":
                    link.post_events(msg[1])
                elif kind == "stop":
                    stop = True
                    break
            if stop:
                break
            for req in link.take_requests(64):
                if req.token is not None:
                    tokens[next_id] = req.token
                    req = GcsRequest(req.kind, req.payload, next_id)
                    next_id += 1
                _send_blocking(sock, ("req", req))
            off = link.offboard
            if off is not None and off is not last_off:
                last_off = off
                _send_blocking(sock, ("offboard", off[0], off[1]))
            now = time.monotonic()
            if now >= next_stats:
                next_stats = now + _STATS_PERIOD_S
                _send_blocking(sock, ("stats", link.stats(), False))
            if len(tokens) > 4096:  # replies that never came (the loop dropped them)
                for k in list(tokens)[:2048]:
                    del tokens[k]
    except (OSError, EOFError, pickle.UnpicklingError):
        pass
    finally:
        link.close()
        os.close(wake_r)
        os.close(wake_w)
        try:
            _send_blocking(sock, ("stats", link.stats(), True))
        except OSError:
            pass
        sock.close()


def _send_blocking(sock: socket.socket, msg) -> None:
    sock.sendall(pickle.dumps(msg, pickle.HIGHEST_PROTOCOL))


def make_link(cfg: GcsConfig, cp):
    """A :class:`~uam_fc.gcs.link.GcsLink` with its own ParamStore started from ``cp`` and a
    mission validator against that store's commander parameters (``cfg.home``)."""
    from .link import GcsLink
    from .mission_items import items_to_plan
    from .params import ParamStore

    store = ParamStore(cp)
    home = cfg.home

    def validate(items):
        items_to_plan(items, home, commander=store.controller_params().commander, start_on_ground=True)

    return GcsLink(cfg, store, mission_validate=validate)
