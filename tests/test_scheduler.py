"""Fixed-rate scheduler on fake and simulated clocks, plus one loose real-time run."""

from __future__ import annotations

import math
import threading
import time

import pytest

from uam_fc.hal.base import ClockError, MonotonicClock, SimClock, spin_poll
from uam_fc.scheduler import (
    DT_MAX_S,
    DT_MIN_S,
    RingStats,
    SampleDt,
    Scheduler,
    clamp_dt,
)

BASE_HZ = 500.0
PERIOD = 1.0 / BASE_HZ


class FakeClock:
    """A clock that wakes ``late_s(n)`` after the n-th deadline it is asked to sleep to.

    Tasks can also burn time with ``work(dt)`` to emulate compute or a stall.
    """

    def __init__(self, late_s=lambda n: 0.0):
        self.t = 0.0
        self.late_s = late_s
        self.sleeps = 0

    def now_s(self) -> float:
        return self.t

    def sleep_until(self, t_s: float) -> bool:
        if t_s > self.t:
            self.t = t_s
        self.t += self.late_s(self.sleeps)
        self.sleeps += 1
        return True

    def work(self, dt_s: float) -> None:
        self.t += dt_s


def recorder(log, name):
    return lambda tick: log.append((name, tick.k))


def test_tasks_run_at_their_divisors_in_registration_order():
    clock = FakeClock()
    sched = Scheduler(clock, BASE_HZ)
    log = []
    assert sched.add_task("inner", 500.0, recorder(log, "inner")) == 1
    assert sched.add_task("outer", 100.0, recorder(log, "outer")) == 5
    assert sched.add_task("slow", 50.0, recorder(log, "slow")) == 10
    assert sched.add_task_divisor("spread", 5, recorder(log, "spread"), offset=2) == 5
    assert sched.run(max_ticks=1000) == 1000
    ks = {n: [k for m, k in log if m == n] for n in ("inner", "outer", "slow", "spread")}
    assert ks["inner"] == list(range(1000))
    assert ks["outer"] == list(range(0, 1000, 5))
    assert ks["slow"] == list(range(0, 1000, 10))
    assert ks["spread"] == list(range(2, 1000, 5))
    assert log[:3] == [("inner", 0), ("outer", 0), ("slow", 0)]  # registration order
    st = sched.stats()
    assert st.ticks == 1000 and st.missed_ticks == 0 and st.overruns == 0
    assert [(t.name, t.runs, t.rate_hz) for t in st.tasks] == [
        ("inner", 1000, 500.0),
        ("outer", 200, 100.0),
        ("slow", 100, 50.0),
        ("spread", 200, 100.0),
    ]


@pytest.mark.parametrize("rate", [300.0, 1000.0, 0.0, -100.0, math.nan, 499.0])
def test_rate_must_divide_the_base_rate(rate):
    sched = Scheduler(FakeClock(), BASE_HZ)
    with pytest.raises(ValueError):
        sched.add_task("bad", rate, lambda tick: None)


def test_bad_divisor_offset_duplicate_and_base_rate_rejected():
    sched = Scheduler(FakeClock(), BASE_HZ)
    with pytest.raises(ValueError):
        sched.add_task_divisor("a", 0, lambda tick: None)
    with pytest.raises(ValueError):
        sched.add_task_divisor("a", 5, lambda tick: None, offset=5)
    sched.add_task("a", 100.0, lambda tick: None)
    with pytest.raises(ValueError, match="already registered"):
        sched.add_task("a", 100.0, lambda tick: None)
    with pytest.raises(ValueError):
        Scheduler(FakeClock(), 0.0)
    with pytest.raises(ValueError):
        Scheduler(FakeClock(), BASE_HZ, overrun_factor=1.0)
    with pytest.raises(ValueError):
        sched.run()  # no stop condition


