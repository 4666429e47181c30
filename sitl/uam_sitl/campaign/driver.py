"""Run a campaign: build its tasks, skip what is on disk, send the rest to an executor,
store every row as it arrives, then write the tables, the summary and the figures.

:func:`run_campaign` is what ``uam-campaign`` calls; it returns the summary (its
``passed`` says whether the campaign's ``pass:`` criteria hold).
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

from .executors import dask_cluster, local_pool
from .scenario import RunTask, build_tasks
from .spec import CampaignSpec
from .store import ResultStore, atomic_write_text
from .summary import summarize, write_summary
from .worker import NONDETERMINISTIC

__all__ = ["CampaignOptions", "run_campaign", "CampaignError", "Progress"]

CHECKPOINT_S = 30.0  # rewrite runs.parquet/runs.csv at most this often while running


class CampaignError(RuntimeError):
    """The campaign cannot run as asked (an output folder of another campaign, ...)."""


@dataclass(frozen=True)
class CampaignOptions:
    out_dir: Path
    workers: int = os.cpu_count() or 1
    dask: str | None = None  # scheduler address or "local"
    resume: bool = False
    only: tuple | None = None  # run ids
    limit: int | None = None  # the first N runs
    keep: tuple | None = None  # overrides the campaign's keep:
    transport: str | None = None  # overrides the campaign's (and its variants') transport
    progress: bool = True
    figures: bool = True


class Progress:
    """One status line on stderr: runs done, live success rate, rate and ETA."""

    def __init__(self, total: int, enabled: bool, stream=None):
        self.total, self.enabled = total, enabled
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.t0 = time.perf_counter()
        self.done = self.ok = 0
        self.last_line = -1.0

    def update(self, row: dict) -> None:
        self.done += 1
        self.ok += bool(row.get("completed"))
        if not self.enabled:
            return
        now = time.perf_counter()
        if not self.tty and now - self.last_line < 10.0 and self.done < self.total:
            return
        self.last_line = now
        el = now - self.t0
        rate = self.done / el if el > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        frac = self.done / max(1, self.total)
        bar = "#" * int(25 * frac) + "." * (25 - int(25 * frac))
        eta_s = "--:--" if eta != eta else f"{int(eta // 60):d}:{int(eta % 60):02d}"
        text = (
            f"[{bar}] {self.done}/{self.total}  success {self.ok}/{self.done} "
            f"({100.0 * self.ok / self.done:.1f} %)  {rate * 3600:.0f} runs/h  ETA {eta_s}"
        )
        self.stream.write(("\r" + text) if self.tty else (text + "\n"))
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def run_folder(out: Path, run: int) -> Path:
    """Where a kept run's documents, log and figures go (``--keep all``, the worst K)."""
    return (Path(out) / "runs" / str(run)).resolve()


def _as_asked(tasks: list[RunTask], opts: CampaignOptions, keep_in: Path | None) -> list[RunTask]:
    """The tasks with the command line's transport, and kept (outputs and figures in
    ``runs/RUN/`` of ``keep_in``) when ``keep_in`` is given."""
    if opts.transport:
        tasks = [replace(t, transport=opts.transport) for t in tasks]
    if keep_in is not None:
        tasks = [replace(t, out_dir=str(run_folder(keep_in, t.run)), figures=True) for t in tasks]
    return tasks


def _identity(spec: CampaignSpec) -> dict:
    return {"campaign": str(spec.file), "name": spec.name, "sha256": spec.text_sha, "runs_total": spec.n_total}


def _selected(spec: CampaignSpec, opts: CampaignOptions) -> list[int]:
    ids = list(range(spec.n_total))
    if opts.only is not None:
        bad = [i for i in opts.only if not 0 <= i < spec.n_total]
        if bad:
            raise CampaignError(f"--only: run(s) {bad} not in 0..{spec.n_total - 1}")
        ids = sorted(set(opts.only))
    if opts.limit is not None:
        ids = ids[: opts.limit]
    return ids


def _execute(tasks: list[RunTask], opts: CampaignOptions):
    if opts.dask:
        return dask_cluster(tasks, opts.dask, opts.workers)
    return local_pool(tasks, opts.workers)


