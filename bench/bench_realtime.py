"""Real-time flight under load, with and without the real-time policy: a report, not a test.

    .venv/bin/python bench/bench_realtime.py [--quick] [--loads 0,1,2] [--priority 50]

Flies mission 1 in real time over the links (``uam-sitl config/missions/mission1.yaml
--realtime``: uam-plant and uam-fc as two processes, MAVLink/TCP + Zenoh on loopback) on a
quiet machine and next to N busy processes (``python -c 'while True: pass'`` children, one
per N, killed at the end), each with the default policy (uam-fc SCHED_FIFO ``--priority``,
memory locked, garbage collections paced; uam-plant one priority below) and without it
(``--rt-priority 0``: the normal policy for both). One row per flight:

* missed: the control loop's missed ticks (of all its ticks), from fc_summary.json;
* s->a p99 / max: the state-to-actuator latency (vehicle sample received to the commands sent);
* hold: ``hold_max_deviation_m``, pos RMS: ``pos_rms_error_m`` (metrics.json, physics-rate truth);
* policy: what uam-fc was granted (its summary's ``realtime``), and the plant's scheduler;
* plant clock: whether the plant kept its 1 kHz clock (late + skipped steps, worst lateness);
* judged: ``ok`` when metrics.json says completed, else its failure kinds.

``--quick``: a 5 s hover instead of mission 1 and loads 0 and 1, to check that the bench runs
(about a minute); the figures worth quoting come from a full run on an otherwise quiet machine.
Root (or CAP_SYS_NICE and a RLIMIT_RTPRIO) is needed for the policy to be granted; otherwise the
"policy" column says what the system refused.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MISSION1 = REPO / "config" / "missions" / "mission1.yaml"
QUICK_MISSION = f"""
mission:
  name: rt-quick
  vehicle: {REPO / "config" / "vehicle.yaml"}
  start: ground
  steps:
    - {{type: takeoff, altitude: 1.0, duration: 3.0}}
    - {{type: hold, duration: 2.0}}
world:
  seed: 3
"""


@contextlib.contextmanager
def busy(n: int):
    """``n`` child processes that spin on the CPU until the block ends."""
    kids = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    try:
        yield kids
    finally:
        for k in kids:
            k.kill()
        for k in kids:
            k.wait(10)


def fly(mission: Path, out: Path, priority: int, timeout_s: float) -> dict:
    """One real-time flight; the three summaries, or ``{"error": ...}``."""
    argv = [sys.executable, "-m", "uam_sitl.cli", str(mission), "--realtime", "--out", str(out)]
    argv += ["--no-figures", "--quiet", "--no-gcs", "--rt-priority", str(priority), "--timeout", str(timeout_s)]
    r = subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=timeout_s + 60)
    if not (out / "metrics.json").exists():  # a judged failure (exit 1) still has its metrics
        return {"error": (r.stderr.strip().splitlines() or [f"exit {r.returncode}"])[-1]}
    fc_err = out / "uam-fc.stderr.txt"
    return {
        "metrics": json.loads((out / "metrics.json").read_text()),
        "fc": json.loads((out / "fc_summary.json").read_text()),
        "plant": json.loads((out / "plant_summary.json").read_text()),
        "warning": next((ln for ln in fc_err.read_text().splitlines() if "warning: real-time" in ln), None)
        if fc_err.exists()
        else None,
    }


def _ms(x) -> str:
    return "-" if x is None else f"{x * 1e3:.2f}"


def _mm(x) -> str:
    return "-" if x is None else f"{x * 1e3:.1f}"


def policy_text(rt: dict | None) -> str:
    if not rt:
        return "normal"
    s = rt["scheduler"].replace("SCHED_", "") + (f" {rt['priority']}" if rt["priority"] else "")
    s += ", mlock" if rt["mlock"] else ""
    if rt.get("gc") == "paced":
        s += f", gc {rt['gc_collections']}x<={rt['gc_max_s'] * 1e3:.1f}ms"
    if rt.get("refused"):
        s += " (refused: " + "; ".join(rt["refused"]) + ")"
    return s


def row(load: int, priority: int, res: dict) -> str:
    head = f"{load:>4}  {'default' if priority else 'none':<8}"
    if "error" in res:
        return f"{head}  failed: {res['error']}"
    m, fc, pl = res["metrics"], res["fc"], res["plant"]
    sched = fc["timing"]["scheduler"] or {}
    lat = fc["timing"]["state_to_actuator_latency_s"]
    prt = pl.get("realtime") or {}
    plant_pol = (prt.get("policy") or {}).get("scheduler", "SCHED_OTHER").replace("SCHED_", "")
    judged = "ok" if m.get("completed") else ",".join(sorted({f["kind"] for f in m.get("failures", [])})) or "not done"
    kept = "kept" if prt.get("kept_clock") else f"late {prt.get('late_steps', '?')}+{prt.get('skipped_steps', '?')}"
    return (
        f"{head}  {sched.get('missed_ticks', '?'):>6}/{sched.get('ticks', '?'):<6}  {_ms(lat['p99_s']):>6} /"
        f"{_ms(lat['max_s']):>6}  {_mm(m.get('hold_max_deviation_m')):>6}  {_mm(m.get('pos_rms_error_m')):>6}  "
        f"{kept} (max {_ms(prt.get('lateness_max_s'))} ms, {plant_pol})  {judged:<14}  |  "
        f"{policy_text(fc.get('realtime'))}"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a 5 s hover, loads 0 and 1: check that it runs")
    ap.add_argument("--loads", default=None, help="busy processes per flight, comma-separated (default 0,1,2)")
    ap.add_argument("--priority", type=int, default=50, help="uam-fc's SCHED_FIFO priority (default %(default)s)")
    args = ap.parse_args(argv)
    loads = [int(x) for x in (args.loads or ("0,1" if args.quick else "0,1,2")).split(",")]
    with tempfile.TemporaryDirectory(prefix="bench-rt-") as tmp:
        tmp = Path(tmp)
        mission = MISSION1
        if args.quick:
            mission = tmp / "quick.yaml"
            mission.write_text(QUICK_MISSION)
        print(f"real-time flights of {mission.name}, {'quick' if args.quick else 'full'}; loads {loads}")
        print(
            "load  policy    missed/ticks   s->a p99/max ms  hold mm  RMS mm  plant clock (worst lateness)  "
            "judged          |  uam-fc policy granted"
        )
        warnings = set()
        for load in loads:
            for prio in (args.priority, 0):
                with busy(load):
                    res = fly(mission, tmp / f"l{load}p{prio}", prio, timeout_s=300.0)
                print(row(load, prio, res), flush=True)
                if res.get("warning"):
                    warnings.add(res["warning"])
        for w in sorted(warnings):
            print(w)
    return 0


if __name__ == "__main__":
    sys.exit(main())