def test_deadlines_are_absolute_so_lateness_does_not_accumulate():
    # every wake is 0.3 ms late: a relative-sleep loop would drift 0.3 ms per tick
    clock = FakeClock(late_s=lambda n: 0.0003)
    sched = Scheduler(clock, BASE_HZ)
    ticks = []
    sched.add_task("inner", 500.0, ticks.append)
    sched.run(max_ticks=1000)
    assert [t.k for t in ticks] == list(range(1000))
    for t in ticks:
        assert t.deadline_s == pytest.approx(t.k * PERIOD, abs=1e-12)
        assert t.lateness_s == pytest.approx(0.0003, abs=1e-9)
    assert clock.now_s() == pytest.approx(999 * PERIOD + 0.0003, abs=1e-9)
    st = sched.stats()
    assert st.lateness_p50_s == pytest.approx(0.0003, abs=1e-9)
    assert st.interval_p50_s == pytest.approx(PERIOD, abs=1e-9)
    assert st.missed_ticks == 0 and st.overruns == 0


def test_stall_skips_missed_ticks_without_a_catch_up_burst():
    clock = FakeClock()
    sched = Scheduler(clock, BASE_HZ)
    inner, outer = [], []

    def inner_task(t):
        inner.append(t)
        if t.k == 10:
            clock.work(0.0103)  # a 10.3 ms stall inside tick 10

    sched.add_task("inner", 500.0, inner_task)
    sched.add_task("outer", 100.0, outer.append)
    sched.run(max_ticks=30)
    ks = [t.k for t in inner]
    # the stall at tick 10 lasts 10.3 ms: deadlines 11..15 pass, tick 15 runs once
    assert ks[:11] == list(range(11))
    assert ks[11] == 15 and inner[11].missed == 4
    assert ks[11:] == list(range(15, 15 + len(ks) - 11))  # no burst: one tick per k
    assert inner[11].lateness_s == pytest.approx(0.0003, abs=1e-9)
    # the 100 Hz task's slot k=15 was the one run: no extra call
    assert [t.k for t in outer] == [0, 5, 10, 15, 20, 25, 30, 35, 40][: len(outer)]
    st = sched.stats()
    assert st.missed_ticks == 4
    assert st.overruns == 1
    assert st.busy_max_s == pytest.approx(0.0103, abs=1e-9)


def test_slow_task_whose_slot_was_skipped_runs_once_then_realigns():
    clock = FakeClock()
    sched = Scheduler(clock, BASE_HZ)
    slow = []
    sched.add_task("stall", 500.0, lambda t: clock.work(0.0071 if t.k == 3 else 0.0))
    sched.add_task("slow", 50.0, slow.append)  # due at 0, 10, 20 ...
    sched.run(until_s=0.05)
    # stall at k=3 ends at 13.1 ms: ticks 4..5 are skipped, k=6 runs;
    # slow's slot k=10 is untouched; no missed slot
    assert [t.k for t in slow] == [0, 10, 20]
    clock2 = FakeClock()
    sched2 = Scheduler(clock2, BASE_HZ)
    slow2 = []
    sched2.add_task("stall", 500.0, lambda t: clock2.work(0.0251 if t.k == 8 else 0.0))
    sched2.add_task("slow", 50.0, slow2.append)
    sched2.run(until_s=0.06)
    # stall from 16 ms to 41.1 ms covers slots k=10 and k=20: slow runs once at k=20,
    # counts k=10 as missed, then keeps its grid (30, ...)
    assert [t.k for t in slow2] == [0, 20, 30]
    assert [t for t in sched2.stats().tasks if t.name == "slow"][0].missed == 1


def test_overrun_threshold_is_one_and_a_half_periods():
    # every other wake is late, so intervals alternate 1.4 / 0.6, then 1.6 / 0.4 periods
    clock = FakeClock(late_s=lambda n: [0.0, 0.4 * PERIOD][n % 2])
    sched = Scheduler(clock, BASE_HZ)
    sched.add_task("inner", 500.0, lambda t: None)
    sched.run(max_ticks=10)
    assert sched.stats().overruns == 0  # intervals 1.4 and 0.6 periods
    clock = FakeClock(late_s=lambda n: [0.0, 0.6 * PERIOD][n % 2])
    sched = Scheduler(clock, BASE_HZ)
    sched.add_task("inner", 500.0, lambda t: None)
    sched.run(max_ticks=10)
    st = sched.stats()
    assert st.overruns == 5  # intervals 1.6 periods after each late wake
    assert st.missed_ticks == 0


