"""Campaign executors: the same rows on every executor, nothing lost or duplicated when a
worker dies, ``--resume`` after Ctrl-C or a kill flies only what is missing, and what is on
disk is consistent at every moment (issue #14, item 5).

The campaign is tests/data/campaign/executors.yaml: 6 runs of the short_hold mission (cut
to 1.8 s). The reference is the local pool with 2 workers; every other way of running it
must give the same runs.parquet rows, column for column with ``==`` (the runs are
deterministic: same scenario, same plant seed, same arithmetic), except the columns that
name the machine and the moment (``worker.NONDETERMINISTIC``): a Dask scheduler with two
``dask worker`` processes, a pool whose worker is killed (rebuilt, its runs flown again), a
Dask worker killed (its runs moved to the other), and the runs resumed on one worker after
the campaign process was killed. One Dask scheduler and two single-threaded workers on
127.0.0.1 serve every Dask test of the module. ``--dask local`` (a LocalCluster) is not
flown here: it is Dask's own scheduler and workers again, at 5-10 s of start-up
(bench/bench_campaign.py flies it). Every process a test starts is in a session of its
own, and its whole group is killed at teardown.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import psutil
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from uam_sitl.campaign.cli import main as campaign_main
from uam_sitl.campaign.worker import NONDETERMINISTIC

from helpers import REPO

pytestmark = pytest.mark.wallclock  # child processes, a Dask cluster, workers and campaigns killed mid-run

CAMPAIGN = REPO / "tests" / "data" / "campaign" / "executors.yaml"
N_RUNS = 6
DEADLINE_S = 90.0  # a guard against a hung process, far above what any step takes (~5 s)
POLL_S = 0.02
ENV = {
    **os.environ,
    "PYTHONPATH": os.pathsep.join(
        [str(REPO / "src"), str(REPO / "sitl")] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])
    ),
}
CLI = [sys.executable, "-m", "uam_sitl.campaign.cli", str(CAMPAIGN), "--quiet", "--no-figures"]
# The CLI with the tables rewritten after every row (CHECKPOINT_S = 0), so that the
# consistency test reads runs.parquet while it is being replaced, not only at the end.
CLI_EVERY_ROW = [
    sys.executable,
    "-c",
    "import sys; import uam_sitl.campaign.driver as d; d.CHECKPOINT_S = 0.0; "
    "from uam_sitl.campaign.cli import main; sys.exit(main(sys.argv[1:]))",
    str(CAMPAIGN),
    "--quiet",
    "--no-figures",
]


# -- helpers ------------------------------------------------------------------------------
def _fly(out: Path, *args: str) -> int:
    """The CLI in this process (no interpreter to start); its exit code."""
    return campaign_main([str(CAMPAIGN), "--out", str(out), "--quiet", "--no-figures", *args])


def _parquet(out: Path, **kw):
    """runs.parquet as it is now. Read from its bytes: pyarrow given the path opens the file
    more than once, and a table replaced in between reads as a broken one ("Page was
    smaller than expected", 37 of 660 reads racing the store's atomic rewrite)."""
    return pq.read_table(pa.BufferReader((out / "runs.parquet").read_bytes()), **kw)


def _rows(out: Path) -> list[dict]:
    return sorted(_parquet(out).to_pylist(), key=lambda r: r["run"])


def _comparable(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in NONDETERMINISTIC} for r in rows]


def _result_files(out: Path) -> dict[int, Path]:
    return {int(p.stem): p for p in (out / "results").glob("*.json")}


def _consistent(out: Path) -> set[int]:
    """Check what is on disk now; the runs in results/. Every results/RUN.json parses and
    holds run RUN; runs.parquet (read first: it only grows after results/) holds each run at
    most once, each with the scenario of its results/ file."""
    table = None
    if (out / "runs.parquet").exists():
        table = _parquet(out, columns=["run", "scenario_sha"]).to_pylist()
    shas = {}
    for run, p in _result_files(out).items():
        row = json.loads(p.read_text())
        assert row["run"] == run, p
        shas[run] = row["scenario_sha"]
    if table is not None:
        runs = [r["run"] for r in table]
        assert len(runs) == len(set(runs)), f"a run twice in runs.parquet: {sorted(runs)}"
        assert {r["run"]: r["scenario_sha"] for r in table}.items() <= shas.items()
    return set(shas)


def _wait_for(what: str, cond, proc: subprocess.Popen | None = None, deadline_s: float = DEADLINE_S):
    t_end = time.monotonic() + deadline_s
    while True:
        value = cond()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the process ended (exit code {proc.returncode}) before {what}")
        if time.monotonic() > t_end:
            raise AssertionError(f"no {what} within {deadline_s} s")
        time.sleep(POLL_S)


