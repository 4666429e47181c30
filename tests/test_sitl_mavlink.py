"""uam-sitl over real MAVLink (TCP loopback) and Zenoh (peer mode, explicit loopback
endpoints, scouting off): determinism, agreement with in-process, the .tlog, and a clean
shutdown on SIGTERM and on a crashed child. Every subprocess is bounded in time."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from uam_sitl.idle import wait_for_vehicle
from uam_sitl.runner import RunOptions, run_mission

from helpers import REPO, wait_for

pytestmark = pytest.mark.wallclock  # uam-sitl's processes flying over MAVLink/TCP and Zenoh, signals, deadlines

WALL_FIELDS = {"wall_time_s", "real_time_factor", "launch_wall_time_s", "tlog"}

SHORT_MISSION = """
mission:
  name: short
  vehicle: {vehicle}
  start: ground
  steps:
    - {{type: takeoff, altitude: 1.0, duration: 3.0}}
    - {{type: arm_move, target_frd: [0.2, 0.0, 0.25], duration: 1.5}}
    - {{type: hold, duration: 3.5}}
world:
  seed: 7
  disturbances:
    - {{t_start: 5.5, t_end: null, torque_ned: [0.3, 0.0, 0.0], force_ned: [0.0, 0.0, 0.0], at: end_effector}}
"""


@pytest.fixture(scope="module")
def mission(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("mission") / "short.yaml"
    path.write_text(SHORT_MISSION.format(vehicle=REPO / "config" / "vehicle.yaml"))
    return path


def _sitl(args: list[str], timeout: float = 240.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "uam_sitl.cli", *args], capture_output=True, text=True, timeout=timeout, cwd=REPO
    )


@pytest.fixture(scope="module")
def two_runs(mission, tmp_path_factory):
    outs = []
    for k in range(2):
        out = tmp_path_factory.mktemp(f"sitl{k}")
        res = _sitl([str(mission), "--transport", "mavlink", "--out", str(out), "--no-figures", "--quiet"])
        assert res.returncode == 0, res.stdout + res.stderr
        outs.append(out)
    return outs


def test_lockstep_runs_are_identical(two_runs):
    a, b = (json.loads((o / "metrics.json").read_text()) for o in two_runs)
    assert a["completed"] and a["transport"] == "mavlink"
    assert a["lockstep_timeouts"] == 0
    diff = {k for k in a if k not in WALL_FIELDS and a[k] != b[k]}
    # The link counters' receive timestamps are wall clock too.
    diff.discard("links")
    assert not diff, {k: (a[k], b[k]) for k in diff}
    for side in ("vehicle_fc", "arm_fc", "vehicle_plant", "arm_plant"):
        sa, sb = a["links"][side], b["links"][side]
        assert {k: v for k, v in sa.items() if "monotonic" not in k} == {
            k: v for k, v in sb.items() if "monotonic" not in k
        }


def test_agrees_with_inproc_within_15_percent(two_runs, mission, tmp_path):
    sitl = json.loads((two_runs[0] / "metrics.json").read_text())
    inproc = run_mission(mission, RunOptions(out_dir=tmp_path, progress=False, write_figures=False)).metrics
    assert inproc["completed"]
    assert sitl["samples"] >= 0.99 * sitl["samples_expected"] and sitl["failures"] == []
    for key in (
        "hold_max_deviation_m",
        "disturbance_max_deviation_m",
        "pos_rms_error_m",
        "pos_max_error_m",
        "torque_estimate_rmse_nm",
    ):
        assert sitl[key] == pytest.approx(inproc[key], rel=0.15), key


def test_tlog_is_readable_by_pymavlink(two_runs):
    tlog = two_runs[0] / "vehicle_link.tlog"
    # In a child: reading a tlog switches pymavlink's global dialect.
    code = (
        "import sys, collections\n"
        "from pymavlink import mavutil\n"
        "m = mavutil.mavlink_connection(sys.argv[1])\n"
        "c = collections.Counter()\n"
        "while True:\n"
        "    msg = m.recv_match()\n"
        "    if msg is None: break\n"
        "    c[msg.get_type()] += 1\n"
        "print(dict(c))\n"
    )
    res = subprocess.run([sys.executable, "-c", code, str(tlog)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    counts = eval(res.stdout.strip())  # noqa: S307 - our own child's dict
    assert counts["HIL_SENSOR"] > 3000 and counts["ODOMETRY"] > 1500 and counts["HIL_ACTUATOR_CONTROLS"] > 3000


def _children_of(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    return [int(p) for p in out.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie is gone for our purposes.
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split()[2]
    except OSError:
        return False
    return state != "Z"


def _start_sitl(mission: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "uam_sitl.cli", str(mission), "--out", str(out), "--no-figures", "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )


def _wait_for_children(proc: subprocess.Popen, n: int, timeout: float = 30.0) -> list[int]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        kids = _children_of(proc.pid)
        if len(kids) >= n:
            return kids
        time.sleep(0.1)
    proc.kill()
    raise AssertionError("uam-sitl did not start its children")


def _assert_no_orphans(kids: list[int], timeout: float = 10.0) -> None:
    """Every one of ``kids`` gone within ``timeout`` s."""
    gone = wait_for(lambda: not any(_alive(k) for k in kids), timeout, period=0.1)
    assert gone, f"orphan processes left: {[k for k in kids if _alive(k)]}"


def test_flight_ulog_holds_the_controller_and_the_plants_truth(two_runs):
    """uam-fc streams flight.ulg; uam-sitl appends the truth from the plant's log after it."""
    ulog = pytest.importorskip("pyulog")
    u = ulog.ULog(str(two_runs[0] / "flight.ulg"))
    assert not u.file_corruption
    est = u.get_dataset("vehicle_local_position").data
    true = u.get_dataset("vehicle_local_position_groundtruth").data
    assert est["timestamp"].size > 750 and true["timestamp"].size > 750  # 100 Hz over the 8 s flight
    common, i, j = np.intersect1d(est["timestamp"], true["timestamp"], return_indices=True)
    assert common.size > 0.9 * est["timestamp"].size  # lockstep: one clock for both
    err = np.hypot(est["x"][i] - true["x"][j], est["z"][i] - true["z"][j])
    assert np.median(err) < 0.02 and true["z"].min() < -0.8  # the estimate follows the truth; it climbed
    for name in ("end_effector_groundtruth", "contact_force_groundtruth", "vehicle_attitude_groundtruth"):
        assert u.get_dataset(name).data["timestamp"].size == true["timestamp"].size


