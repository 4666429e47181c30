"""Fixed-rate scheduler: tasks at integer divisors of one base tick, absolute deadlines.

Crazyflie-style ``RATE_DO_EXECUTE``: one base tick (e.g. 500 Hz) and tasks whose rate
divides it (500 / 100 / 50 Hz ...). Deadlines are absolute, ``start + k * period`` on an
injectable :class:`~uam_fc.hal.base.Clock`, so lateness in one tick never accumulates
into drift. After a stall the scheduler runs only the latest due tick: the skipped ticks
are counted (``missed_ticks``), not replayed, so there is never a catch-up burst. A task
whose own slot fell in the skipped span runs once at that tick and realigns to its grid.

The scheduler does no I/O besides the clock and has no threads:

* real time: ``Scheduler(MonotonicClock(), 500).run(until_s=...)`` (or ``step()``);
* lockstep, loop owns time: ``SimClock()`` (``sleep_until`` jumps the clock), same calls;
* lockstep, plant owns time: ``SimClock(advance_on_sleep=False)``; after each received
  sample, ``clock.advance_to(sample.t_s)`` then ``scheduler.run_due()``.

Tasks run in registration order within a tick, as ``fn(tick)``; an exception from a task
propagates to the caller of ``step``/``run``/``run_due`` (the runner decides). Timing
statistics keep the last ``stats_window`` samples in ring buffers.

``clamp_dt`` / :class:`SampleDt` turn sample timestamps into a controller ``dt`` clamped
to PX4's 0.125 ms - 20 ms window, which is what controllers should integrate with.
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the scheduler needs only the Clock protocol's two methods
    from .hal.base import Clock

__all__ = [
    "DT_MIN_S",
    "DT_MAX_S",
    "clamp_dt",
    "SampleDt",
    "RingStats",
    "Tick",
    "TaskStats",
    "SchedulerStats",
    "Scheduler",
]

DT_MIN_S = 0.000125  # PX4 mc_rate_control: constrain(dt, 0.125 ms, 20 ms)
DT_MAX_S = 0.020
_K_TOL = 1e-6  # fraction of a period: float slack when mapping a time to a tick index


def clamp_dt(dt_s: float, lo_s: float = DT_MIN_S, hi_s: float = DT_MAX_S) -> float:
    """``dt_s`` clamped to ``[lo_s, hi_s]``; ValueError if it is NaN or infinite."""
    if not math.isfinite(dt_s):
        raise ValueError(f"dt must be finite, got {dt_s!r}")
    return lo_s if dt_s < lo_s else hi_s if dt_s > hi_s else dt_s


class SampleDt:
    """``dt`` between consecutive sample timestamps, clamped (PX4 style).

    The first sample (and the first after :meth:`reset`) yields ``nominal_dt_s``. A repeated
    or older timestamp yields ``lo_s``, a gap longer than ``hi_s`` yields ``hi_s``.
    """

    __slots__ = ("_nominal", "_lo", "_hi", "_last")

    def __init__(self, nominal_dt_s: float, lo_s: float = DT_MIN_S, hi_s: float = DT_MAX_S) -> None:
        if not (0.0 < lo_s <= hi_s):
            raise ValueError(f"need 0 < lo_s <= hi_s, got {lo_s}, {hi_s}")
        self._lo = float(lo_s)
        self._hi = float(hi_s)
        self._nominal = clamp_dt(nominal_dt_s, self._lo, self._hi)
        self._last: float | None = None

    def update(self, t_sample_s: float) -> float:
        if not math.isfinite(t_sample_s):
            raise ValueError(f"sample time must be finite, got {t_sample_s!r}")
        last, self._last = self._last, t_sample_s
        if last is None:
            return self._nominal
        return clamp_dt(t_sample_s - last, self._lo, self._hi)

    def reset(self) -> None:
        self._last = None


class RingStats:
    """The last ``capacity`` samples of a quantity, with order statistics on demand."""

    __slots__ = ("_buf", "_cap", "_i", "_n", "_max")

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self._buf = array("d", bytes(8 * capacity))
        self._cap = capacity
        self._i = 0
        self._n = 0
        self._max = -math.inf

    def add(self, x: float) -> None:
        self._buf[self._i] = x
        self._i = (self._i + 1) % self._cap
        if self._n < self._cap:
            self._n += 1
        if x > self._max:
            self._max = x

    def __len__(self) -> int:
        return self._n

    def percentile(self, p: float) -> float:
        """Nearest-rank percentile ``p`` in [0, 100] of the stored samples (NaN if none)."""
        if self._n == 0:
            return math.nan
        data = sorted(self._buf[: self._n])
        rank = max(1, math.ceil(p / 100.0 * self._n))
        return data[min(rank, self._n) - 1]

    @property
    def max_all(self) -> float:
        """Largest sample ever added (not only the stored window); NaN if none."""
        return self._max if self._n else math.nan

    def clear(self) -> None:
        self._i = 0
        self._n = 0
        self._max = -math.inf


@dataclass(frozen=True, slots=True)
class Tick:
    """One executed base tick."""

    k: int  # tick index since start
    deadline_s: float  # start + k * period
    now_s: float  # clock time when the tick began
    lateness_s: float  # now_s - deadline_s (>= 0 on a real clock)
    missed: int  # base ticks skipped just before this one


@dataclass(frozen=True, slots=True)
class TaskStats:
    name: str
    divisor: int
    rate_hz: float
    runs: int
    missed: int  # own slots that fell into skipped ticks


@dataclass(frozen=True, slots=True)
class SchedulerStats:
    ticks: int
    missed_ticks: int
    overruns: int  # tick-to-tick intervals longer than overrun_factor * period
    lateness_p50_s: float
    lateness_p99_s: float
    lateness_max_s: float
    interval_p50_s: float
    interval_p99_s: float
    busy_p50_s: float  # time spent in the tasks of one tick
    busy_p99_s: float
    busy_max_s: float
    tasks: tuple[TaskStats, ...]


class _Task:
    __slots__ = ("name", "divisor", "offset", "fn", "next_k", "runs", "missed")

    def __init__(self, name: str, divisor: int, offset: int, fn) -> None:
        self.name = name
        self.divisor = divisor
        self.offset = offset
        self.fn = fn
        self.next_k = offset
        self.runs = 0
        self.missed = 0


class Scheduler:
    """Base tick at ``base_rate_hz`` with tasks at integer divisors of it.

    Args:
        clock: any :class:`Clock` (``now_s``, ``sleep_until``).
        base_rate_hz: base tick rate; the period is ``1 / base_rate_hz``.
        overrun_factor: an interval between consecutive tick starts longer than this many
            periods counts as an overrun (default 1.5).
        stats_window: ring-buffer length of the timing statistics.
    """

    def __init__(
        self,
        clock: Clock,
        base_rate_hz: float,
        *,
        overrun_factor: float = 1.5,
        stats_window: int = 4096,
    ) -> None:
        if not (math.isfinite(base_rate_hz) and base_rate_hz > 0.0):
            raise ValueError(f"base_rate_hz must be finite and > 0, got {base_rate_hz!r}")
        if not overrun_factor > 1.0:
            raise ValueError(f"overrun_factor must be > 1, got {overrun_factor!r}")
        self._clock = clock
        self.base_rate_hz = float(base_rate_hz)
        self.period_s = 1.0 / self.base_rate_hz
        self._overrun_s = overrun_factor * self.period_s
        self._tasks: list[_Task] = []
        self._lateness = RingStats(stats_window)
        self._interval = RingStats(stats_window)
        self._busy = RingStats(stats_window)
        self._start_s: float | None = None
        self._next_k = 0
        self._last_wake_s: float | None = None
        self._ticks = 0
        self._missed = 0
        self._overruns = 0

    # -- configuration
    def add_task(self, name: str, rate_hz: float, fn: Callable[[Tick], None], *, offset: int = 0) -> int:
        """Register ``fn`` at ``rate_hz``, which must divide the base rate; returns the divisor.

        ``offset`` (0 <= offset < divisor) shifts the task to ticks ``k % divisor == offset``,
        e.g. to spread several slow tasks over different base ticks.
        """
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise ValueError(f"task {name!r}: rate must be finite and > 0, got {rate_hz!r}")
        ratio = self.base_rate_hz / rate_hz
        divisor = round(ratio)
        if divisor < 1 or abs(ratio - divisor) > 1e-9 * max(1.0, ratio):
            raise ValueError(
                f"task {name!r}: {rate_hz} Hz does not divide the base rate {self.base_rate_hz} Hz (ratio {ratio:.6g})"
            )
        return self.add_task_divisor(name, divisor, fn, offset=offset)

    def add_task_divisor(self, name: str, divisor: int, fn: Callable[[Tick], None], *, offset: int = 0) -> int:
        """Register ``fn`` to run every ``divisor`` base ticks."""
        if not (isinstance(divisor, int) and divisor >= 1):
            raise ValueError(f"task {name!r}: divisor must be an integer >= 1, got {divisor!r}")
        if not (isinstance(offset, int) and 0 <= offset < divisor):
            raise ValueError(f"task {name!r}: offset must be in [0, {divisor}), got {offset!r}")
        if any(t.name == name for t in self._tasks):
            raise ValueError(f"task {name!r} is already registered")
        if not callable(fn):
            raise TypeError(f"task {name!r}: fn must be callable")
        task = _Task(name, divisor, offset, fn)
        if self._start_s is not None:
            task.next_k = self._align(task, self._next_k)
        self._tasks.append(task)
        return divisor

    @staticmethod
    def _align(task: _Task, k: int) -> int:
        """First tick >= k on the task's grid."""
        r = (k - task.offset) % task.divisor
        return k if r == 0 else k + task.divisor - r

    # -- running
    @property
    def started(self) -> bool:
        return self._start_s is not None

    @property
    def start_s(self) -> float | None:
        return self._start_s

    def next_deadline_s(self) -> float:
        """Absolute clock time of the next tick (starts the schedule if needed)."""
        if self._start_s is None:
            self.start()
        return self._start_s + self._next_k * self.period_s

    def start(self, t0_s: float | None = None) -> None:
        """(Re)start the schedule: tick 0 is due at ``t0_s`` (default: now). Resets stats."""
        self._start_s = self._clock.now_s() if t0_s is None else float(t0_s)
        self._next_k = 0
        self._last_wake_s = None
        self._ticks = self._missed = self._overruns = 0
        for r in (self._lateness, self._interval, self._busy):
            r.clear()
        for t in self._tasks:
            t.next_k = t.offset
            t.runs = t.missed = 0

    def run_due(self) -> Tick | None:
        """Run the latest tick whose deadline has passed, if not run yet; never sleeps.

        Ticks between the last one run and that one are skipped and counted.
        """
        if self._start_s is None:
            self.start()
        now = self._clock.now_s()
        k = math.floor((now - self._start_s) / self.period_s + _K_TOL)
        if k < self._next_k:
            return None
        missed = k - self._next_k
        deadline = self._start_s + k * self.period_s
        if self._last_wake_s is not None:
            interval = now - self._last_wake_s
            self._interval.add(interval)
            if interval > self._overrun_s:
                self._overruns += 1
        self._last_wake_s = now
        self._missed += missed
        self._ticks += 1
        lateness = now - deadline
        self._lateness.add(lateness)
        tick = Tick(k=k, deadline_s=deadline, now_s=now, lateness_s=lateness, missed=missed)
        self._next_k = k + 1
        for task in self._tasks:
            if task.next_k <= k:
                # own slots strictly before k that were passed over
                task.missed += (k - task.next_k) // task.divisor
                task.runs += 1
                task.next_k = self._align(task, k + 1)
                task.fn(tick)
        self._busy.add(self._clock.now_s() - now)
        return tick

    def step(self) -> Tick | None:
        """Sleep until the next deadline, then run that tick (or the latest due one).

        Returns None if the clock could not reach the deadline (a :class:`SimClock`
        driven by somebody else).
        """
        if not self._clock.sleep_until(self.next_deadline_s()):
            return None
        return self.run_due()

    def run(
        self,
        *,
        until_s: float | None = None,
        max_ticks: int | None = None,
        should_stop: Callable[[], bool] | None = None,
    ) -> int:
        """Run ticks until the next deadline would pass ``until_s`` (clock time),
        ``max_ticks`` ticks ran, ``should_stop()`` is true, or the clock stops advancing.
        Returns the number of ticks run. At least one limit is required."""
        if until_s is None and max_ticks is None and should_stop is None:
            raise ValueError("run() needs until_s, max_ticks or should_stop")
        n = 0
        while True:
            if max_ticks is not None and n >= max_ticks:
                return n
            if should_stop is not None and should_stop():
                return n
            if until_s is not None and self.next_deadline_s() > until_s:
                return n
            if self.step() is None:
                return n
            n += 1

    # -- statistics
    def stats(self) -> SchedulerStats:
        return SchedulerStats(
            ticks=self._ticks,
            missed_ticks=self._missed,
            overruns=self._overruns,
            lateness_p50_s=self._lateness.percentile(50),
            lateness_p99_s=self._lateness.percentile(99),
            lateness_max_s=self._lateness.max_all,
            interval_p50_s=self._interval.percentile(50),
            interval_p99_s=self._interval.percentile(99),
            busy_p50_s=self._busy.percentile(50),
            busy_p99_s=self._busy.percentile(99),
            busy_max_s=self._busy.max_all,
            tasks=tuple(
                TaskStats(t.name, t.divisor, self.base_rate_hz / t.divisor, t.runs, t.missed) for t in self._tasks
            ),
        )
