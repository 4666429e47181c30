"""The delivery line of one sensor stream: samples measured at ``t`` arrive later, in order.

A sample measured at ``t_meas`` (s) is due at ``t_meas + delay`` with
``delay = max(0, latency + jitter (2 u - 1))`` for ``u`` uniform in [0, 1)
(:func:`delivery_delay`): jitter uniform in [-jitter, +jitter], never before it is measured.
The line keeps the stream's order - a sample is never delivered before the one measured
before it (its due time is raised to that one's) - and :meth:`DelayLine.pop` hands out at
most one sample per call (per plant step), the oldest due, so samples that bunch up leave
one step after another. The samples themselves are not touched: they keep the time they
were measured (``t_s``).

Pure: no clock, no randomness of its own (the caller draws ``u``), no I/O.
"""

from __future__ import annotations

import math
from collections import deque

__all__ = ["delivery_delay", "DelayLine", "lockstep_arm_lag_s"]


def delivery_delay(latency_s: float, jitter_s: float, u: float) -> float:
    """Delay (s, >= 0) of one sample: ``latency_s + jitter_s (2 u - 1)`` clipped at 0, ``u`` in [0, 1)."""
    d = latency_s + jitter_s * (2.0 * u - 1.0)
    return d if d > 0.0 else 0.0


class DelayLine:
    """FIFO of ``(due time, sample)``; ``eps`` (s): slack when comparing a due time with the
    plant's time (products of float steps), 1 ns by default."""

    __slots__ = ("_queue", "_last_due", "eps")

    def __init__(self, eps: float = 1e-9):
        self._queue: deque = deque()
        self._last_due = -float("inf")
        self.eps = float(eps)

    def __len__(self) -> int:
        return len(self._queue)

    def push(self, t_due: float, sample) -> float:
        """Queue ``sample`` to be delivered at ``t_due`` (s) or, to keep the order, at the due
        time of the sample queued before it if that is later. Returns the due time kept."""
        if t_due < self._last_due:
            t_due = self._last_due
        self._last_due = t_due
        self._queue.append((t_due, sample))
        return t_due

    def pop(self, t_now: float):
        """The oldest sample due at ``t_now`` (s), removed from the line, or ``None``."""
        q = self._queue
        if q and q[0][0] <= t_now + self.eps:
            return q.popleft()[1]
        return None

    def clear(self) -> None:
        self._queue.clear()
        self._last_due = -float("inf")


def lockstep_arm_lag_s(arm_latency_ms: float, arm_jitter_ms: float, arm_rate_hz: float, dt: float) -> float:
    """SITL lockstep: how long after its stamp an arm state goes out (s), in whole arm periods.

    In lockstep the controller waits, at each tick on the arm-state grid ``t``, for the arm
    state stamped ``t - lag``; the plant process releases each arm state with the
    ``HIL_SENSOR`` stamped ``t_s + lag`` (``docs/sitl_protocol.md``). So a delayed arm state
    cannot race the controller's ticks: the lag is the smallest whole number of arm periods
    not shorter than the longest delay plus one plant step (the delivery line's slip), and
    0 without delay (as before). Arm-state jitter is not seen in lockstep."""
    if not (arm_latency_ms or arm_jitter_ms):
        return 0.0
    period = round(1.0 / (arm_rate_hz * dt)) * dt
    worst = (arm_latency_ms + arm_jitter_ms) * 1e-3 + dt
    return math.ceil(worst / period - 1e-9) * period
