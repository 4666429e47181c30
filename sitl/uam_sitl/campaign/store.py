"""A campaign's results on disk, consistent at every moment.

Layout of the output folder::

    campaign.json          what campaign this is (file, its sha256, runs in all)
    results/RUN.json       one finished run's row, written atomically (temporary file, rename)
    runs.parquet, runs.csv every row so far, sorted by run id, rewritten atomically

A run is on disk once, or not at all: a killed campaign leaves whole rows and tables that
hold a subset of them, never a half-written file. ``--resume`` reads ``results/`` and skips
every run whose row is there with the same scenario (its ``scenario_sha``).
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

__all__ = ["ResultStore", "atomic_write_text", "rows_table"]

_INT_COLUMNS = ("run", "index", "grid", "seed", "worker_pid")


def atomic_write_text(path: Path, text: str) -> None:
    _atomic(path, lambda tmp: Path(tmp).write_text(text))


def _atomic(path: Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def rows_table(rows: list[dict]):
    """The rows as a ``pyarrow.Table``: one column per key of any row, in first-seen order,
    ints for the id columns, bools, floats for numbers, strings otherwise; missing -> null."""
    import pyarrow as pa

    names: list[str] = []
    seen = set()
    for r in rows:
        for k in r:
            if k not in seen:
                seen.add(k)
                names.append(k)
    cols = {}
    for k in names:
        vals = [r.get(k) for r in rows]
        present = [v for v in vals if v is not None]
        if k in _INT_COLUMNS:
            cols[k] = pa.array(vals, type=pa.int64())
        elif present and all(isinstance(v, bool) for v in present):
            cols[k] = pa.array(vals, type=pa.bool_())
        elif present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
            cols[k] = pa.array([None if v is None else float(v) for v in vals], type=pa.float64())
        else:
            cols[k] = pa.array(
                [None if v is None else (v if isinstance(v, str) else json.dumps(v)) for v in vals], type=pa.string()
            )
    return pa.table(cols)


class ResultStore:
    def __init__(self, out_dir: Path):
        self.out_dir = Path(out_dir)
        self.results_dir = self.out_dir / "results"

    # -- the campaign's identity -------------------------------------------------------
    def read_identity(self) -> dict | None:
        p = self.out_dir / "campaign.json"
        return json.loads(p.read_text()) if p.exists() else None

    def write_identity(self, identity: dict) -> None:
        atomic_write_text(self.out_dir / "campaign.json", json.dumps(identity, indent=1) + "\n")

    # -- rows --------------------------------------------------------------------------
    def load(self) -> dict[int, dict]:
        """Every row on disk by run id (a file that does not parse is not a row: it cannot
        be half-written, but a hand-edited one is ignored rather than trusted)."""
        rows = {}
        if self.results_dir.is_dir():
            for p in sorted(self.results_dir.glob("*.json")):
                try:
                    row = json.loads(p.read_text())
                except (OSError, ValueError):
                    continue
                if isinstance(row, dict) and isinstance(row.get("run"), int):
                    rows[row["run"]] = row
        return rows

    def add(self, row: dict) -> None:
        atomic_write_text(self.results_dir / f"{row['run']:06d}.json", json.dumps(row) + "\n")

    def write_tables(self, rows: list[dict]) -> None:
        import pyarrow.csv as pacsv
        import pyarrow.parquet as pq

        table = rows_table(sorted(rows, key=lambda r: r["run"]))
        _atomic(self.out_dir / "runs.parquet", lambda tmp: pq.write_table(table, tmp))
        _atomic(self.out_dir / "runs.csv", lambda tmp: pacsv.write_csv(table, tmp))
