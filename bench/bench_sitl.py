"""SITL over the real links (MAVLink/TCP + Zenoh on 127.0.0.1): lockstep speed and real-time timing.

A report, not a test: prints the numbers beside the targets with PASS/MISS and exits 0
whatever it measures.

    .venv/bin/python bench/bench_sitl.py [--runs 3] [--rt-time 10] [--garbage-hz 1000] [--skip-lockstep]
        [--compare-spin-us 0] [--rt-priority 50]

(a) Lockstep: ``uam-sitl config/missions/mission1.yaml --no-figures`` (two processes,
    MAVLink + Zenoh, the ground-station link on), median over ``--runs`` of
    ``real_time_factor`` (metrics.json: simulated time over the wall time of the
    simulation loop, as in-process runs measure it; target >= 3), the end-to-end factor
    over the whole command (``launch_wall_time_s``: interpreters starting, Zenoh sessions
    opening, logs written) and the controller's ``ticks_per_s_wall`` (fc_summary.json).
    With ``--compare-spin-us US`` (default 0) as many runs with ``--lockstep-spin-us US``
    are interleaved with these: 0 is the plain sleeping wait on the links, which the
    default (poll 1 ms, then sleep) replaced; the flight metrics of both must be equal.
(b) Real time at 500 Hz: ``uam-plant --realtime`` and ``uam-fc --realtime`` fly a short
    mission (take-off to 1 m, then hover; ``--rt-time`` s in all). From the onboard summary
    ("timing"): overruns (tick-to-tick interval > 1.5 periods) as % of ticks (<= 0.5 %),
    p99 wake lateness (<= 300 us), state-to-actuator latency p50 (<= 0.5 ms) and p99
    (<= 2 ms).
    With ``--rt-priority N`` (default 50; 0 skips) (b) and (c) run a second time with
    ``uam-fc --rt-priority N``: the control loop's thread SCHED_FIFO, as flight stacks
    run it on Linux.
(c) The same run while garbage is fed into both controller-side links at ``--garbage-hz``
    (random bytes and hostile MAVLink frames through the vehicle link's decoder, junk Zenoh
    payloads on the arm state key), via the fault wrapper ``faults+<uri>?fault_garbage_hz=``
    (``uam_fc.hal.faults``; the ``uam-fc`` child installs its URI routing). The garbage is
    injected inside the controller's polls, so its decoding cost lands in the control
    tick: the worst case for the timing figures.

The machine is shared (2 cores): the calibration line shows how fast Python runs now.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from calibration import calibration_us  # bench/calibration.py (the script folder is on sys.path)

REPO = Path(__file__).resolve().parents[1]
MISSION1 = REPO / "config" / "missions" / "mission1.yaml"

RT_MISSION = """
mission:
  name: rt-hover
  start: ground
  steps:
    - {{type: takeoff, altitude: 1.0, duration: 3.0}}
    - {{type: hold, duration: {hold:.3f}}}
world:
  seed: 3
