"""Plant and controller on two "hosts": two network namespaces joined by a veth pair.

``uam-plant`` runs in namespace A listening on its veth address (MAVLink TCP and the Zenoh
listen endpoint on 10.200.X.1), ``uam-fc`` in namespace B connects to it from 10.200.X.2;
a tiny mission is flown in lockstep. Needs root and ``ip netns`` (skipped otherwise). The
namespaces (and with them the veth pair) are always deleted; every process is bounded.
"""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest

from uam_fc.control.params import load_controller

from helpers import HOP

pytestmark = pytest.mark.wallclock  # two processes fly over a veth pair, each with a deadline

RUN_TIMEOUT_S = 180.0


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20, check=check)


@pytest.fixture
def two_hosts():
    """(ns_a, ns_b, addr_a, addr_b); skips without root or ip netns; always cleans up."""
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root")
    if shutil.which("ip") is None:
        pytest.skip("iproute2 'ip' not found")
    tag = f"{os.getpid() % 10000}{random.randrange(100)}"
    ns_a, ns_b = f"uamA{tag}", f"uamB{tag}"
    veth_a, veth_b = f"uva{tag}", f"uvb{tag}"
    subnet = random.randrange(1, 255)
    addr_a, addr_b = f"10.200.{subnet}.1", f"10.200.{subnet}.2"
    created = []
    try:
        probe = _ip("netns", "add", ns_a, check=False)
        if probe.returncode != 0:
            pytest.skip(f"ip netns unavailable: {probe.stderr.strip()}")
        created.append(ns_a)
        _ip("netns", "add", ns_b)
        created.append(ns_b)
        _ip("link", "add", veth_a, "type", "veth", "peer", "name", veth_b)
        _ip("link", "set", veth_a, "netns", ns_a)
        _ip("link", "set", veth_b, "netns", ns_b)
        for ns, dev, addr in ((ns_a, veth_a, addr_a), (ns_b, veth_b, addr_b)):
            _ip("-n", ns, "addr", "add", f"{addr}/24", "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
        ping = subprocess.run(
            ["ip", "netns", "exec", ns_b, "ping", "-c", "1", "-W", "2", addr_a],
            capture_output=True,
            text=True,
            timeout=10,
        )
        if shutil.which("ping") is not None:
            assert ping.returncode == 0, ping.stdout + ping.stderr
        yield ns_a, ns_b, addr_a, addr_b
    finally:
        for ns in created:  # deleting a namespace deletes its end of the veth pair, hence both
            _ip("netns", "del", ns, check=False)
        leftover = _ip("netns", "list", check=False).stdout
        assert ns_a not in leftover and ns_b not in leftover


def _kill(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


def test_plant_and_controller_on_two_network_namespaces(two_hosts, tmp_path):
    ns_a, ns_b, addr_a, addr_b = two_hosts
    mission = tmp_path / "hop.yaml"
    mission.write_text(HOP)
    arm_hz = load_controller(None).rates.arm_hz
    vlink, alink = f"mavlink+tcp://{addr_a}:4560", f"zenoh://{addr_a}:7447"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    plant_argv = [
        "ip",
        "netns",
        "exec",
        ns_a,
        sys.executable,
        "-m",
        "uam_sitl.plant_process",
        "--mission",
        str(mission),
        "--vehicle-link",
        vlink,
        "--arm-link",
        alink,
        "--lockstep",
        "--arm-cmd-rate",
        str(arm_hz),
        "--connect-timeout",
        "60",
        "--summary",
        str(tmp_path / "plant_summary.json"),
        "--log",
        str(tmp_path / "plant_log.npz"),
    ]
    fc_argv = [
        "ip",
        "netns",
        "exec",
        ns_b,
        sys.executable,
        "-m",
        "uam_fc.onboard",
        "--mission",
        str(mission),
        "--vehicle-link",
        vlink,
        "--arm-link",
        alink,
        "--lockstep",
        "--arm-state-rate",
        "500",
        "--connect-timeout",
        "60",
        "--summary",
        str(tmp_path / "fc_summary.json"),
        "--log",
        str(tmp_path / "fc_log.npz"),
        "--tlog",
        str(tmp_path / "fc.tlog"),
    ]
    with open(tmp_path / "plant.txt", "wb") as pout, open(tmp_path / "fc.txt", "wb") as fout:
        plant = subprocess.Popen(plant_argv, stdout=pout, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env)
        fc = None
        try:
            fc = subprocess.Popen(fc_argv, stdout=fout, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env)
            rc_fc = fc.wait(timeout=RUN_TIMEOUT_S)
            rc_plant = plant.wait(timeout=30)
        finally:
            if fc is not None:
                _kill(fc)
            _kill(plant)
    out_fc = (tmp_path / "fc.txt").read_text(errors="replace")
    out_plant = (tmp_path / "plant.txt").read_text(errors="replace")
    assert rc_fc == 0, out_fc
    assert rc_plant == 0, out_plant
    fs = json.loads((tmp_path / "fc_summary.json").read_text())
    ps = json.loads((tmp_path / "plant_summary.json").read_text())
    print(
        f"\nnetns {addr_b} -> {addr_a}: {fs['ticks']} ticks, {fs['ticks_per_s_wall']:.0f} ticks/s wall, "
        f"latency p50 {fs['timing']['state_to_actuator_latency_s']['p50_s'] * 1e6:.0f} us"
    )
    assert fs["completed"] is True and fs["reason"] == "mission complete"
    assert fs["mission_time_s"] == pytest.approx(5.0, abs=0.011)
    assert ps["reason"] == "controller disconnected" and ps["exit_code"] == 0
    assert ps["lockstep_timeouts"] == 0
    # Every HIL_SENSOR was answered (the controller ticks are the plant's exchanges).
    assert ps["exchanges"] == fs["ticks"] and ps["arm_exchanges"] > 0
    assert fs["links"]["vehicle"]["connects"] == 1 and ps["vehicle_link"]["connects"] == 1
    assert fs["links"]["vehicle"]["dropped_malformed"] == 0 and fs["links"]["arm"]["lost"] == 0
    assert not fs["failsafe"]["odometry_failsafe"] and not fs["failsafe"]["arm_link_lost"]
    # The vehicle flew: the plant's truth log ends near the takeoff altitude.
    with np.load(tmp_path / "plant_log.npz") as z:
        cols = {k: z[k] for k in z.files}
    p_end = cols["p_ned"][-1]
    assert abs(p_end[2] + 1.0) < 0.05 and np.hypot(p_end[0], p_end[1]) < 0.05, p_end
