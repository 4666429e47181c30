"""The real-time policy of a loop thread: what is asked, what the system granted, one warning.

:func:`apply_policy` is called by the thread that runs a real-time loop (``uam-fc``'s control
loop, ``uam-plant``'s physics loop) once its links are open, so the threads those created
(Zenoh's runtime, the ground-station link) keep the normal policy: Linux applies a scheduling
policy and an affinity per thread, and a thread inherits them only from the thread that
creates it. It asks for, each independently:

* ``SCHED_FIFO`` at ``priority`` (1-99; 0: the normal policy): the loop preempts every normal
  thread when its tick is due. Needs ``RLIMIT_RTPRIO >= priority`` or ``CAP_SYS_NICE``;
* the loop pinned to one CPU (``cpu``), with ``os.sched_setaffinity``;
* every page of the process locked in memory (``mlockall(MCL_CURRENT | MCL_FUTURE)``), so a
  tick never waits on a page fault to disk. Needs ``RLIMIT_MEMLOCK`` covering the process or
  ``CAP_IPC_LOCK``.

What the system refuses is left out and named in ONE warning line, with how to grant it
(``ulimit -r`` / ``LimitRTPRIO=`` / ``setcap cap_sys_nice``; ``ulimit -l`` / ``LimitMEMLOCK=``).
The returned :class:`Granted` is what the loop really runs with, for its summary.

:class:`GcPacer` keeps the cyclic garbage collector out of the ticks: the start-up objects
frozen (``gc.freeze``: never scanned again), automatic collections off during the loop, and a
young-generation collection run after a tick (once the allocations since the last one reach
the collector's own threshold), timed; the count and the worst time go in the summary.
"""

from __future__ import annotations

import ctypes
import dataclasses
import gc
import os
import sys
import threading
import time
from dataclasses import dataclass, field

__all__ = ["DEFAULT_PRIORITY", "Granted", "GcPacer", "apply_policy", "threads_above", "policy_of_thread"]

#: ``uam-fc --realtime`` asks for SCHED_FIFO at this priority unless told otherwise: the
#: middle of the range, above the kernel's default threaded IRQs (50 too, but those win ties
#: by running first) and below the watchdogs and migration threads (99).
DEFAULT_PRIORITY = 50
_MCL_CURRENT, _MCL_FUTURE = 1, 2


@dataclass
class Granted:
    """The policy a loop runs with (JSON-ready with :func:`dataclasses.asdict`).

    ``scheduler``: ``"SCHED_FIFO"`` or ``"SCHED_OTHER"``; ``priority``: its priority (0 for
    SCHED_OTHER); ``affinity``: the CPUs the loop may run on (None: not pinned, all of them);
    ``mlock``: the memory locked; ``gc``: ``"paced"`` (:class:`GcPacer`) or ``"automatic"``;
    ``refused``: what was asked and refused, one short phrase each; ``asked``: the request."""

    scheduler: str = "SCHED_OTHER"
    priority: int = 0
    affinity: list[int] | None = None
    mlock: bool = False
    gc: str = "automatic"
    refused: list[str] = field(default_factory=list)
    asked: dict = field(default_factory=dict)
    gc_collections: int = 0
    gc_max_s: float = 0.0

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def _libc():
    try:
        return ctypes.CDLL(None, use_errno=True)
    except OSError:
        return None


def _rlimit(name: str) -> str:
    try:
        import resource

        soft, _ = resource.getrlimit(getattr(resource, name))
    except (ImportError, AttributeError, OSError):
        return "?"
    return "unlimited" if soft == -1 or soft == getattr(resource, "RLIM_INFINITY", -1) else str(soft)