def test_sigterm_stops_everything(mission, tmp_path):
    proc = _start_sitl(mission, tmp_path)
    try:
        kids = _wait_for_children(proc, 2)
        time.sleep(2.0)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode != 0
        assert "SIGTERM" in err
        _assert_no_orphans(kids)
    finally:
        if proc.poll() is None:
            proc.kill()


def test_crashed_plant_fails_the_run_with_the_reason(mission, tmp_path):
    proc = _start_sitl(mission, tmp_path)
    try:
        kids = _wait_for_children(proc, 2)
        time.sleep(2.0)
        plant = next(k for k in kids if "plant_process" in Path(f"/proc/{k}/cmdline").read_text())
        os.kill(plant, signal.SIGKILL)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode != 0
        assert "uam-plant" in err or "uam-fc" in err
        _assert_no_orphans(kids)
    finally:
        if proc.poll() is None:
            proc.kill()


def test_idle_vehicle_waits_on_the_ground_until_sigterm(tmp_path):
    # A ground station on loopback: the vehicle's first telemetry says the controller is up
    # (a fixed sleep was not enough on a loaded machine: SIGTERM reached uam-fc while it was
    # still importing, before it had a handler, and it left no summary).
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "uam_sitl.cli",
            "--out",
            str(tmp_path),
            "--gcs",
            f"udp://127.0.0.1:{gcs.getsockname()[1]}?bind=127.0.0.1:0",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    try:
        kids = _wait_for_children(proc, 2)
        assert wait_for_vehicle(gcs, proc, 60.0) is not None, "no telemetry from the idle vehicle within 60 s"
        time.sleep(2.0)
        assert proc.poll() is None, proc.stderr.read()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, err
        assert "idle vehicle on the ground" in err
        _assert_no_orphans(kids)
        summary = json.loads((tmp_path / "fc_summary.json").read_text())
        assert summary["mode"] == "realtime" and summary["exit_code"] == 0
        plant = dict(np.load(tmp_path / "plant_log.npz"))
        # Disarmed on the ground the whole time.
        assert np.all(np.abs(plant["p_ned"][:, 2]) < 0.01)
    finally:
        gcs.close()
        if proc.poll() is None:
            proc.kill()
