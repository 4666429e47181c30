"""Controller overlays: partial controller files merged over the controller file, on the
command lines, in process and in campaigns; and the launcher's check of the controller's
navigation settings against the sensors the plant simulates."""

from __future__ import annotations

import argparse
import dataclasses
import json

import pytest
import yaml

from uam_fc.config import ConfigError
from uam_fc.control.params import controller_document, load_controller, merge_overlay
from uam_fc.onboard.cli import build_parser as fc_parser

from helpers import REPO, write_hover_mission

VIO = REPO / "config" / "controller" / "vio.yaml"
DEGRADED = REPO / "config" / "controller" / "degraded.yaml"


def test_merge_puts_mappings_key_by_key_and_replaces_the_rest():
    base = {"nav": {"odometry_rate": 250.0, "position_noise": 0.001}, "arm": {"comfort_frd": [0.1, 0.0, 0.2]}}
    over = {"nav": {"odometry_rate": 30.0}, "arm": {"comfort_frd": [0.2, 0.0, 0.3]}, "rates": {"arm_hz": 50.0}}
    out = merge_overlay(base, over)
    assert out == {
        "nav": {"odometry_rate": 30.0, "position_noise": 0.001},
        "arm": {"comfort_frd": [0.2, 0.0, 0.3]},
        "rates": {"arm_hz": 50.0},
    }
    assert base["nav"]["odometry_rate"] == 250.0  # neither input is changed


def test_the_shipped_overlays_change_only_the_navigation_filter_and_the_touch_latency():
    base = load_controller()
    for path, rate, horizon, latency in ((VIO, 30.0, 1.5, 0.015), (DEGRADED, 20.0, 2.0, 0.026)):
        cp = load_controller(None, [path])
        assert (cp.nav.odometry_rate, cp.nav.dead_reckoning_s) == (rate, horizon)
        assert cp.failsafe.odometry_timeout == horizon  # follows the horizon, as in the file
        assert cp.source.endswith(f"controller.yaml + {path}")
        assert cp.attitude == base.attitude and cp.position == base.position
        # the suite's wrist latency is the only contact setting an overlay sets
        assert cp.contact.touch_latency == latency
        assert dataclasses.replace(cp.contact, touch_latency=base.contact.touch_latency) == base.contact
    # in order: the last one wins
    assert load_controller(None, [VIO, DEGRADED]).nav.odometry_rate == 20.0
    assert load_controller(None, [DEGRADED, VIO]).nav.odometry_rate == 30.0