"""

# uam-fc (hal/uri.py routes faults+ URIs to the fault wrapper).
FC_WITH_FAULTS = "import sys; from uam_fc.onboard import main; sys.exit(main(sys.argv[1:]))"


def verdict(ok: bool | None) -> str:
    return "n/a " if ok is None else ("PASS" if ok else "MISS")


def line(name: str, value: str, target: str, ok: bool | None) -> None:
    print(f"  {name:<38} {value:>14}   target {target:<10} {verdict(ok)}")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def env() -> dict:
    e = dict(os.environ)
    e["PYTHONUNBUFFERED"] = "1"
    return e


# ------------------------------------------------------------------------------ (a)
def _lockstep_run(spin_us: float | None) -> dict | str:
    """One ``uam-sitl`` mission 1 run; its figures, or why it failed."""
    spin = [] if spin_us is None else ["--lockstep-spin-us", f"{spin_us:g}"]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        p = subprocess.run(
            [sys.executable, "-m", "uam_sitl.cli", str(MISSION1), "--no-figures", "--quiet", "--out", str(out), *spin],
            capture_output=True,
            text=True,
            timeout=1200,
            env=env(),
        )
        if p.returncode != 0 or not (out / "metrics.json").exists():
            return f"uam-sitl failed (exit {p.returncode}): {p.stderr.strip()[-400:]}"
        m = json.loads((out / "metrics.json").read_text())
        fs = json.loads((out / "fc_summary.json").read_text())
    return {
        "m": m,
        "rtf": float(m["real_time_factor"]),
        "e2e": float(m["sim_time_s"]) / float(m["launch_wall_time_s"]),
        "tps": float(fs["ticks_per_s_wall"]),
    }


def bench_lockstep(runs: int, compare_spin_us: float | None) -> None:
    """(a): ``runs`` runs with the default link waits, and as many with
    ``--lockstep-spin-us compare_spin_us`` (None: none) interleaved with them, so that a
    change in the machine's speed hits both alike."""
    configs = [None] + ([compare_spin_us] if compare_spin_us is not None else [])
    results: dict = {c: [] for c in configs}
    for _ in range(runs):
        for c in configs:
            r = _lockstep_run(c)
            results[c].append(r)
    for c in configs:
        how = "default link waits (poll 1 ms, then sleep)" if c is None else f"--lockstep-spin-us {c:g}"
        print(f"(a) lockstep SITL, mission 1 over MAVLink + Zenoh (uam-sitl, {how}, {runs} run(s))")
        ok = [r for r in results[c] if isinstance(r, dict)]
        for k, r in enumerate(results[c]):
            if not isinstance(r, dict):
                print(f"  run {k + 1}: {r}")
                continue
            m = r["m"]
            print(
                f"  run {k + 1}: completed {m.get('completed')}, sim {m.get('sim_time_s'):.2f} s, loop wall "
                f"{m['wall_time_s']:.1f} s, command wall {m['launch_wall_time_s']:.1f} s, RTF {r['rtf']:.2f} "
                f"(end to end {r['e2e']:.2f}), FC {r['tps']:.0f} ticks/s wall, lockstep timeouts "
                f"{m.get('lockstep_timeouts')}, hold {m.get('hold_max_deviation_m')}"
            )
        if not ok:
            line("real_time_factor (median)", "-", ">= 3", None)
            continue
        rtf = statistics.median(r["rtf"] for r in ok)
        e2e = statistics.median(r["e2e"] for r in ok)
        tps = statistics.median(r["tps"] for r in ok)
        line("real_time_factor (median)", f"{rtf:.2f}", ">= 3", rtf >= 3.0)
        line("end to end, whole command (median)", f"{e2e:.2f}", "(>= 3)", e2e >= 3.0)
        line("FC ticks_per_s_wall (median)", f"{tps:.0f}", "(>= 1500)", tps >= 1500)
        print("  (ticks/s target implied: 3 x 500 Hz IMU ticks)")
    if compare_spin_us is not None:
        a = [r for r in results[None] if isinstance(r, dict)]
        b = [r for r in results[compare_spin_us] if isinstance(r, dict)]
        if a and b:
            ratio = statistics.median(r["rtf"] for r in a) / statistics.median(r["rtf"] for r in b)
            same = all(
                x["m"].get(k) == y["m"].get(k)
                for x in a
                for y in b
                for k in ("hold_max_deviation_m", "pos_rms_error_m", "ee_rms_error_m", "torque_estimate_rmse_nm")
            )
            print(
                f"  default / --lockstep-spin-us {compare_spin_us:g}: real-time factor x{ratio:.2f}; "
                f"flight metrics identical: {same}"
            )


# ------------------------------------------------------------------------ (b), (c)
def run_realtime(total_s: float, garbage_hz: float, tmp: Path, rt_priority: int | None = None) -> dict | None:
    mission = tmp / "rt.yaml"
    mission.write_text(RT_MISSION.format(hold=max(1.0, total_s - 3.0)))
    mav, zport = free_port(), free_port()
    vlink, alink = f"mavlink+tcp://127.0.0.1:{mav}", f"zenoh://127.0.0.1:{zport}"
    plant_argv = [
        sys.executable,
        "-m",
        "uam_sitl.plant_process",
        "--mission",
        str(mission),
        "--realtime",
        "--vehicle-link",
        vlink,
        "--arm-link",
        alink,
        "--summary",
        str(tmp / "plant_summary.json"),
        "--quiet",
    ]
    if garbage_hz > 0.0:
        q = f"fault_garbage_hz={garbage_hz:g}"
        fc_v, fc_a = f"faults+{vlink}?{q}&fault_seed=1", f"faults+{alink}?{q}&fault_seed=2"
        fc_head = [sys.executable, "-c", FC_WITH_FAULTS]
    else:
        fc_v, fc_a = vlink, alink
        fc_head = [sys.executable, "-m", "uam_fc.onboard"]
    fc_argv = [
        *fc_head,
        "--mission",
        str(mission),
        "--realtime",
        "--vehicle-link",
        fc_v,
        "--arm-link",
        fc_a,
        "--summary",
        str(tmp / "fc_summary.json"),
    ]
    fc_argv += ["--rt-priority", str(rt_priority or 0)]  # None: the normal policy (uam-fc's default is FIFO)
    procs = []
    try:
        with open(tmp / "plant.txt", "wb") as po, open(tmp / "fc.txt", "wb") as fo:
            procs.append(
                subprocess.Popen(plant_argv, stdout=po, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env())
            )
            procs.append(
                subprocess.Popen(fc_argv, stdout=fo, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env())
            )
            rc_fc = procs[1].wait(timeout=total_s * 4 + 60)
            procs[0].wait(timeout=30)
    except subprocess.TimeoutExpired:
        rc_fc = None
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
                try:
                    p.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(timeout=5)
    if not (tmp / "fc_summary.json").exists():
        print(f"  uam-fc failed (exit {rc_fc}): {(tmp / 'fc.txt').read_text(errors='replace')[-600:]}")
        return None
    fs = json.loads((tmp / "fc_summary.json").read_text())
    fs["_exit"] = rc_fc
    ps_path = tmp / "plant_summary.json"
    fs["_plant"] = json.loads(ps_path.read_text()) if ps_path.exists() else {}
    return fs


