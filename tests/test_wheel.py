"""The wheel as a user installs it: built from this tree, installed WITHOUT extras into its own
venv (``.venv-wheel``, which ``python3 dev.py test`` builds before pytest from the lock's pins
of the base dependencies), run away from the checkout.

* the installed packages and default files are the wheel's, not the checkout's;
* ``uam-fc --print-config`` writes the shipped files;
* a command that needs a missing extra says so in one line;
* ``uam-fc`` from the wheel flies against a ``uam-plant`` of the development environment over
  loopback in lockstep exactly as the checkout's ``uam-fc`` does (two venvs, one flight, the
  truth logs equal bit for bit);
* ``uam-sitl --engine rk4`` from the wheel (in one process) gives the checkout's metrics.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers import REPO

pytestmark = pytest.mark.wallclock  # child processes over TCP/Zenoh loopback, with deadlines

MISSION = """
mission:
  name: wheel
  vehicle: {vehicle}
  start: ground
  steps:
    - {{type: takeoff, altitude: 0.5, duration: 1.0}}
    - {{type: arm_move, target_frd: [0.2, 0.0, 0.25], duration: 0.5}}
    - {{type: hold, duration: 0.5}}
world:
  seed: 5
"""
WALL_FIELDS = {"wall_time_s", "real_time_factor", "launch_wall_time_s", "tlog", "links"}


@pytest.fixture(scope="module")
def venv() -> Path:
    named = os.environ.get("UAM_FC_WHEEL_VENV")
    path = Path(named) if named else REPO / ".venv-wheel"
    if not (path / "bin" / "uam-fc").exists():
        if named:
            pytest.fail(f"UAM_FC_WHEEL_VENV={named} has no uam-fc: dev.py did not build it")
        pytest.skip("no .venv-wheel: `python3 dev.py test` builds it (the wheel without extras)")
    return path


def _env() -> dict:
    """The environment of a user's shell: nothing that points into the checkout."""
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}


