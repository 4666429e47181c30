"""SITL with the plant's sensors as flown (issue 15): the ``vio`` preset in lockstep over real
MAVLink and Zenoh. Delayed odometry, IMU and arm states go out when delivered, stamped with
the time they were measured; the lockstep neither stalls nor times out. One short run
(mission 1's takeoff and a hover), bounded in time."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from helpers import REPO

pytestmark = pytest.mark.wallclock  # uam-sitl's processes flying over MAVLink/TCP and Zenoh


# Mission 1's first steps, shortened. Dropouts off: the controller's odometry timeout
# (failsafe.odometry_timeout 0.1 s) is shorter than vio's 0.2 s bursts - the navigation
# filter's dead reckoning is another part of issue 15.
VIO_HOVER = """
mission:
  name: vio_hover
  vehicle: {vehicle}
  start: ground
  steps:
    - {{type: takeoff, altitude: 1.0, duration: 2.5}}
    - {{type: hold, duration: 1.0}}
world:
  seed: 3
  sensors: {{preset: vio, odometry_dropout_prob: 0.0}}
"""

# Each ODOMETRY's stamp against the newest HIL_SENSOR stamp before it on the link (the
# controller's tlog: what it received, in order); run in a child (pymavlink's dialect is global).
_AGES = (
    "import sys\n"
    "from pymavlink import mavutil\n"
    "m = mavutil.mavlink_connection(sys.argv[1])\n"
    "imu = None; ages = []; n_imu = 0\n"
    "while True:\n"
    "    msg = m.recv_match()\n"
    "    if msg is None: break\n"
    "    t = msg.get_type()\n"
    "    if t == 'HIL_SENSOR': imu = msg.time_usec; n_imu += 1\n"
    "    elif t == 'ODOMETRY' and imu is not None: ages.append(imu - msg.time_usec)\n"
    "print(min(ages), max(ages), len(ages), n_imu)\n"
)


@pytest.fixture(scope="module")
def vio_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("vio")
    mission = d / "vio_hover.yaml"
    mission.write_text(VIO_HOVER.format(vehicle=REPO / "config" / "vehicle.yaml"))
    out = d / "out"
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "uam_sitl.cli",
            str(mission),
            "--transport",
            "mavlink",
            "--out",
            str(out),
            "--no-figures",
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    return out


def test_vio_lockstep_hovers_without_stalling(vio_run):
    m = json.loads((vio_run / "metrics.json").read_text())
    assert m["completed"] and m["failures"] == []
    assert m["lockstep_timeouts"] == 0 and m["stale_commands"] == 0
    assert m["hold_max_deviation_m"] < 0.03  # 10 mm measured (seed 3)
    # 500 Hz HIL_SENSOR + 30 Hz ODOMETRY (mocap: 250 Hz) went out; arm states at the wrist
    # sensor's 500 Hz (joints with them)
    sent, t = m["links"]["vehicle_plant"]["sent"], m["sim_time_s"]
    assert sent == pytest.approx(530.0 * t, rel=0.02)
    assert m["links"]["arm_plant"]["sent"] == pytest.approx(500.0 * t, rel=0.02)
    # everything but what was in flight when the controller closed the link at the end
    assert sent - 2 <= m["links"]["vehicle_fc"]["received"] <= sent


def test_vio_odometry_arrives_stamped_when_it_was_measured(vio_run):
    res = subprocess.run(
        [sys.executable, "-c", _AGES, str(vio_run / "vehicle_link.tlog")], capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0, res.stderr
    lo, hi, n_odo, n_imu = (int(v) for v in res.stdout.split())
    # Odometry measured at t_o goes out at step D in [t_o + 20, t_o + 30] ms (25 +- 5, whole
    # steps); the newest HIL_SENSOR before it went out at D - 1 or earlier, stamped 2-3 ms
    # before that (2 +- 0.5 ms, whole steps) on the 2 ms grid: its stamp - t_o is in
    # [20 - 1 - 3 - 1, 30 - 1 - 2] = [15, 27] ms (measured: 16-27). 1 ms of slack each side.
    # Undelayed (mocap) the age would be 0-2 ms.
    assert 14_000 <= lo <= hi <= 28_000 and hi - lo >= 4_000, (lo, hi)
    assert n_odo > 90 and n_imu > 1700