def report_realtime(title: str, fs: dict | None) -> None:
    print(title)
    if fs is None:
        for n in ("overruns", "wake lateness p99", "latency p50", "latency p99"):
            line(n, "-", "", None)
        return
    t = fs["timing"]
    sch = t["scheduler"] or {}
    lat = t["state_to_actuator_latency_s"]
    ticks = max(1, int(sch.get("ticks", fs["ticks"])))
    over_pct = 100.0 * sch.get("overruns", 0) / ticks
    late99 = (sch.get("lateness_p99_s") or float("nan")) * 1e6
    p50, p99 = (lat.get("p50_s") or float("nan")) * 1e3, (lat.get("p99_s") or float("nan")) * 1e3
    lv, la = fs["links"]["vehicle"], fs["links"]["arm"]
    ps = fs.get("_plant", {})
    rt = ps.get("realtime") or {}
    print(
        f"  uam-fc exit {fs['_exit']} ({fs['reason']}), {ticks} ticks, missed {sch.get('missed_ticks')}, "
        f"busy p50/p99 {sch.get('busy_p50_s', 0) * 1e6:.0f}/{sch.get('busy_p99_s', 0) * 1e6:.0f} us, "
        f"update p50 {t['fc_update_s']['p50_s'] * 1e6:.0f} us; plant skipped {rt.get('skipped_steps')} "
        f"late {rt.get('late_steps')} steps, lateness p99 {(rt.get('lateness_p99_s') or 0) * 1e6:.0f} us"
    )
    if lv.get("fault_garbage") or la.get("fault_garbage"):
        print(
            f"  garbage injected: vehicle {lv.get('fault_garbage')} (malformed {lv['dropped_malformed']}, "
            f"nonfinite {lv['dropped_nonfinite']}, invalid {lv['dropped_invalid']}, sysid "
            f"{lv['dropped_wrong_sysid']}), "
            f"arm {la.get('fault_garbage')} (malformed {la['dropped_malformed']}, nonfinite {la['dropped_nonfinite']}, "
            f"version {la['dropped_wrong_version']}, size {la['dropped_wrong_size']})"
        )
    line("overruns (> 1.5 periods), % of ticks", f"{over_pct:.3f} %", "<= 0.5 %", over_pct <= 0.5)
    line("wake lateness p99", f"{late99:.0f} us", "<= 300 us", late99 <= 300.0)
    line("state-to-actuator latency p50", f"{p50:.3f} ms", "<= 0.5 ms", p50 <= 0.5)
    line("state-to-actuator latency p99", f"{p99:.3f} ms", "<= 2 ms", p99 <= 2.0)
    line("mission completed", str(fs.get("completed")), "True", bool(fs.get("completed")))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="lockstep runs of mission 1 (median)")
    ap.add_argument("--rt-time", type=float, default=10.0, help="length of each real-time run, s")
    ap.add_argument("--garbage-hz", type=float, default=1000.0)
    ap.add_argument("--skip-lockstep", action="store_true")
    ap.add_argument(
        "--compare-spin-us",
        type=float,
        default=0.0,
        help="also run (a) with --lockstep-spin-us US, interleaved (default 0: sleep at once; -1: skip)",
    )
    ap.add_argument(
        "--rt-priority",
        type=int,
        default=50,
        help="also run (b) and (c) with uam-fc --rt-priority N (SCHED_FIFO; 0: skip)",
    )
    args = ap.parse_args()
    print(f"calibration: 1000 float multiplications {calibration_us():.1f} us; {os.cpu_count()} cores")
    try:
        if not args.skip_lockstep:
            bench_lockstep(max(1, args.runs), None if args.compare_spin_us < 0 else args.compare_spin_us)
        policies = [None] + ([args.rt_priority] if args.rt_priority > 0 else [])
        for prio in policies:
            how = "normal policy" if prio is None else f"uam-fc --rt-priority {prio} (SCHED_FIFO)"
            with tempfile.TemporaryDirectory() as tmp:
                fs = run_realtime(args.rt_time, 0.0, Path(tmp), prio)
            report_realtime(
                f"(b) real time, 500 Hz controller, {args.rt_time:g} s mission over MAVLink + Zenoh, {how}", fs
            )
            with tempfile.TemporaryDirectory() as tmp:
                fs = run_realtime(args.rt_time, args.garbage_hz, Path(tmp), prio)
            report_realtime(
                f"(c) as (b) with garbage at {args.garbage_hz:g} frames/s into each controller link, {how}", fs
            )
    except Exception as exc:  # a report: say what failed, exit 0
        print(f"benchmark error: {type(exc).__name__}: {exc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
