"""Two revisions side by side: same flights bit for bit, and speed within noise.

A report, not a test: prints what it finds and exits 1 only when the flights differ.

    .venv/bin/python bench/compare_revisions.py BASE [--head DIR] [--runs 3] [--skip-speed]

``BASE`` is a git revision, checked out into a temporary worktree; the head is the working
tree this script lives in (or ``--head DIR``). Both run on this venv's interpreter with
their own ``src/`` and ``sitl/`` first on ``PYTHONPATH``, so only the code differs.

1. Identity: mission 1 and mission 2, in-process and in lockstep SITL over MAVLink + Zenoh
   (``uam-sitl --no-figures --no-gcs``), from both revisions. ``metrics.json`` must be equal
   in every field except wall-time ones, and every array of ``log.npz`` bit-identical.
2. Speed, interleaved run by run so both see the same machine: the in-process real-time
   factor of both missions and the lockstep real-time factor of mission 1 (``metrics.json``),
   and the ``FlightController.update`` tick median and p99, and the p99 of the ticks that ran
   the outer or arm loop too (``bench_fc.py --no-missions``). Medians of
   ``--runs`` and the head/base ratio of each, with the calibration line before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from calibration import calibration_us

REPO = Path(__file__).resolve().parents[1]
MISSIONS = ("mission1", "mission2")
TRANSPORTS = ("inproc", "mavlink")
#: metrics.json fields that time the machine (or read its clock), not the flight
WALL_KEYS = ("wall_time_s", "real_time_factor", "launch_wall_time_s", "last_rx_monotonic_s")
#: metrics.json fields that name a file of the run: compared by file name
PATH_KEYS = ("tlog",)


def _env(checkout: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(checkout / "src"), str(checkout / "sitl")])
    return env


def fly(checkout: Path, mission: str, transport: str, out: Path) -> dict:
    """Fly one shipped mission from ``checkout``; its metrics.json."""
    cmd = [
        sys.executable,
        "-m",
        "uam_sitl.cli",
        str(checkout / "config" / "missions" / f"{mission}.yaml"),
        "--transport",
        transport,
        "--out",
        str(out),
        "--no-figures",
        "--quiet",
        "--no-gcs",
    ]
    subprocess.run(
        cmd,
        cwd=checkout,
        env=_env(checkout),
        check=False,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        timeout=600,
    )
    return json.loads((out / "metrics.json").read_text())


def _flat(d, pre=""):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _flat(v, f"{pre}.{k}" if pre else k)
    else:
        yield pre, d


def _same_array(a: np.ndarray, b: np.ndarray) -> bool:
    """Bit for bit: the same dtype, shape and bytes (NaN payloads and text columns alike)."""
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def differences(a: Path, b: Path) -> list[str]:
    """What differs between two output folders: metrics (wall time aside) and log arrays."""

    def load(folder: Path) -> dict:
        flat = dict(_flat(json.loads((folder / "metrics.json").read_text())))
        return {k: Path(v).name if k.split(".")[-1] in PATH_KEYS and isinstance(v, str) else v for k, v in flat.items()}

    ma, mb = load(a), load(b)
    out = [
        f"metrics.{k}: {ma.get(k)!r} vs {mb.get(k)!r}"
        for k in sorted(set(ma) | set(mb))
        if k.split(".")[-1] not in WALL_KEYS and ma.get(k, "<missing>") != mb.get(k, "<missing>")
    ]
    with np.load(a / "log.npz") as la, np.load(b / "log.npz") as lb:
        for k in sorted(set(la.files) | set(lb.files)):
            if k not in la.files or k not in lb.files:
                out.append(f"log.{k}: only in one")
            elif not _same_array(la[k], lb[k]):
                out.append(f"log.{k}: differs")
    return out


#: bench_fc.py's lines: which tick figures the comparison reads from which line
_TICK_LINES = {"all ticks": ("tick p50", "tick p99"), "with outer/arm loops": (None, "outer p99")}


def tick_costs_us(checkout: Path) -> dict[str, float]:
    """The tick's median and p99, and the p99 of the ticks that also ran the outer or arm
    loop (us), from one ``bench_fc.py --no-missions`` run of ``checkout``."""
    text = subprocess.run(
        [sys.executable, str(checkout / "bench" / "bench_fc.py"), "--no-missions"],
        cwd=checkout,
        env=_env(checkout),
        capture_output=True,
        text=True,
        timeout=600,
    ).stdout
    out = {}
    for line, (p50_name, p99_name) in _TICK_LINES.items():
        m = re.search(re.escape(line) + r"\s+median\s+([0-9.]+)\s+p90\s+[0-9.]+\s+p99\s+([0-9.]+)", text)
        for name, group in ((p50_name, 1), (p99_name, 2)):
            if name is not None:
                out[name] = float(m.group(group)) if m else float("nan")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("base", help="git revision to compare against")
    ap.add_argument("--head", type=Path, default=REPO, help="checkout of the new code (default: this one)")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--skip-speed", action="store_true")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="uam-rev-") as tmp_s:
        tmp = Path(tmp_s)
        base = tmp / "base"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(base), args.base], cwd=REPO, check=True)
        try:
            checkouts = {"base": base, "head": args.head.resolve()}
            print(f"calibration: 1000 float multiplications take {calibration_us():.1f} us", flush=True)
            # 1. identity
            n_diff = 0
            speed: dict[tuple[str, str], list[float]] = {}
            for m in MISSIONS:
                for t in TRANSPORTS:
                    res = {}
                    for name, co in checkouts.items():
                        res[name] = fly(co, m, t, tmp / name / f"{m}_{t}")
                        speed.setdefault((name, f"{m} {t}"), []).append(res[name]["real_time_factor"])
                    d = differences(tmp / "base" / f"{m}_{t}", tmp / "head" / f"{m}_{t}")
                    n_diff += len(d)
                    print(
                        f"{m} {t}: "
                        + (
                            "identical (metrics but wall time, every log array)"
                            if not d
                            else f"{len(d)} differences: " + "; ".join(d[:6])
                        ),
                        flush=True,
                    )
            # 2. speed, interleaved
            if not args.skip_speed:
                runs = [(m, "inproc") for m in MISSIONS] + [("mission1", "mavlink")]
                for _ in range(args.runs - 1):
                    for m, t in runs:
                        for name, co in checkouts.items():
                            rtf = fly(co, m, t, tmp / "speed" / name)["real_time_factor"]
                            speed[(name, f"{m} {t}")].append(rtf)
                ticks = {name: [] for name in checkouts}
                for _ in range(args.runs):
                    for name, co in checkouts.items():
                        ticks[name].append(tick_costs_us(co))
                print(f"\nspeed, medians of {args.runs} interleaved runs (head/base ratio):")
                for m, t in runs:
                    b, h = (statistics.median(speed[(n, f"{m} {t}")]) for n in ("base", "head"))
                    print(f"  real-time factor {m} {t:8s} base {b:6.2f}  head {h:6.2f}  ratio {h / b:.3f}")
                for fig in ("tick p50", "tick p99", "outer p99"):
                    b, h = (statistics.median(r[fig] for r in ticks[n]) for n in ("base", "head"))
                    print(f"  FlightController {fig:10s}  base {b:6.1f}  head {h:6.1f} us  ratio {h / b:.3f}")
                print(f"calibration: 1000 float multiplications take {calibration_us():.1f} us")
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=REPO, check=False)
    print("IDENTICAL" if n_diff == 0 else f"DIFFERENT: {n_diff} differences")
    return 0 if n_diff == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
