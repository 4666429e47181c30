"""The friction measured in flight: mission 2 flown in process on a high-friction table, and a
pressed line across the arm's plane that the measured friction makes infeasible.

The truth is the world file's Coulomb coefficient. The plant's friction is regularised below
its slip velocity (0.02 m/s: at the path's 0.1 m/s it gives 0.98 of the coefficient), and the
wrist force is low-passed and compensated, so the estimate is held to 0.05 of the truth. At
2 N and a 0.15 m lever the friction's yaw moment stays within 0.8 of the authority
(0.55 x 2 x 0.15 = 0.165 N m of 0.29), so the mission's force is kept.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import yaml
from test_contact_guard_flight import MISSION as LINE

from uam_sitl.runner import RunOptions, run_mission

from helpers import REPO

TOLERANCE = 0.05


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("friction")
    doc = yaml.safe_load((REPO / "config" / "missions" / "mission2.yaml").read_text())
    doc["mission"]["vehicle"] = str(REPO / "config" / "vehicle.yaml")
    doc["world"]["contact_planes"][0]["friction"] = 0.55
    path = tmp / "mission.yaml"
    path.write_text(yaml.safe_dump(doc))
    truth = float(yaml.safe_load(path.read_text())["world"]["contact_planes"][0]["friction"])
    return truth, run_mission(str(path), RunOptions(out_dir=tmp, progress=False, write_figures=False))


def test_estimate_converges_to_the_world_friction(flight):
    truth, run = flight
    m, log = run.metrics, run.log
    assert m["completed"] is True and m["failures"] == [], m["failures"]
    assert abs(m["friction_estimate"] - truth) <= TOLERANCE, (m["friction_estimate"], truth)
    # from the path's second second on, every estimate is within the tolerance
    path = np.nonzero(log["phase"] == "path")[0]
    later = path[log["t"][path] >= log["t"][path[0]] + 2.0]
    mu = log["friction_mu"][later]
    assert np.all(np.isfinite(mu)) and float(np.max(np.abs(mu - truth))) <= TOLERANCE
    # no estimate before the tool slides
    assert math.isnan(float(log["friction_mu"][path[0] - 1]))


def test_moment_within_the_share_keeps_the_mission_force(flight):
    _, run = flight
    log = run.log
    assert run.metrics["friction_force_scale_min"] == 1.0
    path = log["phase"] == "path"
    # the predicted moment peaks near mu F |r_h| = 0.55 x 2 x 0.15 where the tool slides across the lever
    assert 0.13 < float(np.max(log["friction_yaw_nm"][path])) < 0.8 * 0.29


def test_line_across_the_lever_on_a_rough_table_ends_with_a_guard_trip(tmp_path):
    # The guard's short line, 4 N, heading north, the tool 0.15 m ahead sliding east: across
    # the lever, M = mu F 0.15 = 0.36 N m at the table's 0.6 (0.29 N m available). The mission
    # assumes friction 0.1, so the load check lets it fly; the controller may not lower the
    # force (friction_force_min 1), so once the estimate says so the path cannot be flown.
    doc = copy.deepcopy(LINE)
    doc["mission"]["vehicle"] = str(REPO / "config" / "vehicle.yaml")
    doc["mission"]["steps"][3].update(force=4.0, friction=0.1)
    doc["world"]["contact_planes"][0]["friction"] = 0.6
    path = tmp_path / "line.yaml"
    path.write_text(yaml.safe_dump(doc))
    overlay = tmp_path / "overlay.yaml"
    # the force guard set aside (its limit 20 N): stick-slip at 4 N on this table peaks above the
    # default limit of 8 N, which would end the path for the force before the friction is measured
    overlay.write_text(yaml.safe_dump({"contact": {"friction_force_min": 1.0, "max_force": 20.0}}))
    run = run_mission(
        str(path), RunOptions(out_dir=tmp_path, progress=False, write_figures=False, controller_overlays=(overlay,))
    )
    m = run.metrics
    # The path cannot be flown: the guard ends it (with its figures) and the tool lets go and
    # retracts. Which reason comes first depends on how much the tool slides: the estimate only
    # takes sliding samples, and a tool that mostly sticks reads low (here about 0.33 of the
    # table's 0.6), so the yaw may saturate before the estimate alone proves the path infeasible.
    trips = [f for f in m["failures"] if f["kind"] == "contact_aborted"]
    assert len(trips) == 1 and trips[0]["reason"] in ("friction_exceeds_yaw_authority", "saturation"), m["failures"]
    if trips[0]["reason"] == "friction_exceeds_yaw_authority":
        assert "measured friction" in trips[0]["detail"] and "N m of yaw" in trips[0]["detail"], trips[0]
    # the friction was measured well above the 0.1 the mission assumed, and the force kept
    assert m["friction_estimate"] > 0.25 and m["friction_force_scale_min"] == 1.0
    log = run.log
    after = log["t"] > trips[0]["t_s"] + 0.5
    assert float(np.max(log["contact_force_n"][after])) < 0.5 and "retract" in set(log["phase"][after].tolist())