def run_campaign(spec: CampaignSpec, opts: CampaignOptions) -> dict:
    out = Path(opts.out_dir)
    store = ResultStore(out)
    ident = store.read_identity()
    existing = store.load()
    if existing and not opts.resume:
        raise CampaignError(f"{out} holds {len(existing)} runs already: --resume to go on with them, or another --out")
    if ident is not None and ident.get("campaign") != str(spec.file) and existing:
        raise CampaignError(f"{out} holds runs of {ident.get('campaign')}, not of {spec.file}")
    ids = _selected(spec, opts)
    keep = opts.keep or spec.keep
    tasks = _as_asked(build_tasks(spec, ids), opts, out if keep[0] == "all" else None)
    todo = [t for t in tasks if existing.get(t.run, {}).get("scenario_sha") != t.scenario_sha]
    stale = [t.run for t in todo if t.run in existing]
    store.write_identity(_identity(spec))
    rows = {r: existing[r] for r in ids if r in existing and r not in stale}
    progress = Progress(len(todo), opts.progress)
    if opts.progress and (rows or stale):
        print(
            f"uam-campaign: {len(rows)} of {len(ids)} runs on disk, {len(todo)} to fly"
            + (f" ({len(stale)} changed since)" if stale else ""),
            file=sys.stderr,
        )
    t0 = time.perf_counter()
    last = t0
    interrupted = False
    try:
        for row in _execute(todo, opts):
            if row["run"] in rows:
                continue  # a run reported twice (a worker presumed dead came back): the first one counts
            store.add(row)
            rows[row["run"]] = row
            progress.update(row)
            if time.perf_counter() - last > CHECKPOINT_S:
                store.write_tables(list(rows.values()))
                last = time.perf_counter()
    except KeyboardInterrupt:
        interrupted = True
    finally:
        progress.close()
        store.write_tables(list(rows.values()))
    wall = time.perf_counter() - t0
    campaign = {
        **_identity(spec),
        "file": str(spec.file),
        "seed": spec.seed,
        "out": str(out),
        "runs_selected": len(ids),
        "runs_on_disk": len(rows),
        "complete": len(rows) == spec.n_total,
        "interrupted": interrupted,
        "executor": f"dask {opts.dask}" if opts.dask else f"local pool x {opts.workers}",
        "workers": opts.workers,
        "wall_time_s": wall,
        "runs_flown_now": progress.done,
    }
    all_rows = [rows[k] for k in sorted(rows)]
    summary = summarize(
        all_rows,
        criteria=list(spec.criteria),
        rank_by=spec.rank_by,
        keep_worst=keep[1] if keep[0] == "worst" else 0,
        campaign=campaign,
    )
    if interrupted:
        write_summary(out, summary)
        raise KeyboardInterrupt
    if keep[0] == "worst" and keep[1] > 0 and summary.get("worst"):
        summary["worst_replay"] = _worst_replay(spec, summary["worst"], rows, out, opts, flown=progress.done)
    write_summary(out, summary)
    if opts.figures and all_rows:
        from .campaign_figures import write_campaign_figures

        write_campaign_figures(all_rows, out / "figures", metrics=_figure_metrics(spec))
    return summary


def _figure_metrics(spec: CampaignSpec) -> list[str] | None:
    names = [c.metric for c in spec.criteria if c.metric]
    if spec.rank_by:
        names.append(spec.rank_by)
    return list(dict.fromkeys(names)) or None


def _worst_replay(
    spec: CampaignSpec, worst: list[dict], rows: dict, out: Path, opts: CampaignOptions, flown: int
) -> dict:
    """:func:`_replay_worst`, or its record from an earlier call when nothing was flown since
    and the worst runs are the same ones (re-tabulating a finished campaign flies nothing)."""
    record = out / "worst_replay.json"
    ids = [w["run"] for w in worst]
    if flown == 0 and record.exists():
        try:
            old = json.loads(record.read_text())
        except ValueError:
            old = None
        if isinstance(old, dict) and old.get("runs") == ids:
            return old
    result = _replay_worst(spec, worst, rows, out, opts)
    atomic_write_text(record, json.dumps(result, indent=1) + "\n")
    return result


def _replay_worst(spec: CampaignSpec, worst: list[dict], rows: dict, out: Path, opts: CampaignOptions) -> dict:
    """Fly the worst runs again with their logs and figures kept (``runs/RUN/``), and check
    that each gives the row it gave in the campaign (the runs are deterministic)."""
    ids = [w["run"] for w in worst]
    tasks = _as_asked(build_tasks(spec, ids, validate=False), opts, out)
    mismatched = []
    for row in local_pool(tasks, min(opts.workers, len(tasks))):
        old = rows[row["run"]]
        diff = sorted(k for k in set(old) | set(row) if k not in NONDETERMINISTIC and old.get(k) != row.get(k))
        if diff:
            mismatched.append({"run": row["run"], "columns": diff[:10]})
    return {
        "runs": ids,
        "folders": [str(run_folder(out, r)) for r in ids],
        "identical": not mismatched,
        "mismatched": mismatched,
    }
