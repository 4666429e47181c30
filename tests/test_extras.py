"""The command lines without the optional extras: one line naming the extra and exit 2, or a
fallback that says so (the RK4 engine without MuJoCo, no figures without matplotlib).

Each command runs in a fresh interpreter whose ``sys.modules`` blocks the extra's modules
(an ``import`` of them raises ImportError there, as on a base install), bounded in time."""

from __future__ import annotations

import json
import subprocess
import sys

from helpers import REPO, write_hover_mission


def _run(blocked: list[str], module: str, argv: list[str]) -> subprocess.CompletedProcess:
    code = (
        f"import sys\nfor m in {blocked!r}:\n    sys.modules[m] = None\nsys.argv = {['prog', *argv]!r}\n"
        f"from {module} import main\nsys.exit(main())\n"
    )
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=REPO)


def test_uam_sitl_without_the_sim_extra_flies_rk4_without_figures_and_says_so(tmp_path):
    mission = write_hover_mission(tmp_path / "hover.yaml", 0.2)
    res = _run(
        ["mujoco", "matplotlib"],
        "uam_sitl.cli",
        [str(mission), "--transport", "inproc", "--quiet", "--out", str(tmp_path / "out")],
    )
    assert res.returncode in (0, 1), res.stderr
    assert "MuJoCo is not installed (pip install 'uam-fc[sim]'): flying the RK4 engine" in res.stderr
    assert "matplotlib is not installed (pip install 'uam-fc[sim]'): no figures" in res.stderr
    assert "Traceback" not in res.stderr
    assert json.loads((tmp_path / "out" / "metrics.json").read_text())["engine"] == "rk4"
    assert not list((tmp_path / "out").glob("*.png"))


def test_an_engine_asked_for_by_name_that_is_missing_is_one_line_and_exit_2(tmp_path):
    mission = write_hover_mission(tmp_path / "hover.yaml", 0.2)
    for module, argv in (
        ("uam_sitl.cli", [str(mission), "--engine", "mujoco", "--transport", "inproc"]),
        ("uam_sitl.plant_process", ["--mission", str(mission), "--engine", "mujoco"]),
    ):
        res = _run(["mujoco"], module, argv)
        assert res.returncode == 2, (module, res.stderr)
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and "needs mujoco" in lines[0] and "pip install 'uam-fc[sim]'" in lines[0], lines


def test_uam_campaign_without_the_campaign_extra_is_one_line_and_exit_2(tmp_path):
    res = _run(
        ["pyarrow"],
        "uam_sitl.campaign.cli",
        [str(REPO / "campaigns" / "mission1_seeds.yaml"), "--out", str(tmp_path / "c")],
    )
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'uam-fc[campaign]'" in lines[0], lines
    assert not (tmp_path / "c").exists()  # nothing flown
