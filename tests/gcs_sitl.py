"""An idle SITL vehicle (``uam-sitl`` with no mission, real time) for ground-station tests.

``idle_sitl(out_dir, gcs_urls, extra_args)`` starts it in its own process group and kills
the group on exit (bounded). GCS endpoints must be loopback; bind the vehicle side to
``127.0.0.1:0`` so parallel runs cannot collide.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def idle_sitl(out_dir: Path, gcs_urls: list[str], extra_args: list[str] = (), mission: Path | None = None):
    """Yield the ``subprocess.Popen`` of ``uam-sitl`` (idle vehicle, GCS link on ``gcs_urls``)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    args = [sys.executable, "-m", "uam_sitl.cli", "--out", str(out_dir)]
    if mission is not None:
        args += [str(mission), "--wait-for-gcs"]
    for url in gcs_urls:
        args += ["--gcs", url]
    args += list(extra_args)
    log = open(out_dir / "sitl_console.txt", "w")
    proc = subprocess.Popen(args, cwd=REPO, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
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
        log.close()


def fc_summary(out_dir: Path) -> dict:
    """The controller's summary JSON written at the end of the run."""
    import json

    return json.loads((Path(out_dir) / "fc_summary.json").read_text())
