"""Campaign files: validation at load, and the runs' scenarios (no flying here).

The executors, the store and the CLI are tested in tests/test_campaign_run.py.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml

from uam_fc.config import ConfigError
from uam_sitl.campaign.distributions import Dist, parse_key_path, parse_value, set_path
from uam_sitl.campaign.scenario import build_tasks, rng_for
from uam_sitl.campaign.spec import load_campaign

from helpers import REPO

DATA = Path(__file__).resolve().parent / "data" / "campaign"


def _write(tmp_path: Path, body: dict, name: str = "c.yaml") -> Path:
    p = tmp_path / name
    base = {"base": str(DATA / "short_hold.yaml"), "runs": 2, "seed": 3}
    base.update(body)
    p.write_text(yaml.safe_dump(base))
    return p


@pytest.mark.parametrize(
    "body, where, what",
    [
        ({"runs": 0}, "runs", "must be >= 1"),
        ({"base": "nowhere.yaml"}, "base", "file not found"),
        ({"vary": {"world.wind.gust_std": {"uniform": [1.0, 0.0]}}}, "vary.world.wind.gust_std", "a <= b"),
        ({"vary": {"world.wind.gust_std": {"Uniform": [0.0, 1.0]}}}, "vary.world.wind.gust_std", "lower case"),
        ({"vary": {"world.wind.gust_std": {"loguniform": [0.0, 1.0]}}}, "vary.world.wind.gust_std", "0 < a"),
        ({"vary": {"world.wind.gust_std": {"integers": [0.5, 2]}}}, "vary.world.wind.gust_std", "two integers"),
        ({"vary": {"wrold.wind.gust_std": 1.0}}, "vary.wrold.wind.gust_std", "starts with mission, world, controller"),
        ({"vary": {"world.wind..gust": 1.0}}, "vary.world.wind..gust", "bad key path"),
        ({"vary": {"nosuchgen": {}}}, "vary.nosuchgen", "not a key path"),
        ({"ablation": "best"}, "ablation", "must be one of"),
        ({"keep": "worst"}, "keep", "worst:K"),
        ({"transport": "udp"}, "transport", "must be one of"),
        ({"pass": ["success_rate >> 1"]}, "pass[0]", ""),
        ({"matrix": {"a": {"x/y": {}}}}, "matrix.a", "without '/'"),
        ({"matrix": {"a": {"x": {"ablation": "pd", "speed": 1}}}}, "matrix.a.x", "unknown key(s): speed"),
        (
            {"matrix": {"a": {"x": {"ablation": "pd"}}, "b": {"y": {"ablation": "full"}}}},
            "matrix.b.y.ablation",
            "set by two axes",
        ),
        (
            {"matrix": {"a": {"x": {"set": {"world.seed": {"uniform": [0, 1]}}}}}},
            "matrix.a.x.set.world.seed",
            "sets constants",
        ),
        ({"colour": "red"}, "<top>", "unknown key(s): colour"),
    ],
)
def test_bad_campaign_names_file_and_key(tmp_path, body, where, what):
    p = _write(tmp_path, body)
    with pytest.raises(ConfigError) as ei:
        load_campaign(p)
    msg = str(ei.value)
    assert msg.startswith(f"{p}: {where}:"), msg
    assert what in msg, msg


def test_a_draw_that_makes_the_mission_invalid_fails_at_load_naming_the_run(tmp_path):
    p = _write(tmp_path, {"vary": {"world.disturbances[0].t_start": {"uniform": [-2.0, -1.0]}}})
    spec = load_campaign(p)
    with pytest.raises(ConfigError) as ei:
        build_tasks(spec)
    msg = str(ei.value)
    assert "run 0" in msg and "world.disturbances[0].t_start" in msg and "must be >= 0" in msg


def test_a_key_path_into_a_missing_list_entry_is_an_error_not_a_new_entry(tmp_path):
    p = _write(tmp_path, {"vary": {"world.disturbances[3].t_start": 1.0}})
    with pytest.raises(ConfigError, match=r"run 0 \(draw 0\): .*disturbances\[3\]: no such list entry"):
        build_tasks(load_campaign(p))


def test_distributions_draw_inside_their_support():
    rng = np.random.default_rng(0)
    u = parse_value({"uniform": [1.0, 2.0]}, "f", "k")
    lu = parse_value({"loguniform": [1e3, 2e4]}, "f", "k")
    it = parse_value({"integers": [2, 4]}, "f", "k")
    ch = parse_value({"choice": ["a", 3]}, "f", "k")
    xs = [u.sample(rng) for _ in range(500)]
    ls = [lu.sample(rng) for _ in range(500)]
    ints = {it.sample(rng) for _ in range(200)}
    assert 1.0 <= min(xs) and max(xs) <= 2.0
    assert 1e3 <= min(ls) and max(ls) <= 2e4
    # log-uniform: the median is the geometric mean sqrt(1e3 * 2e4) = 4472 (+- ~10 % at n = 500)
    assert abs(np.median(ls) / 4472.1 - 1.0) < 0.15
    assert ints == {2, 3, 4}
    assert {ch.sample(rng) for _ in range(50)} == {"a", 3}
    assert parse_value(0.5, "f", "k").sample(rng) == 0.5


def test_set_path_creates_mappings_but_not_list_entries():
    doc = {"world": {"wind": None, "disturbances": [{"t_start": 1.0}]}}
    set_path(doc, parse_key_path("world.wind.gust_std", "f", "k"), 0.3)
    set_path(doc, parse_key_path("world.disturbances[0].torque_ned", "f", "k"), [0.1, 0, 0])
    assert doc["world"]["wind"] == {"gust_std": 0.3}
    assert doc["world"]["disturbances"][0]["torque_ned"] == [0.1, 0, 0]
    with pytest.raises(KeyError):
        set_path(doc, parse_key_path("world.disturbances[1].t_start", "f", "k"), 2.0)


def test_runs_are_numbered_variant_grid_draw_and_draws_are_paired():
    spec = load_campaign(DATA / "small.yaml")
    assert (spec.runs, spec.n_grid, len(spec.variants), spec.n_total) == (3, 2, 2, 12)
    tasks = build_tasks(spec)
    assert [t.run for t in tasks] == list(range(12))
    assert [(t.variant, t.grid, t.index) for t in tasks[:4]] == [
        ("thesis", 0, 0),
        ("thesis", 0, 1),
        ("thesis", 0, 2),
        ("thesis", 1, 0),
    ]
    key = "vary.world.disturbances[0].torque_ned[0]"
    # draw i is the same scenario in every variant and at every grid point (paired comparisons)
    for i in range(3):
        same = [t for t in tasks if t.index == i]
        assert len({t.sampled[key] for t in same}) == 1
        assert len({t.seed for t in same}) == 1 and same[0].seed == spec.seed + i
        assert {t.ablation for t in same} == {"thesis", "full"}
        assert {t.controller_doc["position"]["k_p"][0] for t in same} == {2.0, 2.5}
    # what was drawn is what the run flies
    for t in tasks:
        assert t.mission_doc["world"]["disturbances"][0]["torque_ned"][0] == t.sampled[key]
        assert t.mission_doc["world"]["seed"] == t.seed
    # the documents hold absolute paths, so they fly from any folder
    assert Path(tasks[0].mission_doc["mission"]["vehicle"]).is_absolute()


def test_scenarios_are_deterministic_and_each_key_has_its_own_stream(tmp_path):
    spec = load_campaign(DATA / "small.yaml")
    a, b = build_tasks(spec), build_tasks(spec)
    assert [t.scenario_sha for t in a] == [t.scenario_sha for t in b]
    assert [t.mission_doc for t in a] == [t.mission_doc for t in b]
    # Adding a key leaves the other keys' draws as they were.
    body = yaml.safe_load((DATA / "small.yaml").read_text())
    body["base"] = str(DATA / "short_hold.yaml")
    body["vary"]["world.wind.gust_std"] = {"uniform": [0.0, 0.5]}
    more = build_tasks(load_campaign(_write(tmp_path, body)))
    key = "vary.world.disturbances[0].torque_ned[0]"
    assert [t.sampled[key] for t in more] == [t.sampled[key] for t in a]
    assert all(t.scenario_sha != u.scenario_sha for t, u in zip(more, a))
    # the stream of a key is numpy's SeedSequence of (seed, draw, crc32(key)): documented, so reproducible anywhere
    d = Dist("uniform", (0.0, 0.2))
    assert a[1].sampled[key] == d.sample(rng_for(spec.seed, 1, "world.disturbances[0].torque_ned[0]"))


def test_plant_overlay_replaces_world_keys_and_variant_sets_win(tmp_path):
    body = {
        "plant": str(REPO / "config/plants/model_errors.yaml"),
        "vary": {"controller.position.lam[0]": {"uniform": [2.0, 3.0]}},
        "matrix": {"gain": {"low": {"set": {"controller.position.lam[0]": 1.0}}, "drawn": {}}},
    }
    tasks = build_tasks(load_campaign(_write(tmp_path, body)))
    errors = yaml.safe_load((REPO / "config/plants/model_errors.yaml").read_text())["world"]["vehicle_errors"]
    for t in tasks:
        assert t.mission_doc["world"]["vehicle_errors"] == errors
        assert t.mission_doc["world"]["disturbances"]  # the mission's other world keys stay
    low = [t for t in tasks if t.variant == "low"]
    drawn = [t for t in tasks if t.variant == "drawn"]
    assert {t.controller_doc["position"]["lam"][0] for t in low} == {1.0}
    assert all(2.0 <= t.controller_doc["position"]["lam"][0] <= 3.0 for t in drawn)


def test_shipped_campaigns_load_and_build(tmp_path):
    files = sorted((REPO / "campaigns").glob("*.yaml"))
    assert {f.stem for f in files} >= {"mission1_seeds", "mission2_seeds", "ablation"}
    for f in files:
        spec = load_campaign(f)
        tasks = build_tasks(spec, range(min(spec.n_total, 3)))
        assert len(tasks) == min(spec.n_total, 3), f
    abl = load_campaign(REPO / "campaigns/ablation.yaml")
    assert abl.n_total == 2 * 7 * 2 * 10
    assert load_campaign(REPO / "campaigns/mission1_seeds.yaml").runs >= 20
    assert load_campaign(REPO / "campaigns/mission2_seeds.yaml").runs >= 20


def test_build_tasks_does_not_touch_the_spec(tmp_path):
    spec = load_campaign(DATA / "small.yaml")
    before = copy.deepcopy(spec.vary)
    build_tasks(spec)
    assert spec.vary == before