def test_a_bad_overlay_fails_naming_its_file_and_key(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("nav:\n  odometry_rte: 30.0\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml: nav: unknown key.*odometry_rte"):
        load_controller(None, [bad])
    bad.write_text("nav:\n  odometry_rate: -3.0\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml: nav\.odometry_rate"):
        load_controller(None, [bad])
    bad.write_text("- nav\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml: a controller file is a mapping"):
        load_controller(None, [bad])


def test_an_overlay_is_judged_with_its_base_where_a_rule_needs_both(tmp_path):
    # an arm rate that divides the base's inner rate: fine merged, whatever it would be alone
    base = tmp_path / "base.yaml"
    base.write_text(yaml.safe_dump({"rates": {"inner_hz": 600.0, "outer_hz": 100.0, "arm_hz": 100.0}}))
    over = tmp_path / "over.yaml"
    over.write_text(yaml.safe_dump({"rates": {"arm_hz": 200.0}}))
    assert load_controller(base, [over]).rates.arm_hz == 200.0
    doc, source = controller_document(base, [over])
    assert doc["rates"] == {"inner_hz": 600.0, "outer_hz": 100.0, "arm_hz": 200.0}
    assert source == f"{base} + {over}"


def test_the_command_lines_take_overlays_in_order():
    from uam_sitl.cli import build_parser, fc_args

    args = fc_parser().parse_args(["--controller-overlay", str(VIO), "--controller-overlay", str(DEGRADED)])
    assert args.controller_overlay == [VIO, DEGRADED]
    sitl = build_parser().parse_args(["m.yaml", "--controller-overlay", str(VIO)])
    assert fc_args(sitl)[:2] == ["--controller-overlay", str(VIO)]  # handed on to uam-fc
    assert fc_args(argparse.Namespace(**{**vars(sitl), "controller_overlay": []}))[:1] != ["--controller-overlay"]


def _vio_mission(tmp_path, preset: str):
    doc = yaml.safe_load((REPO / "config" / "missions" / "mission1.yaml").read_text())
    doc["mission"]["vehicle"] = str(REPO / "config" / "vehicle.yaml")
    doc["world"]["sensors"] = {"preset": preset}
    path = tmp_path / f"{preset}.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_nav_settings_that_do_not_fit_the_plants_sensors_are_named(tmp_path):
    from uam_sitl.nav_fit import nav_fit_warnings
    from uam_sitl.world import load_world

    vio = load_world(_vio_mission(tmp_path, "vio")).sensors
    w = nav_fit_warnings(vio, load_controller().nav)
    assert len(w) == 3
    assert "30 Hz (world.sensors.odometry_rate_hz)" in w[0] and "250 Hz (nav.odometry_rate)" in w[0]
    assert "--controller-overlay config/controller/vio.yaml" in w[0]
    assert "3 mm" in w[1] and "1 mm" in w[1]
    # 0.005 per sample at 30 Hz, Exp(0.2 s): exp(-0.5 / 0.2) of them outlive 0.5 s; over 60 s
    assert "about 52 % of 60 s flights would end in nav_lost" in w[2]
    assert nav_fit_warnings(vio, load_controller(None, [VIO]).nav) == []
    mocap = load_world(_vio_mission(tmp_path, "mocap")).sensors
    assert nav_fit_warnings(mocap, load_controller().nav) == []
    late = load_world(_vio_mission(tmp_path, "vio")).sensors.__class__(odometry_latency_ms=250.0)
    assert any("250 ms late" in x for x in nav_fit_warnings(late, load_controller().nav))


def test_an_in_process_run_flies_with_the_overlay_and_records_the_check(tmp_path):
    from uam_sitl.runner import RunOptions, run_mission

    mission = _vio_mission(tmp_path, "vio")
    m = run_mission(
        mission,
        RunOptions(
            out_dir=tmp_path / "a",
            progress=False,
            write_figures=False,
            write_log=False,
            controller_overlays=(VIO,),
            max_time_s=1.0,
        ),
    ).metrics
    assert m["controller_warnings"] == []
    m = run_mission(
        mission,
        RunOptions(out_dir=tmp_path / "b", progress=False, write_figures=False, write_log=False, max_time_s=1.0),
    ).metrics
    assert len(m["controller_warnings"]) == 3
    assert json.loads((tmp_path / "b" / "metrics.json").read_text())["controller_warnings"] == m["controller_warnings"]


def test_a_campaign_overlay_gives_the_documents_its_inline_keys_gave(tmp_path):
    from uam_sitl.campaign.scenario import build_tasks
    from uam_sitl.campaign.spec import load_campaign

    base = REPO / "config" / "missions" / "mission2.yaml"
    overlay = yaml.safe_load(VIO.read_text())
    inline = {"world.sensors": {"preset": "vio"}}
    for section, keys in overlay.items():
        inline.update({f"controller.{section}.{k}": v for k, v in keys.items()})
    a = tmp_path / "inline.yaml"
    a.write_text(
        yaml.safe_dump(
            {"name": "x", "base": str(base), "runs": 2, "seed": 3, "matrix": {"s": {"vio": {"set": inline}}}}
        )
    )
    b = tmp_path / "overlay.yaml"
    b.write_text(
        yaml.safe_dump(
            {
                "name": "x",
                "base": str(base),
                "runs": 2,
                "seed": 3,
                "matrix": {
                    "s": {"vio": {"controller_overlays": [str(VIO)], "set": {"world.sensors": {"preset": "vio"}}}}
                },
            }
        )
    )
    ta, tb = build_tasks(load_campaign(a)), build_tasks(load_campaign(b))
    assert [t.controller_doc for t in ta] == [t.controller_doc for t in tb]
    assert [t.scenario_sha for t in ta] == [t.scenario_sha for t in tb]
    c = tmp_path / "missing.yaml"
    c.write_text(yaml.safe_dump({"name": "x", "base": str(base), "runs": 1, "controller_overlays": ["nowhere.yaml"]}))
    with pytest.raises(ConfigError, match=r"missing\.yaml: controller_overlays\.0: file not found"):
        load_campaign(c)


@pytest.mark.wallclock
def test_uam_sitl_hands_the_overlay_to_uam_fc_over_the_links(tmp_path):
    import subprocess
    import sys

    mission = write_hover_mission(tmp_path / "hover.yaml", 0.3, sensors={"preset": "vio"})
    out = tmp_path / "out"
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
            "--no-gcs",
            "--controller-overlay",
            str(VIO),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
    )
    summary = json.loads((out / "fc_summary.json").read_text())
    assert summary["controller"].endswith(f"controller.yaml + {VIO}"), res.stderr
    assert json.loads((out / "metrics.json").read_text())["controller_warnings"] == []
    assert "warning: the plant's odometry" not in res.stderr