def apply_policy(
    priority: int, cpu: int | None = None, *, lock_memory: bool = True, who: str = "uam-fc"
) -> tuple[Granted, str | None]:
    """Ask for the policy for the calling thread (and ``mlockall`` for the process); returns
    what was granted and the one warning line (None when all was granted). ``priority`` 0:
    the normal policy (nothing asked but the affinity). Never raises for a refusal."""
    g = Granted(asked={"priority": priority, "cpu": cpu, "mlock": bool(lock_memory) and priority > 0})
    fixes: list[str] = []
    if not 0 <= priority <= 99:
        raise ValueError(f"real-time priority {priority}: 0 (off) or 1..99")
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            g.scheduler, g.priority = "SCHED_FIFO", priority
        except (AttributeError, OSError) as exc:
            g.refused.append(f"SCHED_FIFO {priority} ({_reason(exc)})")
            fixes.append(
                f"RLIMIT_RTPRIO >= {priority} (now {_rlimit('RLIMIT_RTPRIO')}) or CAP_SYS_NICE: "
                f"`ulimit -r {priority}`, LimitRTPRIO={priority} in the systemd unit, "
                "or `setcap cap_sys_nice+ep` on the interpreter"
            )
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {int(cpu)})
        except (AttributeError, OSError, ValueError) as exc:
            g.refused.append(f"CPU {cpu} ({_reason(exc)})")
            fixes.append(f"a CPU this process may use (os.sched_getaffinity: {_cpus()})")
    try:
        g.affinity = sorted(os.sched_getaffinity(0)) if cpu is not None else None
    except (AttributeError, OSError):
        g.affinity = None
    if lock_memory and priority > 0:
        libc = _libc()
        rc = -1 if libc is None or not hasattr(libc, "mlockall") else libc.mlockall(_MCL_CURRENT | _MCL_FUTURE)
        if rc == 0:
            g.mlock = True
        else:
            err = ctypes.get_errno() if libc is not None else 0
            g.refused.append(f"mlockall ({os.strerror(err) if err else 'not available'})")
            fixes.append(
                f"RLIMIT_MEMLOCK covering the process (now {_rlimit('RLIMIT_MEMLOCK')}) or CAP_IPC_LOCK: "
                "`ulimit -l unlimited`, LimitMEMLOCK=infinity in the systemd unit"
            )
    warning = None
    if g.refused:
        warning = (
            f"{who}: warning: real-time policy refused: {', '.join(g.refused)}; running {g.scheduler}"
            f"{'' if g.scheduler == 'SCHED_OTHER' else f' {g.priority}'}; to grant it give {'; '.join(fixes)}"
        )
    return g, warning


def _reason(exc: BaseException) -> str:
    if isinstance(exc, PermissionError):
        return "not permitted"
    if isinstance(exc, AttributeError):
        return f"not available on {sys.platform}"
    return str(getattr(exc, "strerror", None) or exc)


def _cpus() -> str:
    try:
        return ",".join(str(c) for c in sorted(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return "?"


def policy_of_thread(tid: int) -> tuple[int, int] | None:
    """``(policy, priority)`` of the thread ``tid`` of this process (a native id), or None
    when it cannot be read."""
    try:
        return os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority
    except (AttributeError, OSError):
        return None


def threads_above(priority: int, exclude: int | None = None) -> list[int]:
    """Native ids of this process's threads (but ``exclude``) running a real-time policy at
    ``priority`` or above: the ground-station thread, the logging and the link threads must
    never be among them. Reads ``/proc/self/task`` (Linux); elsewhere an empty list."""
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return []
    out = []
    for tid in tids:
        if tid == exclude:
            continue
        p = policy_of_thread(tid)
        if p is not None and p[0] in (getattr(os, "SCHED_FIFO", -1), getattr(os, "SCHED_RR", -1)) and p[1] >= priority:
            out.append(tid)
    return out


class GcPacer:
    """The garbage collector run between ticks, not inside them (module docstring).

    :meth:`start` freezes what start-up allocated and turns the automatic collector off;
    :meth:`after_tick` (a scheduler task after the control task, so after the commands went
    out) runs a generation-0 collection once the allocations since the last one reach
    generation 0's threshold, a generation-1 one when generation 1's count reaches its own,
    and times it; :meth:`stop` turns the collector back on. Thread: the loop's."""

    def __init__(self) -> None:
        self.collections = 0
        self.max_s = 0.0
        self._thr0, self._thr1, _ = gc.get_threshold()
        self._was_enabled = gc.isenabled()
        self._clock = time.perf_counter
        self.thread_id = None

    def start(self) -> None:
        gc.collect()
        gc.freeze()
        gc.disable()
        self.thread_id = threading.get_native_id()

    def after_tick(self, tick=None) -> None:
        count = gc.get_count()
        if count[0] < self._thr0:
            return
        gen = 1 if count[1] >= self._thr1 else 0
        t0 = self._clock()
        gc.collect(gen)
        dt = self._clock() - t0
        self.collections += 1
        if dt > self.max_s:
            self.max_s = dt

    def stop(self) -> None:
        if self._was_enabled:
            gc.enable()
        gc.unfreeze()

    def record(self, g: Granted) -> Granted:
        """``g`` with the collections counted so far."""
        g.gc, g.gc_collections, g.gc_max_s = "paced", self.collections, self.max_s
        return g


@dataclass
class LoopPolicy:
    """What a loop runs with: the :class:`Granted` policy and its :class:`GcPacer` (None: the
    automatic collector). :meth:`summary` is the summary's ``realtime`` section."""

    granted: Granted
    pacer: GcPacer | None = None

    def summary(self) -> dict:
        g = self.granted if self.pacer is None else self.pacer.record(self.granted)
        out = g.to_dict()
        tid = self.pacer.thread_id if self.pacer is not None else None
        out["threads_at_or_above_loop"] = len(threads_above(g.priority, exclude=tid)) if g.priority > 0 else 0
        return out