def test_run_until_stops_before_the_deadline_past_the_limit():
    sched = Scheduler(SimClock(), BASE_HZ)
    n = sched.run(until_s=0.1005)
    assert n == 51  # ticks at 0, 2, ..., 100 ms
    assert sched.next_deadline_s() == pytest.approx(0.102)


def test_lockstep_with_loop_owned_sim_clock_is_deterministic():
    def run_once():
        clock = SimClock()
        sched = Scheduler(clock, BASE_HZ)
        seen = []
        sched.add_task("inner", 500.0, lambda t: seen.append((t.k, t.now_s)))
        sched.add_task("outer", 100.0, lambda t: seen.append(("outer", t.k)))
        sched.run(max_ticks=250)
        return seen, clock.now_s(), sched.stats()

    a, ta, sa = run_once()
    b, tb, _ = run_once()
    assert a == b and ta == tb == pytest.approx(249 * PERIOD)
    assert sa.lateness_max_s == pytest.approx(0.0, abs=1e-12)
    assert sa.missed_ticks == 0 and sa.overruns == 0


def test_externally_driven_sim_clock_with_run_due():
    clock = SimClock(advance_on_sleep=False)
    sched = Scheduler(clock, BASE_HZ)
    ks = []
    sched.add_task("inner", 500.0, lambda t: ks.append(t.k))
    assert sched.run_due().k == 0  # tick 0 is due at start
    assert sched.run_due() is None  # not again at the same time
    assert sched.step() is None  # cannot reach the next deadline by itself
    for i in range(1, 20):  # the plant's samples arrive every 2 ms
        clock.advance_to(i * PERIOD)
        assert sched.run_due().k == i
    clock.advance_to(25 * PERIOD)  # a sample went missing for 5 ticks
    t = sched.run_due()
    assert t.k == 25 and t.missed == 5
    assert ks == list(range(20)) + [25]
    assert sched.run(max_ticks=100) == 0  # the clock does not advance: run returns


def test_sim_clock_rules():
    c = SimClock(1.0)
    assert c.advance(0.5) == 1.5  # 1 + 0.5: exact in binary
    c.set(2.0)
    with pytest.raises(ClockError):
        c.set(1.0)
    with pytest.raises(ClockError):
        c.advance(-0.1)
    with pytest.raises(ClockError):
        c.set(math.nan)
    assert c.advance_to(1.0) is False and c.now_s() == 2.0
    assert c.advance_to(3.0) is True and c.now_s() == 3.0
    assert c.sleep_until(5.0) is True and c.now_s() == 5.0
    with pytest.raises(ClockError):
        c.sleep_until(math.inf)
    with pytest.raises(ClockError):
        MonotonicClock().sleep_until(math.nan)


def test_sim_clock_waits_for_another_thread_to_advance_it():
    c = SimClock(0.0, advance_on_sleep=False, wait_timeout_s=2.0)
    timer = threading.Timer(0.05, lambda: c.set(1.0))
    timer.start()
    try:
        assert c.sleep_until(1.0) is True
        assert c.now_s() == 1.0
    finally:
        timer.cancel()
    c2 = SimClock(0.0, advance_on_sleep=False, wait_timeout_s=0.01)
    assert c2.sleep_until(1.0) is False and c2.now_s() == 0.0


class _Source:
    """A non-blocking poll that has something on its ``ready_at``-th call (never if None)."""

    def __init__(self, ready_at=None):
        self.calls = 0
        self.ready_at = ready_at

    def __call__(self):
        self.calls += 1
        return ["msg"] if self.ready_at is not None and self.calls >= self.ready_at else []


