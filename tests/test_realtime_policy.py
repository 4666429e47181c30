"""The real-time policy helpers (uam_fc.realtime): what is granted, the one warning line on a
refusal, the garbage collector paced between ticks, and the summary that records it."""

from __future__ import annotations

import gc
import os
import threading

import pytest

from uam_fc import realtime
from uam_fc.realtime import GcPacer, LoopPolicy, apply_policy, threads_above

linux = pytest.mark.skipif(not hasattr(os, "sched_setscheduler"), reason="POSIX scheduling calls (Linux)")


def _refuse(*a, **k):
    raise PermissionError(1, "Operation not permitted")


class _NoLibc:
    def mlockall(self, flags):
        import ctypes

        ctypes.set_errno(12)  # ENOMEM: RLIMIT_MEMLOCK below the process's size
        return -1


@linux
def test_refusal_is_one_warning_line_naming_the_limits_and_the_fix(monkeypatch):
    monkeypatch.setattr(os, "sched_setscheduler", _refuse)
    monkeypatch.setattr(realtime, "_libc", lambda: _NoLibc())
    g, warning = apply_policy(50, who="uam-fc")
    assert g.scheduler == "SCHED_OTHER" and g.priority == 0 and not g.mlock
    assert len(g.refused) == 2
    assert warning is not None and "\n" not in warning
    assert warning.startswith("uam-fc: warning: real-time policy refused: SCHED_FIFO 50 (not permitted)")
    for needed in ("RLIMIT_RTPRIO", "CAP_SYS_NICE", "ulimit -r 50", "LimitRTPRIO=50", "setcap cap_sys_nice"):
        assert needed in warning, needed
    for needed in ("mlockall", "RLIMIT_MEMLOCK", "ulimit -l", "LimitMEMLOCK="):
        assert needed in warning, needed


@linux
def test_priority_zero_asks_for_nothing(monkeypatch):
    monkeypatch.setattr(os, "sched_setscheduler", _refuse)  # would warn if asked
    monkeypatch.setattr(realtime, "_libc", lambda: _NoLibc())
    g, warning = apply_policy(0)
    assert warning is None and g.scheduler == "SCHED_OTHER" and not g.mlock and g.refused == []
    with pytest.raises(ValueError):
        apply_policy(100)


@linux
def test_granted_policy_in_a_thread_of_its_own():
    """Where permitted (root here), SCHED_FIFO and the pinning hold for the calling thread
    only: the other threads stay at the normal policy."""
    out = {}

    def body():
        g, warning = apply_policy(10, cpu=sorted(os.sched_getaffinity(0))[0], lock_memory=False)
        out["g"], out["w"] = g, warning
        out["tid"] = threading.get_native_id()
        if g.scheduler == "SCHED_FIFO":
            out["policy"] = os.sched_getscheduler(0)
            out["others"] = threads_above(1, exclude=out["tid"])

    t = threading.Thread(target=body)
    t.start()
    t.join(10)
    g = out["g"]
    if g.scheduler != "SCHED_FIFO":
        pytest.skip(f"SCHED_FIFO not permitted here: {out['w']}")
    assert out["w"] is None and g.priority == 10 and len(g.affinity) == 1
    assert out["policy"] == os.SCHED_FIFO
    assert out["others"] == []  # the main thread kept the normal policy
    assert os.sched_getscheduler(0) == os.SCHED_OTHER


def test_gc_pacer_collects_between_ticks_and_counts():
    pacer = GcPacer()
    pacer.start()
    try:
        assert not gc.isenabled()
        for _ in range(50):
            for _ in range(200):  # cyclic garbage: only a collection frees it
                a = []
                a.append(a)
            del a
            pacer.after_tick()
        assert pacer.collections >= 1 and pacer.max_s > 0.0
    finally:
        pacer.stop()
    assert gc.isenabled()
    s = LoopPolicy(realtime.Granted(), pacer).summary()
    assert s["gc"] == "paced" and s["gc_collections"] == pacer.collections and s["gc_max_s"] == pacer.max_s
    assert set(s) >= {"scheduler", "priority", "affinity", "mlock", "refused", "threads_at_or_above_loop"}


@linux
def test_uam_fc_asks_by_default_in_real_time_only_and_warns_once(monkeypatch, capsys):
    from uam_fc.onboard.cli import _apply_policy, build_parser

    monkeypatch.setattr(os, "sched_setscheduler", _refuse)
    monkeypatch.setattr(realtime, "_libc", lambda: _NoLibc())
    assert _apply_policy(build_parser().parse_args([])) is None  # lockstep: nothing asked
    assert _apply_policy(build_parser().parse_args(["--realtime", "--rt-priority", "0"])) is None
    assert capsys.readouterr().err == ""
    pol = _apply_policy(build_parser().parse_args(["--realtime"]))
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "SCHED_FIFO 50 (not permitted)" in err[0]
    # refused scheduling, but the collections are still kept out of the ticks
    assert pol.granted.scheduler == "SCHED_OTHER" and pol.granted.asked["priority"] == 50
    assert pol.pacer is not None
    s = pol.summary()
    assert s["refused"] and s["gc"] == "paced" and s["threads_at_or_above_loop"] == 0


def test_uam_sitl_gives_the_plant_one_priority_below_the_controller():
    from uam_sitl.cli import build_parser, plant_policy_args

    def plant(*argv):
        return plant_policy_args(build_parser().parse_args(["m.yaml", *argv]))

    assert plant() == []  # lockstep
    assert plant("--realtime") == ["--rt-priority", str(realtime.DEFAULT_PRIORITY - 1)]
    assert plant("--realtime", "--rt-priority", "70") == ["--rt-priority", "69"]
    assert plant("--realtime", "--rt-priority", "1") == ["--rt-priority", "1"]
    assert plant("--realtime", "--rt-priority", "0") == ["--rt-priority", "0"]


def test_the_plant_says_whether_it_kept_the_clock():
    from uam_sitl.plant_result import LatenessHistogram

    h = LatenessHistogram(1e-3)
    for late in (0.0, 2e-4, 5e-4):
        h.note(late)
    assert h.stats(0).kept_clock
    assert not h.stats(3).kept_clock  # skipped deadlines
    h.note(2.5e-3)  # a step more than a period late
    st = h.stats(0, {"scheduler": "SCHED_FIFO"})
    assert not st.kept_clock and st.late_steps == 1 and st.lateness_max_s == 2.5e-3
    assert st.policy == {"scheduler": "SCHED_FIFO"}
