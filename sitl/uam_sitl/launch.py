"""``uam-sitl --transport mavlink``: the plant and the controller as two processes.

Starts ``uam-plant`` (listening for MAVLink on TCP and for Zenoh) and ``uam-fc`` (the
onboard process, connecting to both) on free loopback ports, waits for the mission to
finish, then merges their logs into the same outputs as ``--transport inproc`` plus the
``.tlog`` of the vehicle link. Children die with the launcher (``PR_SET_PDEATHSIG``) and
are stopped on completion, Ctrl-C, SIGTERM or when either of them fails.
"""

from __future__ import annotations

import ctypes
import json
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

__all__ = ["LaunchError", "launch", "free_port", "ChildSet"]


class LaunchError(RuntimeError):
    """A child process failed; the message says which and why."""


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that was free a moment ago (bind to 0, read, close)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def _die_with_parent() -> None:  # runs in the child between fork and exec
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


@dataclass
class Child:
    name: str
    proc: subprocess.Popen
    stderr_path: Path

    def tail(self, n: int = 15) -> str:
        try:
            lines = self.stderr_path.read_text(errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join(lines[-n:])


class ChildSet:
    """The launched processes; ``stop()`` ends them all (SIGTERM, then SIGKILL)."""

    def __init__(self) -> None:
        self.children: list[Child] = []

    def start(self, name: str, argv: list[str], log_dir: Path, env: dict | None = None) -> Child:
        err = log_dir / f"{name}.stderr.txt"
        fh = open(err, "wb")
        proc = subprocess.Popen(
            argv,
            stdin=subprocess.DEVNULL,
            stdout=fh,
            stderr=subprocess.STDOUT,
            preexec_fn=_die_with_parent,
            env=environment() if env is None else env,
        )
        fh.close()
        child = Child(name, proc, err)
        self.children.append(child)
        return child

    def stop(self, grace_s: float = 5.0) -> None:
        for c in self.children:
            if c.proc.poll() is None:
                try:
                    c.proc.send_signal(signal.SIGTERM)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + grace_s
        for c in self.children:
            remaining = max(0.0, deadline - time.monotonic())
            try:
                c.proc.wait(timeout=remaining)
            except subprocess.TimeoutExpired:
                c.proc.kill()
                c.proc.wait(timeout=5.0)


def launch(
    mission_path: Path,
    out_dir: Path,
    *,
    vehicle_path: Path | None,
    controller_path: Path | None,
    seed: int | None,
    engine: str,
    ablation: str | None,
    realtime: bool,
    arm_state_rate_hz: float,
    arm_cmd_rate_hz: float,
    arm_state_delay_s: float = 0.0,
    timeout_s: float,
    extra_fc_args: list[str] = (),
    extra_plant_args: list[str] = (),
    plant_path: Path | None = None,
) -> dict:
    """Run one mission over MAVLink + Zenoh; returns the onboard and plant summaries and
    the paths of their logs; ``arm_state_delay_s``: the plant's lockstep arm lag
    (:func:`uam_sitl.sensor_delay.lockstep_arm_lag_s` of the world's arm delay);
    ``plant_path``: a plant overlay for uam-plant only (the
    controller never sees it). Raises :class:`LaunchError` when a child fails."""
    out_dir.mkdir(parents=True, exist_ok=True)
    mav_port = free_port()
    zenoh_port = free_port()
    mode = "--realtime" if realtime else "--lockstep"
    tlog = out_dir / "vehicle_link.tlog"
    common = []
    if vehicle_path is not None:
        common += ["--vehicle", str(vehicle_path)]
    plant_argv = [
        sys.executable,
        "-m",
        "uam_sitl.plant_process",
        "--mission",
        str(mission_path),
        *common,
        "--engine",
        engine,
        "--vehicle-link",
        f"mavlink+tcp://127.0.0.1:{mav_port}",
        "--arm-link",
        f"zenoh://127.0.0.1:{zenoh_port}",
        mode,
        "--arm-cmd-rate",
        str(arm_cmd_rate_hz),
        "--log",
        str(out_dir / "plant_log.npz"),
        "--summary",
        str(out_dir / "plant_summary.json"),
        *extra_plant_args,
    ]
    if seed is not None:
        plant_argv += ["--seed", str(seed)]
    if plant_path is not None:
        plant_argv += ["--plant", str(plant_path)]
    fc_argv = [
        sys.executable,
        "-m",
        "uam_fc.onboard",
        "--mission",
        str(mission_path),
        *common,
        "--vehicle-link",
        f"mavlink+tcp://127.0.0.1:{mav_port}",
        "--arm-link",
        f"zenoh://127.0.0.1:{zenoh_port}",
        mode,
        "--arm-state-rate",
        str(arm_state_rate_hz),
        "--arm-state-delay",
        repr(float(arm_state_delay_s)),
        "--log",
        str(out_dir / "fc_log.npz"),
        "--summary",
        str(out_dir / "fc_summary.json"),
        "--tlog",
        str(tlog),
        *extra_fc_args,
    ]
    if controller_path is not None:
        fc_argv += ["--controller", str(controller_path)]
    if ablation is not None:
        fc_argv += ["--ablation", ablation]
    children = ChildSet()
    stop_reason: list[str] = []

    def on_signal(signum, frame):
        stop_reason.append(signal.Signals(signum).name)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        plant = children.start("uam-plant", plant_argv, out_dir)
        fc = children.start("uam-fc", fc_argv, out_dir)
        deadline = time.monotonic() + timeout_s
        while True:
            if stop_reason:
                children.stop()
                raise LaunchError(f"stopped by {stop_reason[0]}")
            rc_fc, rc_plant = fc.proc.poll(), plant.proc.poll()
            if rc_plant is not None and rc_plant != 0:
                children.stop()
                raise LaunchError(f"uam-plant exited with code {rc_plant}:\n{plant.tail()}")
            if rc_fc is not None:
                if rc_fc not in (0, 1):
                    children.stop()
                    raise LaunchError(f"uam-fc exited with code {rc_fc}:\n{fc.tail()}")
                # Mission over: the plant sees the controller go and writes its log.
                try:
                    plant.proc.wait(timeout=20.0)
                except subprocess.TimeoutExpired:
                    children.stop()
                    raise LaunchError("uam-plant did not exit after the controller finished") from None
                if plant.proc.returncode != 0:
                    raise LaunchError(f"uam-plant exited with code {plant.proc.returncode}:\n{plant.tail()}")
                break
            if rc_plant == 0 and rc_fc is None:
                # The plant ended first (e.g. --max-time): give the controller a moment.
                try:
                    fc.proc.wait(timeout=10.0)
                except subprocess.TimeoutExpired:
                    children.stop()
                    raise LaunchError("uam-plant ended but uam-fc kept running") from None
                continue
            if time.monotonic() > deadline:
                children.stop()
                raise LaunchError(f"mission did not finish within {timeout_s:.0f} s (wall)")
            time.sleep(0.05)
    finally:
        children.stop()
        for s, h in old.items():
            signal.signal(s, h)
    fc_summary = json.loads((out_dir / "fc_summary.json").read_text())
    plant_summary = json.loads((out_dir / "plant_summary.json").read_text())
    return {
        "fc_summary": fc_summary,
        "plant_summary": plant_summary,
        "fc_log": out_dir / "fc_log.npz",
        "plant_log": out_dir / "plant_log.npz",
        "tlog": tlog,
        "fc_exit": fc.proc.returncode,
    }


def environment() -> dict:
    """The children's environment: ours, unbuffered (their stderr files stay current)."""
    env = dict(os.environ)
    env["PYTHONUNBUFFERED"] = "1"
    return env
