"""The ground-station link under a hostile GCS: control-loop timing of an idle real-time SITL.

A report, not a test: prints the numbers beside the targets with PASS/MISS and exits 0
whatever it measures.

    .venv/bin/python bench/bench_gcs.py [--time 20] [--rate 1000] [--runs 1] [--seed 1] [--quick]
                                        [--gcs-config FILE]

Each run starts an idle vehicle (``uam-sitl`` without a mission: plant and controller
processes in real time, the controller's 500 Hz loop with its GCS link thread beside it)
with one GCS endpoint on 127.0.0.1, waits for its first telemetry datagram, then for
``--time`` s either

(1) quiet: a ground station that only listens, or
(2) flood: the same socket also sends ``uam_fc.gcs.fuzz.FrameFuzzer.mix`` datagrams
    (random bytes, random valid messages, out-of-range commands/parameters/missions/
    setpoints, corrupted frames) at ``--rate`` frames/s to the vehicle's GCS socket,

and stops it with SIGTERM. From the controller's ``fc_summary.json``: overruns (tick
intervals > 1.5 periods, % of ticks; target <= 0.5 %), p99 wake lateness (<= 300 us),
state-to-actuator latency p50 (<= 0.5 ms) and p99 (<= 2 ms), the link counters; from the
listening socket: telemetry messages received per second (all, HEARTBEAT, ATTITUDE).
Medians over ``--runs``; the last column is flood / quiet. ``--quick``: 8 s runs.

The flood also sets stream intervals (absurd ones included: the link caps a stream at
500 Hz), so the vehicle sends more telemetry under flood; HEARTBEAT and ATTITUDE are
protected from it and must stay at 1 and 20 Hz. The machine is shared (2 cores): the
calibration line shows how fast Python runs now.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import sys
import tempfile
from pathlib import Path

from calibration import calibration_us  # bench/calibration.py (the script folder is on sys.path)

REPO = Path(__file__).resolve().parents[1]
RATE_HZ = 500.0


def run_once(seconds: float, flood_hz: float, seed: int, tmp: Path, gcs_config: Path | None = None) -> dict | None:
    """One idle run; the controller summary plus ``_telemetry`` (per-second rates) and ``_sent``."""
    from uam_fc.gcs.fuzz import FrameFuzzer
    from uam_sitl.idle import flood, idle_sitl, wait_for_vehicle

    frames = FrameFuzzer(seed).batch(int(flood_hz * seconds) + 16) if flood_hz > 0.0 else []
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    counts = {"all": 0, "HEARTBEAT": 0, "ATTITUDE": 0}

    def count(m, t):
        counts["all"] += 1
        if m.get_type() in counts:
            counts[m.get_type()] += 1

    sent = 0
    try:
        sock.bind(("127.0.0.1", 0))
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        extra = ["--gcs-config", str(gcs_config)] if gcs_config is not None else []
        with idle_sitl(tmp, [f"udp://127.0.0.1:{sock.getsockname()[1]}?bind=127.0.0.1:0"], extra) as proc:
            vehicle = wait_for_vehicle(sock, proc, 60.0)
            if vehicle is None:
                print(
                    f"  no telemetry from the idle vehicle (uam-sitl exit {proc.poll()}): "
                    f"{(tmp / 'sitl_console.txt').read_text(errors='replace')[-600:]}"
                )
                return None
            sent = flood(sock, vehicle, frames, flood_hz, seconds, count)
            alive = proc.poll() is None
    finally:
        sock.close()
    path = tmp / "fc_summary.json"
    if not path.exists():
        print(f"  no fc_summary.json: {(tmp / 'sitl_console.txt').read_text(errors='replace')[-600:]}")
        return None
    fs = json.loads(path.read_text())
    fs["_telemetry"] = {k: v / seconds for k, v in counts.items()}
    fs["_sent"] = sent
    fs["_alive"] = alive
    return fs


def metrics(fs: dict) -> dict:
    sch = fs["timing"]["scheduler"] or {}
    lat = fs["timing"]["state_to_actuator_latency_s"]
    ticks = max(1, int(sch.get("ticks") or fs["ticks"]))
    g = fs.get("gcs_link") or {}
    nan = float("nan")
    return {
        "overruns_pct": 100.0 * sch.get("overruns", 0) / ticks,
        "lateness_p99_us": (sch.get("lateness_p99_s") or nan) * 1e6,
        "latency_p50_ms": (lat.get("p50_s") or nan) * 1e3,
        "latency_p99_ms": (lat.get("p99_s") or nan) * 1e3,
        "ticks_per_s": fs.get("ticks_per_s_wall") or nan,
        "telemetry_per_s": fs["_telemetry"]["all"],
        "heartbeat_per_s": fs["_telemetry"]["HEARTBEAT"],
        "attitude_per_s": fs["_telemetry"]["ATTITUDE"],
        **{
            f"gcs.{k}": float(g.get(k, 0))
            for k in (
                "rx_datagrams",
                "rx_frames",
                "rx_bad",
                "rx_ignored",
                "rx_invalid",
                "rx_dropped_rate",
                "param_refused",
                "offboard_rejected",
                "tx_frames",
                "tx_encode_errors",
                "thread_errors",
            )
        },
        "exit_code": fs.get("exit_code"),
    }


ROWS = (
    # key, label, format, target text, check
    ("overruns_pct", "overruns (> 1.5 periods), % of ticks", "{:.3f} %", "<= 0.5 %", lambda v: v <= 0.5),
    ("lateness_p99_us", "wake lateness p99", "{:.0f} us", "<= 300 us", lambda v: v <= 300.0),
    ("latency_p50_ms", "state-to-actuator latency p50", "{:.3f} ms", "<= 0.5 ms", lambda v: v <= 0.5),
    ("latency_p99_ms", "state-to-actuator latency p99", "{:.3f} ms", "<= 2 ms", lambda v: v <= 2.0),
    ("ticks_per_s", "control ticks per s (wall)", "{:.1f}", "500 +-10%", lambda v: abs(v - RATE_HZ) <= 0.1 * RATE_HZ),
    ("telemetry_per_s", "telemetry received, msgs/s", "{:.1f}", "", None),
    ("heartbeat_per_s", "  of which HEARTBEAT /s", "{:.2f}", ">= 0.9", lambda v: v >= 0.9),
    ("attitude_per_s", "  of which ATTITUDE /s", "{:.1f}", ">= 18", lambda v: v >= 18.0),
    ("gcs.rx_datagrams", "GCS rx datagrams", "{:.0f}", "", None),
    ("gcs.rx_frames", "GCS rx frames (valid)", "{:.0f}", "", None),
    ("gcs.rx_bad", "GCS rx_bad", "{:.0f}", "", None),
    ("gcs.rx_ignored", "GCS rx_ignored", "{:.0f}", "", None),
    ("gcs.rx_invalid", "GCS rx_invalid (handler raised)", "{:.0f}", "0", lambda v: v == 0),
    ("gcs.rx_dropped_rate", "GCS rx_dropped_rate", "{:.0f}", "", None),
    ("gcs.param_refused", "GCS param_refused", "{:.0f}", "", None),
    ("gcs.offboard_rejected", "GCS offboard_rejected", "{:.0f}", "", None),
    ("gcs.tx_frames", "GCS tx frames", "{:.0f}", "", None),
    ("gcs.tx_encode_errors", "GCS tx_encode_errors", "{:.0f}", "0", lambda v: v == 0),
    ("gcs.thread_errors", "GCS thread_errors", "{:.0f}", "0", lambda v: v == 0),
)


def verdict(ok: bool | None) -> str:
    return "    " if ok is None else ("PASS" if ok else "MISS")


def median(runs: list[dict], key: str) -> float:
    vals = [r[key] for r in runs if r.get(key) is not None]
    return statistics.median(vals) if vals else float("nan")


def report(quiet: list[dict], flood: list[dict], rate: float) -> None:
    print(f"  {'':<38} {'quiet':>12} {'':4}  {f'flood {rate:g}/s':>14} {'':4}  {'flood/quiet':>11}   target")
    for key, label, fmt, target, check in ROWS:
        q, f = median(quiet, key), median(flood, key)
        qs = fmt.format(q) if quiet else "-"
        fs = fmt.format(f) if flood else "-"
        ratio = f"{f / q:.2f}" if quiet and flood and q not in (0.0,) and q == q and f == f else "-"
        qv = verdict(check(q)) if check and quiet and q == q else verdict(None)
        fv = verdict(check(f)) if check and flood and f == f else verdict(None)
        print(f"  {label:<38} {qs:>12} {qv}  {fs:>14} {fv}  {ratio:>11}   {target}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time", type=float, default=20.0, help="measured seconds per run (after the first telemetry)")
    ap.add_argument("--rate", type=float, default=1000.0, help="flood rate, frames/s")
    ap.add_argument("--runs", type=int, default=1, help="runs of each scenario (medians)")
    ap.add_argument("--seed", type=int, default=1, help="fuzzer seed (run k uses seed + k)")
    ap.add_argument("--quick", action="store_true", help="8 s runs")
    ap.add_argument(
        "--gcs-config",
        type=Path,
        default=None,
        help="GCS link YAML for the vehicle (e.g. another max_rx_frames_per_s); default config/gcs.yaml",
    )
    args, unknown = ap.parse_known_args(argv)  # dev.py bench passes its arguments to every script
    if unknown:
        print(f"bench_gcs: ignoring unknown arguments {unknown}")
    seconds = 8.0 if args.quick else args.time
    print(f"calibration: 1000 float multiplications {calibration_us():.1f} us; {os.cpu_count()} cores")
    print(
        f"idle real-time SITL, 500 Hz controller with its GCS link; {seconds:g} s measured per run, "
        f"{max(1, args.runs)} run(s) per scenario, medians"
    )
    quiet, flood = [], []
    try:
        for k in range(max(1, args.runs)):
            for name, hz, into in (("quiet", 0.0, quiet), ("flood", args.rate, flood)):
                with tempfile.TemporaryDirectory() as tmp:
                    fs = run_once(seconds, hz, args.seed + k, Path(tmp), args.gcs_config)
                if fs is None:
                    continue
                m = metrics(fs)
                into.append(m)
                print(
                    f"  run {k + 1} {name}: uam-fc exit {fs.get('exit_code')} ({fs.get('reason')}), "
                    f"{fs['ticks']} ticks, missed {(fs['timing']['scheduler'] or {}).get('missed_ticks')}, "
                    f"sent {fs['_sent']} frames, vehicle alive at the end {fs['_alive']}"
                )
        report(quiet, flood, args.rate)
    except Exception as exc:  # a report: say what failed, exit 0
        print(f"benchmark error: {type(exc).__name__}: {exc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