def _run(argv, cwd, timeout=120.0, env=None):
    return subprocess.run(argv, cwd=cwd, env=env or _env(), capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def mission(tmp_path_factory) -> Path:
    # the vehicle file: the installed copy is the same file as the checkout's
    path = tmp_path_factory.mktemp("wheel_mission") / "wheel.yaml"
    path.write_text(MISSION.format(vehicle=REPO / "config" / "vehicle.yaml"))
    return path


def test_the_wheel_runs_its_own_packages_and_files(venv, tmp_path):
    r = _run(
        [
            str(venv / "bin" / "python"),
            "-c",
            "import uam_fc, uam_sitl, uam_fc.trajectory, uam_sitl.world, uam_sitl.campaign.generators\n"
            "from uam_fc.defaults import config_dir\n"
            "print(uam_fc.__file__); print(uam_sitl.__file__); print(config_dir())",
        ],
        tmp_path,
    )
    assert r.returncode == 0, r.stderr
    for line in r.stdout.split():
        assert not Path(line).resolve().is_relative_to(REPO.resolve()) or ".venv-wheel" in line, line
        assert "site-packages" in line, line
    r = _run([str(venv / "bin" / "uam-fc"), "--print-config", "controller/vio"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout == (REPO / "config" / "controller" / "vio.yaml").read_text()
    r = _run([str(venv / "bin" / "uam-fc"), "--write-config", str(tmp_path / "cfg")], tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "cfg" / "missions" / "mission1.yaml").read_text() == (
        REPO / "config" / "missions" / "mission1.yaml"
    ).read_text()


def test_missing_extras_are_one_line(venv, tmp_path, mission):
    r = _run([str(venv / "bin" / "uam-sitl"), str(mission), "--engine", "mujoco", "--out", str(tmp_path)], tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'uam-fc[sim]'" in lines[0], r.stderr
    r = _run([str(venv / "bin" / "uam-campaign"), str(REPO / "campaigns" / "ablation.yaml")], tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'uam-fc[campaign]'" in lines[0], r.stderr


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _pair(fc_argv0: list[str], mission: Path, out: Path, fc_env: dict) -> tuple[dict, dict]:
    """One lockstep flight: the development environment's uam-plant (rk4) and the uam-fc of
    ``fc_argv0``, over MAVLink/TCP and Zenoh on loopback. Returns the plant's truth log and
    the onboard summary."""
    from uam_sitl.sensor_delay import lockstep_arm_lag_s
    from uam_sitl.world import load_world

    s = load_world(mission, None).sensors
    lag = lockstep_arm_lag_s(s.arm_latency_ms, s.arm_jitter_ms, s.arm_state_rate_hz, 1e-3)
    out.mkdir(parents=True, exist_ok=True)
    mav, zen = f"mavlink+tcp://127.0.0.1:{_free_port()}", f"zenoh://127.0.0.1:{_free_port()}"
    links = ["--vehicle-link", mav, "--arm-link", zen, "--lockstep"]
    plant = subprocess.Popen(
        [sys.executable, "-m", "uam_sitl.plant_process", "--mission", str(mission), "--engine", "rk4", *links]
        + ["--arm-cmd-rate", "100", "--log", str(out / "plant_log.npz"), "--summary", str(out / "plant.json")],
        cwd=out,
        stdout=subprocess.DEVNULL,
        stderr=open(out / "plant.txt", "w"),
    )
    try:
        fc = _run(
            [*fc_argv0, "--mission", str(mission), *links, "--arm-state-rate", repr(float(s.arm_state_rate_hz))]
            + ["--arm-state-delay", repr(float(lag)), "--no-gcs", "--summary", str(out / "fc.json")],
            out,
            timeout=120.0,
            env=fc_env,
        )
        assert plant.wait(timeout=60) == 0, (out / "plant.txt").read_text()
    finally:
        if plant.poll() is None:
            plant.kill()
            plant.wait(10)
    assert fc.returncode == 0, fc.stderr
    return dict(np.load(out / "plant_log.npz")), json.loads((out / "fc.json").read_text())


def test_uam_fc_from_the_wheel_flies_like_the_checkout(venv, mission, tmp_path):
    wheel_log, wheel_fc = _pair([str(venv / "bin" / "uam-fc")], mission, tmp_path / "wheel", _env())
    dev_log, dev_fc = _pair([sys.executable, "-m", "uam_fc.onboard"], mission, tmp_path / "dev", dict(os.environ))
    assert wheel_fc["completed"] and dev_fc["completed"]
    assert wheel_fc["ticks"] == dev_fc["ticks"] > 900  # 2 s at 500 Hz
    assert wheel_fc["controller"].endswith("site-packages/uam_fc/_config/controller.yaml")
    assert set(wheel_log) == set(dev_log)
    for k in dev_log:
        assert np.array_equal(wheel_log[k], dev_log[k], equal_nan=True), k


def test_uam_sitl_rk4_from_the_wheel_gives_the_checkouts_metrics(venv, mission, tmp_path):
    # in one process (the pair above flies the wheel's uam-fc over the links)
    args = [str(mission), "--engine", "rk4", "--transport", "inproc", "--quiet", "--no-figures"]
    r = _run([str(venv / "bin" / "uam-sitl"), *args, "--out", str(tmp_path / "wheel")], tmp_path, timeout=180)
    assert r.returncode == 0, r.stderr
    r2 = subprocess.run(
        [sys.executable, "-m", "uam_sitl.cli", *args, "--out", str(tmp_path / "dev")],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert r2.returncode == 0, r2.stderr
    a, b = (json.loads((tmp_path / d / "metrics.json").read_text()) for d in ("wheel", "dev"))
    assert a["completed"] and a["engine"] == "rk4"
    diff = {k for k in set(a) | set(b) if k not in WALL_FIELDS and a.get(k) != b.get(k)}
    assert not diff, {k: (a.get(k), b.get(k)) for k in diff}
