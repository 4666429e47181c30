"""The default configuration files: one lookup (uam_fc.defaults), the packaging that ships them."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from uam_fc import defaults
from uam_fc.config import default_vehicle_path
from uam_fc.control.params import default_controller_path
from uam_fc.gcs.config import default_gcs_path
from uam_fc.onboard.cli import main as fc_main

ROOT = Path(__file__).resolve().parents[1]


def test_defaults_are_the_checkout_config_dir():
    assert defaults.config_dir() == (ROOT / "config").resolve()
    assert default_vehicle_path() == ROOT / "config" / "vehicle.yaml"
    assert default_controller_path() == ROOT / "config" / "controller.yaml"
    assert default_gcs_path() == ROOT / "config" / "gcs.yaml"
    # the package's data directory is a link to config/, not a copy
    link = ROOT / "src" / "uam_fc" / "_config"
    assert link.is_symlink() and link.resolve() == (ROOT / "config").resolve()


def test_every_package_is_discovered_and_every_config_file_is_package_data():
    from setuptools.discovery import PackageFinder

    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    find = cfg["packages"]["find"]
    found = set()
    for where in find["where"]:
        found |= set(PackageFinder.find(str(ROOT / where), include=find["include"], exclude=find["exclude"]))
    for init in list((ROOT / "src").rglob("__init__.py")) + list((ROOT / "sitl").rglob("__init__.py")):
        rel = init.parent.relative_to(ROOT / ("src" if init.is_relative_to(ROOT / "src") else "sitl"))
        assert ".".join(rel.parts) in found, rel
    # every YAML and README under config/ matches a package-data pattern of uam_fc._config
    patterns = cfg["package-data"]["uam_fc._config"]
    for p in (ROOT / "config").rglob("*"):
        if p.is_file() and p.suffix in (".yaml", ".md"):
            rel = p.relative_to(ROOT / "config")
            assert any(rel.match(pat) and len(rel.parts) == len(Path(pat).parts) for pat in patterns), rel


def test_names_resolve_and_print_config(capsys):
    table = defaults.names()
    for name in ("vehicle", "controller", "gcs", "mission1", "mission2", "controller/vio", "plants/nominal"):
        assert defaults.resolve_name(name).is_file(), name
    assert fc_main(["--print-config", "mission1"]) == 0
    assert capsys.readouterr().out == (ROOT / "config/missions/mission1.yaml").read_text()
    assert fc_main(["--print-config"]) == 0
    listed = capsys.readouterr().out.split()
    assert set(table) <= set(listed)
    assert fc_main(["--print-config", "nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "one of:" in err[0] and "mission1" in err[0]


def test_write_config_keeps_the_references(tmp_path):
    from uam_fc.mission import load_mission

    assert fc_main(["--write-config", str(tmp_path / "cfg")]) == 0
    mf = load_mission(tmp_path / "cfg" / "missions" / "mission1.yaml")
    assert Path(mf.mission.vehicle_path).resolve() == (tmp_path / "cfg" / "vehicle.yaml").resolve()
    # a second copy into the same place refuses instead of overwriting edits
    assert fc_main(["--write-config", str(tmp_path / "cfg")]) == 2


def test_uam_fc_print_config_as_a_command(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "uam_fc.onboard", "--print-config", "gcs"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout == (ROOT / "config/gcs.yaml").read_text()


@pytest.mark.parametrize("name", ["vehicle.yaml", "controller"])
def test_names_accept_the_yaml_suffix(name):
    assert defaults.resolve_name(name).suffix == ".yaml"


def test_a_shipped_mission_by_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert defaults.file_or_shipped(Path("mission1")) == ROOT / "config" / "missions" / "mission1.yaml"
    (tmp_path / "mission1").write_text("mine")  # a file of that name where the user is wins
    assert defaults.file_or_shipped(Path("mission1")) == Path("mission1")
    assert defaults.file_or_shipped(Path("sub/mission1")) == Path("sub/mission1")
    assert defaults.file_or_shipped(Path("nope")) == Path("nope")
    assert defaults.file_or_shipped(None) is None
