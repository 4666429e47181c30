"""Campaign generators (sitl/uam_sitl/campaign/generators/): validation at load,
determinism, and that every generated document is a valid, consistent scenario - checked
against the loaders and the reference generator the flights use, not the generator's own
helpers. No flights (flown by hand: see the branch's report)."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import yaml

from uam_fc.config import ConfigError, load_vehicle
from uam_fc.mission import EePathStep, GotoStep, mission_from_dict
from uam_fc.trajectory import PlanePath
from uam_sitl.campaign.generators import GENERATORS, ORDER, GenContext, ScenarioError
from uam_sitl.world import world_from_document

from helpers import REPO

SRC = "camp.yaml"
CTX = GenContext(load_vehicle(REPO / "config" / "vehicle.yaml"), SRC)
MISSION2 = yaml.safe_load((REPO / "config" / "missions" / "mission2.yaml").read_text())
MISSION1 = yaml.safe_load((REPO / "config" / "missions" / "mission1.yaml").read_text())
TOOL_FRD = np.array((0.15, 0.0, 0.25))  # mission 2's arm target, carried by its approach goto


def base_doc(src=MISSION2) -> dict:
    doc = {"mission": copy.deepcopy(src["mission"]), "world": copy.deepcopy(src["world"]), "controller": {}}
    doc["mission"]["vehicle"] = str(REPO / "config" / "vehicle.yaml")
    return doc


def make(name, params):
    return GENERATORS[name](params, SRC, f"vary.{name}")


def apply(name, params, seed=0, doc=None):
    doc = base_doc() if doc is None else doc
    drawn = make(name, params).apply(np.random.default_rng(seed), doc, CTX)
    return doc, drawn


def load_both(doc):
    data = {"mission": doc["mission"], "world": doc["world"]}
    return mission_from_dict(data, "run.yaml").mission, world_from_document(data, "run.yaml")


def ee_step(plan) -> EePathStep:
    return next(s for s in plan.steps if isinstance(s, EePathStep))


CONTACT = yaml.safe_load((REPO / "campaigns" / "contact_any_surface.yaml").read_text())
HOLD = yaml.safe_load((REPO / "campaigns" / "disturbance_hold.yaml").read_text())


# -- validation ----------------------------------------------------------------------
@pytest.mark.parametrize(
    "name, params, key, what",
    [
        ("surface", {"tilt": 10}, "vary.surface", "unknown parameter(s): tilt"),
        ("surface", {"tilt_deg": {"grid": [0, 45]}}, "vary.surface.tilt_deg", "grid"),
        ("surface", {"tilt_deg": {"uniform": [0, 120]}}, "vary.surface.tilt_deg", "outside the range"),
        ("surface", {"tilt_deg": "steep"}, "vary.surface.tilt_deg", "must be a number"),
        ("surface", {"stiffness": 0.0}, "vary.surface.stiffness", "must be > 0"),
        ("path", {"segments": {"uniform": [1, 3]}}, "vary.path.segments", "integer"),
        ("path", {"length": 0.01}, "vary.path.length", ">= 0.02"),
        ("path", {"size": [0.5]}, "vary.path.size", "two positive lengths"),
        ("payload", {}, "vary.payload.mass", "missing parameter"),
        ("payload", {"mass": 0.1, "com": [0, 0]}, "vary.payload.com", "list of 3"),
        ("vehicle_errors", {"motor_time_constant": 2.0}, "vary.vehicle_errors.motor_time_constant", "<= 1"),
        ("disturbance", {"axis": [0, 0, 0]}, "vary.disturbance.axis", "non-zero"),
        ("disturbance", {"at": "tool"}, "vary.disturbance.at", "end_effector, vehicle"),
        ("disturbance", {"count": {"choice": [1, 2.5]}}, "vary.disturbance.count", "integer"),
        ("sensors", {"gyro_rate": 0}, "vary.sensors.gyro_rate", "> 0"),
        ("sensors", {"noise_scale": 2, "preset": "px4"}, "vary.sensors.noise_scale", "preset"),
        ("wind", [1, 2], "vary.wind", "must be a mapping"),
    ],
)
def test_bad_parameters_name_file_and_key(name, params, key, what):
    with pytest.raises(ConfigError) as exc:
        make(name, params)
    msg = str(exc.value)
    assert msg.startswith(f"{SRC}: {key}: "), msg
    assert what in msg, msg


def test_base_without_ee_path_is_a_config_error():
    with pytest.raises(ConfigError, match=r"camp.yaml: vary.surface: the base mission has no ee_path"):
        apply("surface", {"tilt_deg": 10}, doc=base_doc(MISSION1))


def test_generators_table():
    assert set(ORDER) == set(GENERATORS)
    assert all(GENERATORS[n].name == n for n in ORDER)


# -- determinism ---------------------------------------------------------------------
def _campaign_doc(camp, seed):
    doc = base_doc(MISSION2 if "surface" in camp["vary"] else MISSION1)
    drawn = {}
    for name in ORDER:
        if name in camp["vary"]:
            rng = np.random.default_rng(np.random.SeedSequence([seed, ORDER.index(name)]))
            drawn[name] = make(name, camp["vary"][name]).apply(rng, doc, CTX)
    return doc, drawn


@pytest.mark.parametrize("camp", [CONTACT, HOLD], ids=["contact_any_surface", "disturbance_hold"])
def test_same_stream_same_scenario(camp):
    a, da = _campaign_doc(camp, 7)
    b, db = _campaign_doc(camp, 7)
    c, _ = _campaign_doc(camp, 8)
    assert a == b and da == db  # the same arithmetic on the same draws: bit-identical
    assert a != c


# -- surface -------------------------------------------------------------------------
def _tilt_azimuth(n):
    n = np.asarray(n, dtype=float) / np.linalg.norm(n)
    return math.degrees(math.acos(-n[2])), math.degrees(math.atan2(n[1], n[0])) % 360.0


@pytest.mark.parametrize(
    "tilt, azimuth", [(0.0, 0.0), (20.0, 90.0), (45.0, 0.0), (45.0, 200.0), (90.0, 0.0), (90.0, 135.0), (90.0, 270.0)]
)
def test_surface_moves_path_plane_contact_plane_and_approach_together(tilt, azimuth):
    doc, drawn = apply("surface", {"tilt_deg": tilt, "azimuth_deg": azimuth, "friction": 0.4})
    plan, world = load_both(doc)
    step = ee_step(plan)
    cp = world.contact_planes[0]
    # the ee_path plane and the world's contact plane stay one surface
    np.testing.assert_array_equal(step.plane.point_ned, cp.point_ned)
    np.testing.assert_allclose(step.plane.normal_ned, cp.normal_ned, rtol=0, atol=1e-12)
    np.testing.assert_allclose(step.plane.u_ned, cp.u_ned, rtol=0, atol=1e-12)
    assert cp.friction == 0.4 and cp.size == (0.6, 0.6)
    t, a = _tilt_azimuth(cp.normal_ned)
    assert t == pytest.approx(tilt, abs=1e-6)  # acos near 0 loses half the digits
    if tilt > 0.0:
        assert math.cos(math.radians(a - azimuth)) == pytest.approx(1.0, abs=1e-9)
    assert drawn["tilt_deg"] == tilt and drawn["azimuth_deg"] == azimuth
    # the rotation is about the base plane's point (offset 0): it stays
    np.testing.assert_allclose(step.plane.point_ned, [1.0, 0.0, -1.0], rtol=0, atol=1e-12)
    # the approach goto (last goto before the ee_path) carries the tool to the same place
    # relative to the surface as in mission 2 (7 cm above the path start), facing it
    k = plan.steps.index(step)
    goto = next(s for s in reversed(plan.steps[:k]) if isinstance(s, GotoStep))
    tool = np.asarray(goto.position_ned) + _rz(goto.yaw, TOOL_FRD)
    np.testing.assert_allclose(step.plane.coords(tool), [-0.1, 0.0, 0.07], rtol=0, atol=1e-9)
    if tilt > 0.0:
        n = cp.normal_ned
        # the forward axis points into the surface: along -n's horizontal part
        fwd = np.array((math.cos(goto.yaw), math.sin(goto.yaw)))
        assert fwd @ (-n[:2] / np.linalg.norm(n[:2])) == pytest.approx(1.0, abs=1e-9)
    else:  # a flat table: mission 2 as it is, its gotos' heading written out
        base = base_doc()["mission"]["steps"]
        assert [s.get("position") for s in doc["mission"]["steps"]] == [s.get("position") for s in base]
        assert all(s.get("yaw", 0.0) == 0.0 for s in doc["mission"]["steps"])


def _rz(yaw, x):
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array((c * x[0] - s * x[1], s * x[0] + c * x[1], x[2]))


def test_surface_offset_moves_along_the_new_normal():
    doc, _ = apply("surface", {"tilt_deg": 90.0, "azimuth_deg": 180.0, "offset": 0.05})
    plan, world = load_both(doc)
    np.testing.assert_allclose(world.contact_planes[0].point_ned, [0.95, 0.0, -1.0], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ee_step(plan).plane.point_ned, world.contact_planes[0].point_ned)


def test_wall_facing_away_is_reached_over_its_top():
    """A wall facing north at north 1.0 m: the vehicle starts south of it, so the straight way
    in would take the tool through it. The inserted goto keeps the tool above the wall's top
    (NED z -1.3) on the way over, then the vehicle descends in front of it."""
    doc, drawn = apply("surface", {"tilt_deg": 90.0, "azimuth_deg": 0.0})
    assert drawn["via"] is True
    plan, world = load_both(doc)
    gotos = [s for s in plan.steps if isinstance(s, GotoStep)]
    assert len(gotos) == 4  # mission 2's three and the one over the wall
    over, down = gotos[1], gotos[2]
    np.testing.assert_array_equal(over.position_ned[:2], down.position_ned[:2])
    assert over.yaw == down.yaw
    wall_top = -1.0 - 0.3
    # both legs sampled as the sequencer flies them: position and yaw on one min-jerk fraction
    legs = [((0.75, 0.0, -1.6), 0.0, over), (over.position_ned, over.yaw, down)]
    for p0, yaw0, g in legs:
        for s in np.linspace(0.0, 1.0, 201):
            p = np.asarray(p0) + s * (np.asarray(g.position_ned) - np.asarray(p0))
            tool = p + _rz(yaw0 + s * math.remainder(g.yaw - yaw0, 2 * math.pi), TOOL_FRD)
            w = float((tool - world.contact_planes[0].point_ned) @ world.contact_planes[0].normal_ned)
            # above the top: the first leg starts where mission 2 has the tool, 5 cm over it,
            # and climbs; in front of the wall (w > 0) while descending
            assert tool[2] <= wall_top - 0.05 + 1e-12 or w > 0.05


def test_flat_table_keeps_mission_2():
    doc, drawn = apply("surface", {"tilt_deg": 0.0, "azimuth_deg": {"uniform": [0, 360]}})
    assert drawn["via"] is False and drawn["yaw_deg"] == 0.0
    base = base_doc()
    assert doc["world"]["contact_planes"][0]["point"] == [1.0, 0.0, -1.0]
    assert [s.get("position") for s in doc["mission"]["steps"]] == [s.get("position") for s in base["mission"]["steps"]]


def test_surface_without_its_contact_plane_is_refused():
    doc = base_doc()
    doc["world"]["contact_planes"][0]["point"] = [1.0, 0.0, -0.9]
    with pytest.raises(ConfigError, match="vary.surface: no world.contact_planes entry coincides"):
        apply("surface", {"tilt_deg": 10.0}, doc=doc)


# -- path ----------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(6))
def test_path_stays_inside_the_patch_minus_margin(seed):
    doc, drawn = _campaign_doc(CONTACT, seed)
    plan, world = load_both(doc)
    step = ee_step(plan)
    margin = CONTACT["vary"]["path"]["margin"]
    half = np.array(world.contact_planes[0].size) / 2 - margin
    assert all(seg.length >= 0.02 for seg in step.segments)
    assert len(step.segments) == drawn["path"]["n_segments"]
    assert sum(seg.length for seg in step.segments) == pytest.approx(drawn["path"]["length_m"], rel=1e-9)
    # the reference the sequencer tracks, sampled every ~1 mm of path
    path = PlanePath(step.segments, step.start_uv, step.speed, step.accel)
    t = np.linspace(0.0, path.duration, int(path.length / 0.001) + 2)
    uv = np.array([path.sample(x)[0] for x in t])
    assert np.all(np.abs(uv) <= half + 1e-9), (np.abs(uv).max(axis=0), half)
    assert 0.03 <= step.speed <= 0.15 and 0.5 <= step.force <= 5.0
    np.testing.assert_array_equal(step.plane.point_ned, world.contact_planes[0].point_ned)


def test_impossible_path_is_a_scenario_error_and_leaves_the_document():
    doc = base_doc()
    with pytest.raises(ScenarioError, match=r"camp.yaml: vary.path: no feasible scenario in 100 draws.*segment 0"):
        apply("path", {"size": [0.1, 0.1], "margin": 0.03, "length": 0.2, "arc_fraction": 0.0}, doc=doc)
    assert doc == base_doc()


# -- the world generators ---------------------------------------------------------------
def test_disturbances_have_unit_axes_and_the_drawn_magnitudes():
    params = dict(HOLD["vary"]["disturbance"], count=3)
    doc, drawn = apply("disturbance", params, seed=3, doc=base_doc(MISSION1))
    _, world = load_both(doc)
    assert len(world.disturbances) == 3
    for k, d in enumerate(world.disturbances):
        assert np.linalg.norm(d.torque_ned) == pytest.approx(drawn[f"torque[{k}]"], rel=1e-12)
        assert np.linalg.norm(d.force_ned) == pytest.approx(drawn[f"force[{k}]"], rel=1e-12)
        assert d.torque_ned[2] == drawn[f"torque_z[{k}]"]
        assert 11.5 <= d.t_start <= 14.0 and d.t_end - d.t_start == pytest.approx(drawn[f"duration[{k}]"])
    doc, drawn = apply(
        "disturbance", {"torque": 0.3, "axis": [0, 0, 2], "force_axis": [1, 0, 0], "force": 1.0}, doc=base_doc(MISSION1)
    )
    _, world = load_both(doc)
    (d,) = world.disturbances
    np.testing.assert_array_equal(d.torque_ned, [0.0, 0.0, 0.3])
    np.testing.assert_array_equal(d.force_ned, [1.0, 0.0, 0.0])
    assert d.t_end is None and d.t_start == 0.0


def test_random_axes_cover_the_sphere():
    """Uniform on the sphere: each component's mean 0 and mean square 1/3 (800 draws:
    standard errors 0.02 and 0.01)."""
    doc = base_doc(MISSION1)
    gen = make("disturbance", {"torque": 1.0, "count": 800})
    gen.apply(np.random.default_rng(5), doc, CTX)
    v = np.array([d["torque_ned"] for d in doc["world"]["disturbances"]])
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, rtol=0, atol=1e-12)
    assert np.all(np.abs(v.mean(axis=0)) < 0.08)
    assert np.all(np.abs((v**2).mean(axis=0) - 1 / 3) < 0.04)


def test_vehicle_errors_payload_wind_sensors_load_in_the_world():
    doc = base_doc()
    rng = np.random.default_rng(11)
    ve = make(
        "vehicle_errors",
        {
            "mass_scale": {"uniform": [0.9, 1.1]},
            "inertia_scale": [1.2, 1.0, {"uniform": [1.0, 1.1]}],
            "com_offset": 0.01,
            "thrust_scale": {"uniform": [0.9, 1.0]},
            "motor_time_constant": 0.03,
        },
    ).apply(rng, doc, CTX)
    pl = make(
        "payload", {"mass": {"uniform": [0.05, 0.1]}, "t_grasp": 5.0, "t_release": {"uniform": [10.0, 20.0]}}
    ).apply(rng, doc, CTX)
    wi = make("wind", {"speed": 2.0, "azimuth_deg": 90.0, "gust_std": 0.3}).apply(rng, doc, CTX)
    se = make("sensors", {"position_noise": 0.002, "noise_scale": 2.0, "odometry_rate": 100}).apply(rng, doc, CTX)
    _, world = load_both(doc)
    e = world.vehicle_errors
    assert e.mass_scale == ve["mass_scale"] and e.motor_time_constant == 0.03
    assert e.inertia_scale == (1.2, 1.0, ve["inertia_scale[2]"])
    assert len(set(e.thrust_scale)) == 4  # one draw per rotor
    assert e.com_offset_frd[2] == 0.0 and np.linalg.norm(e.com_offset_frd) == pytest.approx(0.01, rel=1e-12)
    (p,) = world.payloads
    assert p.mass == pl["mass"] and p.t_release == pl["t_release"] and p.t_grasp == 5.0
    np.testing.assert_allclose(p.inertia, 0.4 * p.mass * 0.02**2, rtol=1e-12)
    assert wi == {"speed": 2.0, "azimuth_deg": 90.0, "gust_std": 0.3}
    np.testing.assert_allclose(doc["world"]["wind"]["mean_ned"], [0.0, 2.0, 0.0], rtol=0, atol=1e-12)
    assert world.wind is not None
    assert world.sensors.position_noise == pytest.approx(0.004)  # drawn, then scaled
    assert world.sensors.force_noise == pytest.approx(0.1)  # the default 0.05, scaled
    assert world.sensors.attitude_noise == pytest.approx(math.radians(0.2))
    assert world.sensors.odometry_rate_hz == 100.0 and se["noise_scale"] == 2.0


def test_sensor_preset_passes_through():
    doc, drawn = apply("sensors", {"preset": {"choice": ["px4_sih", "bench"]}})
    preset = doc["world"]["sensors"]["preset"]
    assert preset in ("px4_sih", "bench") and drawn["preset"] == preset


def test_inertia_breaking_the_triangle_inequality_is_redrawn():
    """Izz 0.055 against Ixx + Iyy 0.058: Izz x 1.2 is no rigid body, so a draw of 1.0-1.2
    is kept only where it is one (1.2 * 0.055 > 0.058 above 1.054)."""
    for seed in range(20):
        doc, drawn = apply("vehicle_errors", {"inertia_scale": [1.0, 1.0, {"uniform": [1.0, 1.2]}]}, seed=seed)
        assert drawn["inertia_scale[2]"] * 0.055 <= 0.058
    with pytest.raises(ScenarioError, match="vary.vehicle_errors: no feasible scenario"):
        apply("vehicle_errors", {"inertia_scale": [1.0, 1.0, 1.2]})


def test_all_generators_together_make_loadable_documents():
    vary = dict(CONTACT["vary"])
    vary.update(HOLD["vary"])
    vary.update(
        vehicle_errors={"mass_scale": {"normal": [1.0, 0.05]}},
        payload={"mass": 0.05},
        sensors={"noise_scale": {"uniform": [0.5, 2.0]}},
    )
    for seed in range(3):
        doc = base_doc()
        for name in ORDER:
            make(name, vary[name]).apply(np.random.default_rng([seed, ORDER.index(name)]), doc, CTX)
        plan, world = load_both(doc)
        assert len(world.disturbances) == 1 and len(world.payloads) == 1 and ee_step(plan).force >= 0.5
