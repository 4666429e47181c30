"""An idle SITL vehicle as a child process group, and a paced ground-station flood against it.

Tooling for the ground-station tests and ``bench/bench_gcs.py``: :func:`idle_sitl` starts
``uam-sitl`` with no mission (real time; or with ``--wait-for-gcs`` and a mission) in its
own process group and ends the whole group on exit, bounded; :func:`flood` sends datagrams
to the vehicle at a fixed rate while counting the telemetry it sends back.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["REPO", "free_udp_port", "idle_sitl", "fc_summary", "wait_for_vehicle", "flood"]

REPO = Path(__file__).resolve().parents[2]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def idle_sitl(out_dir: Path, gcs_urls: list[str], extra_args: list[str] = (), mission: Path | None = None):
    """Yield the ``subprocess.Popen`` of ``uam-sitl`` (idle vehicle, GCS link on ``gcs_urls``).
    Its console goes to ``out_dir/sitl_console.txt``; SIGTERM (then SIGKILL) to the group at exit."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    args = [sys.executable, "-m", "uam_sitl.cli", "--out", str(out_dir)]
    if mission is not None:
        args += [str(mission), "--wait-for-gcs"]
    for url in gcs_urls:
        args += ["--gcs", url]
    args += list(extra_args)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    with open(out_dir / "sitl_console.txt", "wb") as log:
        proc = subprocess.Popen(
            args,
            cwd=REPO,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            env=env,
        )
        try:
            yield proc
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=5)


def fc_summary(out_dir: Path) -> dict:
    """The controller's summary JSON, written when the idle run stops."""
    return json.loads((Path(out_dir) / "fc_summary.json").read_text())


def wait_for_vehicle(sock: socket.socket, proc, timeout_s: float):
    """The address the vehicle sends telemetry from (its first datagram on ``sock``), or None."""
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end and proc.poll() is None:
        if select.select([sock], [], [], 0.2)[0]:
            return sock.recvfrom(65536)[1]
    return None


def flood(sock: socket.socket, vehicle, frames: list[bytes], rate_hz: float, seconds: float, on_message) -> int:
    """Send ``frames`` to ``vehicle`` at ``rate_hz`` for ``seconds`` (none if ``rate_hz`` is 0),
    handing every message the vehicle sends meanwhile to ``on_message(msg, t_since_start)``.
    Returns the number of frames sent."""
    from pymavlink.dialects.v20 import common as mavlink

    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    sent = 0
    t0 = time.monotonic()
    t_end = t0 + seconds
    while (now := time.monotonic()) < t_end:
        if frames and rate_hz > 0.0:
            due = min(len(frames), int((now - t0) * rate_hz) + 1)
            while sent < due:
                sock.sendto(frames[sent], vehicle)
                sent += 1
            wait = t0 + sent / rate_hz - time.monotonic()
        else:
            wait = t_end - now
        if not select.select([sock], [], [], min(max(0.0, wait), 0.05))[0]:
            continue
        while True:
            try:
                data, addr = sock.recvfrom(65536, socket.MSG_DONTWAIT)
            except BlockingIOError:
                break
            if addr != vehicle:
                continue
            for m in parser.parse_buffer(data) or []:
                if m.get_type() != "BAD_DATA":
                    on_message(m, time.monotonic() - t0)
    return sent