def _kill_group(proc: subprocess.Popen) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)  # its session: the process and any child it left
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=10)


def _sigint_default() -> None:
    """In the child before it starts: SIGINT back to its default. A shell without job control
    starts background jobs with SIGINT ignored, and Python keeps an inherited SIG_IGN (no
    KeyboardInterrupt): a suite started in the background would see Ctrl-C do nothing."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@contextlib.contextmanager
def _started(argv: list[str], log: Path):
    """``argv`` in a session of its own (its group killed on the way out), output to ``log``."""
    with open(log, "wb") as f:
        proc = subprocess.Popen(
            argv,
            cwd=REPO,
            env=ENV,
            stdout=f,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=_sigint_default,
        )
    try:
        yield proc
    finally:
        _kill_group(proc)


def _ended(proc: subprocess.Popen, log: Path) -> int:
    try:
        return proc.wait(timeout=DEADLINE_S)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"still running after {DEADLINE_S} s: {log.read_text()[-2000:]}") from None


def _assert_complete(out: Path, reference: list[dict]) -> None:
    """Every run once in results/, and the final table equal to the reference's."""
    assert sorted(_result_files(out)) == list(range(N_RUNS))
    assert _consistent(out) == set(range(N_RUNS))
    assert _comparable(_rows(out)) == _comparable(reference)


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


# -- fixtures ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> list[dict]:
    """The campaign on the local pool with 2 workers: the rows every other run must give."""
    out = tmp_path_factory.mktemp("ref")
    assert _fly(out, "--workers", "2") == 0
    rows = _rows(out)
    assert [r["run"] for r in rows] == list(range(N_RUNS))
    assert all(r["status"] == "ok" and r["completed"] for r in rows), [r["error"] for r in rows]
    assert len({r["worker_pid"] for r in rows}) == 2  # both workers flew
    return rows


