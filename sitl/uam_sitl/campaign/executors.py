"""Where a campaign's runs go: a local process pool, or a Dask cluster.

Both take the tasks and yield one row per task as runs finish, in any order (the store
sorts by run id). Neither is a scheduler of ours: the local one is
``concurrent.futures.ProcessPoolExecutor`` with the ``spawn`` start method (each worker a
fresh interpreter that builds its own MuJoCo model), the cluster one is Dask's
``distributed`` scheduler, which moves the runs of a worker that dies to the others.

* :func:`local_pool`: when a worker process dies, the pool is broken and every run in
  flight is lost with it; they are queued again on a new pool (at most ``max_attempts``
  times each, then recorded as ``status: error``). Runs already finished are never run
  again, so nothing is lost and nothing duplicated.
* :func:`dask_cluster`: ``address`` of a running scheduler (``tcp://host:8786``), or
  ``"local"`` for a ``LocalCluster`` of ``workers`` single-threaded worker processes on
  127.0.0.1. Each run is one task whose key is the run's scenario hash and id, so a
  result arriving twice (a worker thought dead that comes back) is still one row: the
  caller keeps the first.
"""

from __future__ import annotations

import multiprocessing
from collections import deque
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from .scenario import RunTask
from .worker import metrics_row, run_task, warm_up

__all__ = ["local_pool", "dask_cluster", "MAX_ATTEMPTS"]

MAX_ATTEMPTS = 3


def _lost(task: RunTask, why: str) -> dict:
    return metrics_row(task, None, "error", why, 0.0)


def local_pool(tasks: list[RunTask], workers: int, *, max_attempts: int = MAX_ATTEMPTS) -> Iterator[dict]:
    ctx = multiprocessing.get_context("spawn")
    pending = deque(tasks)
    attempts: dict[int, int] = {}
    window = 2 * max(1, workers)  # runs in flight: enough to keep the workers busy, few to lose
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=warm_up)
    inflight: dict = {}
    try:
        while pending or inflight:
            while pending and len(inflight) < window:
                t = pending.popleft()
                attempts[t.run] = attempts.get(t.run, 0) + 1
                inflight[pool.submit(run_task, t)] = t
            done, _ = wait(inflight, return_when=FIRST_COMPLETED)
            broken = False
            for f in done:
                t = inflight.pop(f)
                exc = f.exception()
                if exc is None:
                    yield f.result()
                elif isinstance(exc, BrokenProcessPool):
                    broken = True
                    inflight[f] = t  # handled with the others below
                else:  # run_task does not raise; this is the pool failing to pickle or to start
                    yield _lost(t, f"{type(exc).__name__}: {exc}")
            if broken:
                # A worker died: the pool cannot be used again, and every run in flight on it is
                # lost (which one killed it is not known). Requeue them, in order, on a new pool.
                retry = []
                for f, t in inflight.items():
                    if f.done() and f.exception() is None:
                        yield f.result()
                    elif attempts[t.run] >= max_attempts:
                        yield _lost(t, f"its worker process died {attempts[t.run]} times")
                    else:
                        retry.append(t)
                inflight.clear()
                pending.extendleft(reversed(sorted(retry, key=lambda t: t.run)))
                pool.shutdown(wait=False, cancel_futures=True)
                pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=warm_up)
    finally:
        _stop(pool, early=bool(pending or inflight))


def _stop(pool: ProcessPoolExecutor, early: bool) -> None:
    """Shut the pool down. Stopped early (Ctrl-C, the caller gone), its runs in flight are
    not wanted: without terminating the workers, each finishes its run and the one queued
    behind it (cancel_futures does not reach those) before the interpreter can exit."""
    procs = list((getattr(pool, "_processes", None) or {}).values()) if early else []
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:  # ProcessPoolExecutor.terminate_workers() from Python 3.14 on
        p.terminate()


def dask_cluster(tasks: list[RunTask], address: str, workers: int) -> Iterator[dict]:
    import logging

    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if address == "local":
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
    else:
        client = Client(address, timeout="30s")
    try:
        by_key = {}
        futures = []
        for t in tasks:
            f = client.submit(run_task, t, key=f"uam-run-{t.scenario_sha[:16]}-{t.run}", pure=False)
            by_key[f.key] = t
            futures.append(f)
        for f in as_completed(futures):
            t = by_key[f.key]
            try:
                yield f.result()
            except Exception as exc:  # KilledWorker after the scheduler's allowed failures, a lost connection
                yield _lost(t, f"{type(exc).__name__}: {exc}")
            f.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
