"""State history of the navigation filter: where a late odometry sample is compared.

A fixed-capacity ring buffer of past filter states, one entry per IMU predict, covering
``history_s`` seconds. An entry is ``(t_s, p_ned, v_ned, q_wxyz, corr)``: the state's time
(s), position (m) and velocity (m/s) as 3-lists and attitude as a 4-tuple, exactly the
objects the filter held (it replaces them, never mutates them, so storing is one tuple
write), and ``corr`` the filter's correction accumulators at that moment (see
:class:`uam_fc.nav.NavFilter`): a correction applied later, for a measurement time the
entry lies after, is missing from the stored state, and the accumulators' difference from
``corr`` to now restores it (O(1) per lookup instead of rewriting the stored entries).

Pure: no clocks, no I/O.
"""

from __future__ import annotations

import math

__all__ = ["NavHistory"]


class NavHistory:
    """Ring buffer of past navigation states (module docstring).

    Args:
        history_s: the span kept (s, > 0).
        sample_dt_s: the nominal interval between entries (s, > 0): with ``history_s`` it
            sets the capacity, ``ceil(history_s / sample_dt_s) + 2`` entries.
    """

    __slots__ = ("history_s", "capacity", "_buf", "_head", "_n", "_rate")

    def __init__(self, history_s: float, sample_dt_s: float):
        h, dt = float(history_s), float(sample_dt_s)
        if not (math.isfinite(h) and h > 0.0 and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"history_s and sample_dt_s must be finite and > 0, got {history_s!r}, {sample_dt_s!r}")
        self.history_s = h
        self.capacity = int(math.ceil(h / dt)) + 2
        self._rate = 1.0 / dt
        self._buf: list = [None] * self.capacity
        self.clear()

    def clear(self) -> None:
        self._head = -1  # index of the newest entry
        self._n = 0

    def __len__(self) -> int:
        return self._n

    def push(self, entry: tuple) -> None:
        """Append ``(t_s, p_ned, v_ned, q_wxyz, corr)``; times must not decrease."""
        h = self._head + 1
        if h == self.capacity:
            h = 0
        self._buf[h] = entry
        self._head = h
        if self._n < self.capacity:
            self._n += 1

    def newest(self) -> tuple | None:
        return self._buf[self._head] if self._n else None

    def oldest_t_s(self) -> float | None:
        """Time of the oldest entry still inside ``history_s`` of the newest (s), or None."""
        if not self._n:
            return None
        i = self._head - self._n + 1
        t = self._buf[i % self.capacity][0]
        return max(t, self._buf[self._head][0] - self.history_s)

    def at(self, t_s: float) -> tuple | None:
        """The newest entry at or before ``t_s``; None if ``t_s`` is older than the history
        (before its oldest entry or more than ``history_s`` before its newest) or the history
        is empty. A ``t_s`` after the newest entry gives the newest."""
        n = self._n
        if not n:
            return None
        buf, cap, i = self._buf, self.capacity, self._head
        newest = buf[i]
        if t_s >= newest[0]:
            return newest
        if t_s < newest[0] - self.history_s:
            return None
        # Jump to where the nominal interval puts t_s, then step to the newest entry at or
        # before it (entries are uneven only where an IMU sample was late or missing).
        back = min(n - 1, int((newest[0] - t_s) * self._rate))
        j = back
        e = buf[(i - j) % cap]
        while e[0] > t_s:
            if j == n - 1:
                return None
            j += 1
            e = buf[(i - j) % cap]
        while j > 0:
            nxt = buf[(i - j + 1) % cap]
            if nxt[0] > t_s:
                break
            e = nxt
            j -= 1
        return e
