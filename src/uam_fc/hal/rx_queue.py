"""The receiving end of one link direction: a bounded queue, its counters, one condition.

The in-process links and the Zenoh arm link differ only in how a message arrives (a call of
the other end, a Zenoh callback thread); what is received waits in an :class:`RxQueue` until
the owner polls. When the queue is full the oldest message is dropped and counted in
``dropped_overflow``, so a flood never grows memory; one condition guards the queue and the
counters and wakes a reader waiting for the next message.
"""

from __future__ import annotations

import threading
from collections import deque

from .base import LinkCounters

__all__ = ["RxQueue"]


class RxQueue:
    """Received messages (oldest first, at most ``queue_len``) and the end's counters."""

    def __init__(self, queue_len: int) -> None:
        self.cond = threading.Condition()
        self.queue: deque = deque()
        self.queue_len = queue_len
        self.counters = LinkCounters()
        self.counters.lock = self.cond  # one lock guards queue and counters
        self.closed = False

    def put(self, msg) -> None:
        """Queue ``msg`` (it carries its sample time ``t_s``) and wake a waiting reader."""
        with self.cond:
            self.put_locked(msg)

    def put_locked(self, msg) -> None:
        """:meth:`put` for a caller that holds ``cond`` already."""
        c = self.counters
        c.accept(msg.t_s)
        if len(self.queue) >= self.queue_len:
            self.queue.popleft()
            c.dropped_overflow += 1
        self.queue.append(msg)
        self.cond.notify_all()

    def drain(self, timeout_s: float) -> list:
        """Everything queued (oldest first), waiting up to ``timeout_s`` for the first message
        if none is queued; at once when closed."""
        if timeout_s <= 0.0 and not self.queue:
            return []  # most lockstep ticks: nothing new, and no need to take the lock
        with self.cond:
            if not self.queue and timeout_s > 0.0 and not self.closed:
                self.cond.wait_for(lambda: self.queue or self.closed, timeout_s)
            out = list(self.queue)
            self.queue.clear()
            return out

    def pop(self, timeout_s: float):
        """The oldest message, waiting up to ``timeout_s`` for one; None if none came."""
        with self.cond:
            if not self.queue and timeout_s > 0.0 and not self.closed:
                self.cond.wait_for(lambda: self.queue or self.closed, timeout_s)
            return self.queue.popleft() if self.queue else None

    def close(self) -> None:
        """Mark the end closed and wake a waiting reader (what is queued stays readable)."""
        with self.cond:
            self.closed = True
            self.cond.notify_all()
