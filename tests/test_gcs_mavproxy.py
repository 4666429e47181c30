"""MAVProxy, headless, against a real idle SITL vehicle over the ground-station link.

MAVProxy runs as a user would start it for a PX4 vehicle (``--master=udpin:...``), with its
commands written to its standard input: ``--daemon`` and ``--non-interactive`` do not read
stdin, and ``--cmd`` runs its commands once at start-up, before the vehicle's heartbeat and
parameters have arrived, so neither can wait for the vehicle. ``--no-state`` keeps logs off
the disk; the module list leaves out the GUI, map and MAVLink-FTP modules (the vehicle has
no FTP: MAVProxy would time out on it before falling back to PARAM_REQUEST_LIST).

MAVProxy is installed by ``dev.py`` (``pip install --no-deps MAVProxy``; its headless
dependencies are in the ``test`` extra).
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from helpers import fc_summary, free_udp_port, idle_sitl

pytestmark = [
    pytest.mark.skipif(
        importlib.util.find_spec("MAVProxy") is None, reason="MAVProxy is not installed (python3 dev.py installs it)"
    ),
    pytest.mark.wallclock,
]  # MAVProxy flies the real-time SITL vehicle over loopback UDP

MODULES = "param,arm,mode,cmdlong,misc"
DEADLINE_S = 60.0


class MavProxy:
    """A MAVProxy process in its own process group; its output lines gathered by a thread."""

    def __init__(self, port: int, cwd) -> None:
        args = [
            sys.executable,
            "-m",
            "MAVProxy.mavproxy",
            f"--master=udpin:127.0.0.1:{port}",
            "--no-state",
            f"--default-modules={MODULES}",
        ]
        env = {**os.environ, "TERM": "dumb"}
        env.pop("DISPLAY", None)
        self.proc = subprocess.Popen(
            args,
            cwd=cwd,
            env=env,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            start_new_session=True,
        )
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            # strip the prompt MAVProxy prints before asynchronous output ("LOITER> Mode LOITER")
            self.lines.append(re.sub(r"^(\S+> )+", "", line.rstrip("\n")).strip())

    def send(self, command: str) -> None:
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def wait_for(self, pattern: str, timeout: float, start: int = 0) -> re.Match | None:
        """The first output line from index ``start`` on matching ``pattern`` (regex), or None."""
        rx = re.compile(pattern)
        t_end = time.monotonic() + timeout
        while True:
            for line in self.lines[start:]:
                m = rx.search(line)
                if m:
                    return m
            if time.monotonic() > t_end or self.proc.poll() is not None:
                return None
            time.sleep(0.05)

    def output(self) -> str:
        return "\n".join(self.lines[-60:])

    def close(self) -> None:
        """End of input: MAVProxy quits; else its process group is terminated, then killed."""
        with contextlib.suppress(OSError, ValueError):
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            for sig, wait in ((signal.SIGTERM, 3), (signal.SIGKILL, 5)):
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.proc.pid, sig)
                try:
                    self.proc.wait(timeout=wait)
                    break
                except subprocess.TimeoutExpired:
                    continue
        with contextlib.suppress(ProcessLookupError):  # anything it left in its group
            os.killpg(self.proc.pid, signal.SIGKILL)
        self._reader.join(timeout=2)


def test_mavproxy_connects_reads_parameters_and_arms_the_sitl_vehicle(tmp_path):
    from uam_fc.control.params import load_controller
    from uam_fc.gcs.params import ParamStore

    n_params = ParamStore(load_controller()).count
    t_end = time.monotonic() + DEADLINE_S
    left = lambda: max(t_end - time.monotonic(), 0.0)  # noqa: E731
    out = tmp_path / "sitl"
    port = free_udp_port()
    with idle_sitl(out, [f"udp://127.0.0.1:{port}?bind=127.0.0.1:0"]):
        mp = MavProxy(port, tmp_path)
        try:
            # connected: the vehicle's heartbeat, decoded as PX4 (AUTO.LOITER, PX4's Hold, is "LOITER")
            assert mp.wait_for(r"^Detected vehicle 1:1", min(30.0, left())), mp.output()
            assert mp.wait_for(r"^Mode LOITER$", min(5.0, left())), mp.output()
            m = mp.wait_for(r"^Received (\d+) parameters", min(20.0, left()))
            assert m and int(m.group(1)) == n_params, mp.output()

            start = len(mp.lines)
            mp.send("param show MIS_TAKEOFF_ALT")
            m = mp.wait_for(r"^MIS_TAKEOFF_ALT\s+(\S+)$", min(5.0, left()), start)
            assert m and float(m.group(1)) == 2.5, mp.output()

            # the vehicle becomes armable a moment after it is up: retry until accepted
            start = len(mp.lines)
            armed = None
            while armed is None and left() > 0:
                mp.send("arm throttle")
                armed = mp.wait_for(r"^ARMED$", min(1.5, left()), start)
            assert armed, mp.output()
            assert mp.wait_for(r"COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED", 1.0, start), mp.output()
            assert mp.wait_for(r"^AP: Armed", 2.0, start), mp.output()  # the vehicle's STATUSTEXT

            start = len(mp.lines)
            mp.send("disarm")
            assert mp.wait_for(r"^DISARMED$", min(5.0, left()), start), mp.output()
        finally:
            mp.close()
        assert mp.proc.returncode is not None
    s = fc_summary(out)
    assert s["exit_code"] == 0, s["reason"]
    events = [e["event"] for e in s["events"]]
    assert "gcs_armed" in events and "gcs_disarmed" in events, events
    assert events.index("gcs_armed") < events.index("gcs_disarmed")
    gl = s["gcs_link"]
    assert gl["rx_heartbeats"] >= 1 and gl.get("rx_bad", 0) == 0 and gl.get("rx_bad_signature", 0) == 0, gl