@pytest.mark.wallclock
def test_spin_poll_returns_what_comes_and_gives_up_after_its_budget():
    # data at once: one call, whatever the budget
    src = _Source(ready_at=1)
    assert spin_poll(src, 1.0) == ["msg"] and src.calls == 1
    # no budget: exactly one call, its (empty) result
    src = _Source()
    assert spin_poll(src, 0.0) == [] and src.calls == 1
    # data on the 5th call: returned as soon as it is there
    src = _Source(ready_at=5)
    assert spin_poll(src, 1.0) == ["msg"] and src.calls == 5
    # nothing comes: polls repeatedly for the budget, then hands back the empty result
    src = _Source()
    t0 = time.perf_counter()
    assert spin_poll(src, 0.005) == []
    elapsed = time.perf_counter() - t0
    assert elapsed >= 0.005 and src.calls > 2
    assert elapsed < 1.0  # bounded, even on a loaded machine


@pytest.mark.wallclock
def test_spin_poll_lets_another_thread_deliver():
    # The producer is a Python thread: it needs the GIL, which the polling thread gives up
    # between polls, so the item arrives long before the budget runs out.
    box: list = []
    timer = threading.Timer(0.01, lambda: box.append("msg"))
    timer.start()
    try:
        t0 = time.perf_counter()
        got = spin_poll(lambda: list(box), 2.0)
        elapsed = time.perf_counter() - t0
    finally:
        timer.cancel()
    assert got == ["msg"] and elapsed < 1.0


def test_clamp_dt_and_sample_dt():
    assert clamp_dt(0.004) == 0.004
    assert clamp_dt(0.0) == DT_MIN_S == 0.000125
    assert clamp_dt(-1.0) == DT_MIN_S
    assert clamp_dt(0.5) == DT_MAX_S == 0.020
    with pytest.raises(ValueError):
        clamp_dt(math.nan)
    d = SampleDt(nominal_dt_s=0.002)
    assert d.update(10.0) == 0.002  # first sample: nominal
    assert d.update(10.004) == pytest.approx(0.004)
    assert d.update(10.004) == DT_MIN_S  # repeated stamp
    assert d.update(10.003) == DT_MIN_S  # stamp went backwards
    assert d.update(11.0) == DT_MAX_S  # gap
    d.reset()
    assert d.update(50.0) == 0.002
    with pytest.raises(ValueError):
        d.update(math.inf)


def test_ring_stats_is_bounded_and_uses_nearest_rank():
    r = RingStats(100)
    for i in range(1, 1001):
        r.add(float(i))
    assert len(r) == 100  # only the last 100 kept
    assert r.percentile(50) == 950.0
    assert r.percentile(99) == 999.0
    assert r.percentile(100) == 1000.0
    assert r.max_all == 1000.0
    assert math.isnan(RingStats(4).percentile(50))


@pytest.mark.wallclock
def test_real_time_run_loose_sanity():
    clock = MonotonicClock()
    sched = Scheduler(clock, BASE_HZ)
    counts = {"inner": 0, "outer": 0}
    sched.add_task("inner", 500.0, lambda t: counts.__setitem__("inner", counts["inner"] + 1))
    sched.add_task("outer", 100.0, lambda t: counts.__setitem__("outer", counts["outer"] + 1))
    t0 = clock.now_s()
    n = sched.run(max_ticks=200)
    elapsed = clock.now_s() - t0
    st = sched.stats()
    assert n == 200 == st.ticks
    assert counts["inner"] == 200
    # every tick that ran had its own k; skipped ones are accounted for
    assert st.ticks + st.missed_ticks == round((sched.next_deadline_s() - sched.start_s) / PERIOD)
    # sleep_until never returns early: the last tick cannot start before its deadline
    assert elapsed >= (199 + st.missed_ticks) * PERIOD - 1e-9
    assert elapsed < 30.0
    assert st.lateness_p50_s >= 0.0 and st.lateness_p99_s >= st.lateness_p50_s
    assert counts["outer"] == st.tasks[1].runs and 1 <= counts["outer"] <= st.ticks