class DaskCluster:
    def __init__(self, address: str, workers: list[subprocess.Popen], logs: list[Path]):
        self.address, self.workers, self.logs = address, workers, logs

    def worker_pids(self) -> set[int]:
        return {w.pid for w in self.workers}


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A ``dask scheduler`` and two ``dask worker`` processes (1 thread each, no nanny: the
    process started is the worker) on 127.0.0.1, up within a deadline, killed at teardown."""
    from distributed import Client

    d = tmp_path_factory.mktemp("dask")
    file = d / "scheduler.json"
    with contextlib.ExitStack() as stack:
        stack.enter_context(
            _started(
                [
                    sys.executable,
                    "-m",
                    "distributed.cli.dask_scheduler",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    "0",
                    "--no-dashboard",
                    "--scheduler-file",
                    str(file),
                ],
                d / "scheduler.log",
            )
        )

        def address():
            with contextlib.suppress(OSError, ValueError, KeyError):
                return json.loads(file.read_text())["address"]
            return None

        addr = _wait_for("scheduler file", address, deadline_s=60.0)
        assert addr.startswith("tcp://127.0.0.1:"), addr
        workers, logs = [], []
        for i in range(2):
            logs.append(d / f"worker{i}.log")
            workers.append(
                stack.enter_context(
                    _started(
                        [
                            sys.executable,
                            "-m",
                            "distributed.cli.dask_worker",
                            addr,
                            "--host",
                            "127.0.0.1",
                            "--nthreads",
                            "1",
                            "--nworkers",
                            "1",
                            "--no-nanny",
                            "--no-dashboard",
                            "--death-timeout",
                            "60",
                        ],
                        logs[-1],
                    )
                )
            )
        with Client(addr, timeout="60s") as client:
            client.wait_for_workers(2, timeout=60)
        yield DaskCluster(addr, workers, logs)


# -- 1. every executor and number of workers gives the same rows -----------------------
def test_dask_scheduler_gives_the_rows_of_the_pool(reference, dask_cluster, tmp_path):
    assert _fly(tmp_path, "--dask", dask_cluster.address, "--workers", "2") == 0
    rows = _rows(tmp_path)
    assert {r["worker_pid"] for r in rows} <= dask_cluster.worker_pids()  # flown on the Dask workers
    assert _comparable(rows) == _comparable(reference)
    assert _summary(tmp_path)["campaign"]["executor"] == f"dask {dask_cluster.address}"


# -- 2. a worker killed mid-campaign: nothing lost, nothing twice --------------------------
@contextlib.contextmanager
def _flying(out: Path, *args: str):
    """The CLI in a thread of this process (its executor's processes are this process's
    children); on the way out, its exit code must come within the deadline."""
    pool = ThreadPoolExecutor(1)
    fut = pool.submit(_fly, out, *args)
    try:
        yield fut
    except BaseException:
        with contextlib.suppress(Exception):  # let it end before the next test starts flying
            fut.result(timeout=DEADLINE_S)
        raise
    finally:
        pool.shutdown(wait=False)
    assert fut.result(timeout=DEADLINE_S) == 0


def _first_result(out: Path, fut) -> int:
    def seen():
        if fut.done():
            raise AssertionError(f"the campaign ended (exit code {fut.result()}) before its first result")
        return len(_result_files(out))

    return _wait_for("first result", seen)


def test_pool_worker_killed_loses_and_duplicates_nothing(reference, tmp_path):
    out = tmp_path / "out"
    older = {c.pid for c in psutil.Process().children()}  # a previous pool's workers may still be leaving
    with _flying(out, "--workers", "2") as fut:
        n_before = _first_result(out, fut)
        workers = [
            c for c in psutil.Process().children() if c.pid not in older and "spawn_main" in " ".join(c.cmdline())
        ]
        assert len(workers) == 2, workers
        workers[0].kill()
    assert n_before < N_RUNS  # the kill came mid-campaign
    _assert_complete(out, reference)
    pids = {r["worker_pid"] for r in _rows(out)}
    assert pids - {p.pid for p in workers}, "no run was flown again on the rebuilt pool"


def test_dask_worker_killed_loses_and_duplicates_nothing(reference, dask_cluster, tmp_path):
    # The last Dask test: the killed worker is not restarted.
    out = tmp_path / "out"
    victim, survivor = dask_cluster.workers
    with _flying(out, "--dask", dask_cluster.address, "--workers", "2") as fut:
        n_before = _first_result(out, fut)
        victim.send_signal(signal.SIGKILL)
        victim.wait(timeout=10)
    assert n_before < N_RUNS
    _assert_complete(out, reference)
    pids = {r["worker_pid"] for r in _rows(out)}
    assert survivor.pid in pids and pids <= dask_cluster.worker_pids()


# -- 3. --resume after Ctrl-C flies only what is missing -----------------------------------
def test_resume_after_ctrl_c_flies_only_the_missing_runs(reference, tmp_path):
    log = tmp_path / "cli.log"
    out = tmp_path / "out"
    with _started(CLI + ["--out", str(out), "--workers", "2"], log) as proc:
        _wait_for("first result", lambda: _result_files(out), proc)
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C reaches the terminal's whole process group
        assert _ended(proc, log) == 130, log.read_text()[-2000:]
    on_disk = {run: (p.stat().st_mtime_ns, p.read_bytes()) for run, p in _result_files(out).items()}
    assert 1 <= len(on_disk) < N_RUNS, sorted(on_disk)
    assert _consistent(out) == set(on_disk)
    assert all(json.loads(b)["status"] == "ok" for _, b in on_disk.values())  # no run recorded as interrupted
    interrupted = _summary(out)["campaign"]
    assert interrupted["interrupted"] and interrupted["runs_on_disk"] == len(on_disk)

    assert _fly(out, "--workers", "2", "--resume") == 0
    campaign = _summary(out)["campaign"]
    assert campaign["runs_flown_now"] == N_RUNS - len(on_disk)
    assert campaign["complete"] and not campaign["interrupted"]
    files = _result_files(out)
    assert {run: (files[run].stat().st_mtime_ns, files[run].read_bytes()) for run in on_disk} == on_disk
    _assert_complete(out, reference)


# -- 4. what is on disk is consistent while running and after a kill -----------------------
def test_partial_results_consistent_while_running_and_after_sigkill(reference, tmp_path):
    log = tmp_path / "cli.log"
    out = tmp_path / "out"
    polls = 0
    with _started(CLI_EVERY_ROW + ["--out", str(out), "--workers", "2"], log) as proc:

        def tables_rewritten():
            nonlocal polls
            polls += 1
            _consistent(out)
            return (out / "runs.parquet").exists() and _parquet(out, columns=["run"]).num_rows >= 2

        _wait_for("runs.parquet rewritten with two rows", tables_rewritten, proc)
        children = psutil.Process(proc.pid).children(recursive=True)
        os.kill(proc.pid, signal.SIGKILL)  # the campaign process itself, not its workers
        proc.wait(timeout=10)
        for c in children:  # its orphaned workers fly on, but nothing writes their rows
            with contextlib.suppress(psutil.Error):
                c.kill()
    assert polls > 10  # results/ was read again and again while runs were landing
    assert (out / "runs.parquet").exists()
    killed = _consistent(out)
    assert 1 <= len(killed) < N_RUNS, sorted(killed)
    # Resumed on one worker: its rows must be those the reference flew on two.
    assert _fly(out, "--workers", "1", "--resume") == 0
    assert _summary(out)["campaign"]["runs_flown_now"] == N_RUNS - len(killed)
    _assert_complete(out, reference)
    assert len({r["worker_pid"] for r in _rows(out) if r["run"] not in killed}) == 1
