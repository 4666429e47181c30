"""The truth at the physics rate: a force spike between two log rows, clearances of every geom,
log coverage by time, the settling after arrival, and no contact step skipped in silence.

The spike flights run on both engines and both transports (in process, and over MAVLink +
Zenoh in lockstep), each bounded in time; the rest is synthetic logs and the plant alone.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from uam_fc.config import ConfigError
from uam_fc.flight_log import merge_logs
from uam_fc.mission import mission_from_dict

pytest.importorskip("mujoco")

from test_metrics_truth import DOC, PLAN, WORLD, _kinds, _log, _metrics  # noqa: E402

from uam_sitl.extremes import EXTREME_COLUMNS, GEOMS  # noqa: E402
from uam_sitl.metrics import compute_metrics  # noqa: E402
from uam_sitl.plant import Plant  # noqa: E402
from uam_sitl.runner import RunOptions, run_mission  # noqa: E402
from uam_sitl.world import ContactPlane, Ground, World  # noqa: E402

from helpers import REPO, write_hover_mission  # noqa: E402

# A vehicle hovering at 1 m; a compliant plane 0.3 m under the hanging tool rises 0.4 m into
# it for three physics steps (0.1055 .. 0.1085 s: the steps from 0.106, 0.107 and 0.108 s) and
# drops back: no 100 Hz row (in process at 0.004 + k 0.01 s, over the links at k 0.01 s)
# falls inside the spike.
SPIKE_PLANE = {
    "point": [0.0, 0.0, -0.3],
    "normal": [0.0, 0.0, -1.0],
    "stiffness": 100.0,
    "damping": 0.0,
    "friction": 0.0,
    "changes": [{"t_s": 0.1055, "offset": 0.4}, {"t_s": 0.1085, "offset": 0.0}],
}
SPIKE_STEPS = (0.106, 0.107, 0.108)


#: Over real MAVLink/TCP and Zenoh between uam-sitl's processes: a wall-clock test.
MAVLINK = pytest.param("mavlink", marks=pytest.mark.wallclock)


@pytest.fixture(scope="module")
def spike_mission(tmp_path_factory):
    return write_hover_mission(tmp_path_factory.mktemp("spike") / "spike.yaml", 0.25, contact_planes=[SPIKE_PLANE])


def _fly(mission, out, transport: str, engine: str, *extra: str) -> tuple[dict, dict]:
    if transport == "inproc":
        log_hz = float(extra[1]) if extra else None
        res = run_mission(
            mission, RunOptions(out_dir=out, engine=engine, progress=False, write_figures=False, log_hz=log_hz)
        )
        return res.metrics, res.log
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "uam_sitl.cli",
            str(mission),
            "--transport",
            "mavlink",
            "--engine",
            engine,
            "--out",
            str(out),
            "--no-figures",
            "--quiet",
            "--no-gcs",
            *extra,
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
    )
    assert res.returncode in (0, 1), res.stdout + res.stderr  # 1: the run failed (it does, by the spike)
    return json.loads((out / "metrics.json").read_text()), dict(np.load(out / "log.npz"))


@pytest.mark.parametrize("transport", ["inproc", MAVLINK])
@pytest.mark.parametrize("engine", ["mujoco", "rk4"])
def test_a_three_step_spike_between_two_rows_is_seen(spike_mission, tmp_path, transport, engine):
    m, log = _fly(spike_mission, tmp_path, transport, engine)
    t, f = log["t"], log["contact_force_n"]
    # no row is inside the spike: every row's own force is zero
    assert not np.any((t >= SPIKE_STEPS[0] - 1e-9) & (t <= SPIKE_STEPS[-1] + 1e-9))
    assert np.all(f == 0.0)
    # the row after it carries the spike's peak, at the time of its step
    k = int(np.searchsorted(t, SPIKE_STEPS[-1]))
    assert log["force_peak_n"][k] > 5.0 and np.count_nonzero(log["force_peak_n"] > 0.0) == 1
    assert log["force_peak_t"][k] == pytest.approx(SPIKE_STEPS[-1], abs=1e-9)
    # the mean over the row's interval counts three of its steps
    assert log["force_sum_n"][k] / log["physics_steps"][k] == pytest.approx(log["force_sum_n"][k] / 10.0, rel=1e-9)
    assert log["physics_steps"][k] == 10
    # and the metrics judge it: a force over the free-flight limit, at the spike's step
    assert m["contact_force_max_n"] == pytest.approx(log["force_peak_n"][k])
    fl = [x for x in m["failures"] if x["kind"] == "force_limit"]
    assert len(fl) == 1 and fl[0]["t_s"] == pytest.approx(SPIKE_STEPS[-1], abs=1e-9)


@pytest.mark.parametrize("transport", ["inproc", MAVLINK])
def test_log_rate_every_physics_step(spike_mission, tmp_path, transport):
    m, log = _fly(spike_mission, tmp_path, transport, "mujoco", "--log-rate", "1000")
    t, f = log["t"], log["contact_force_n"]
    assert np.allclose(np.diff(t), 1e-3) and m["samples_expected"] == pytest.approx(m["sim_time_s"] * 1000.0)
    # rows carry the force of the step that led to them: the steps from 0.106 .. 0.108 s
    assert np.allclose(t[f > 0.0], np.array(SPIKE_STEPS) + 1e-3)
    assert np.all(log["physics_steps"][1:] == 1)
    assert not any(x["kind"] == "log_incomplete" for x in m["failures"])
    if transport == "mavlink":  # the plant's rows before the controller's first one join nothing
        assert m["log_merge"]["dropped_fc_rows"] == 0 and m["log_merge"]["unjoined_plant_rows"] <= 20


# ----------------------------------------------------------------------------------
# Clearances
# ----------------------------------------------------------------------------------
def _mujoco_lowest(plant: Plant, n, c0) -> float:
    """Independent: the smallest ``n . p + c0`` over MuJoCo's own geoms and rotor sites at
    the plant's state, from their world poses and sizes (box corners, capsule end caps,
    sphere and site radii)."""
    import mujoco

    m, d = plant.mujoco_model_data
    mujoco.mj_kinematics(m, d)
    n = np.asarray(n, dtype=float)
    best = math.inf
    for g in range(m.ngeom):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
        if not name or name.startswith(("plane", "payload", "tool_geom")):
            continue
        p, R, size = d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3), m.geom_size[g]
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            corners = [p + R @ (np.array(s) * size) for s in np.array(np.meshgrid(*[[-1, 1]] * 3)).T.reshape(-1, 3)]
            best = min(best, min(float(n @ c + c0) for c in corners))
        elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            for s in (-1.0, 1.0):
                best = min(best, float(n @ (p + s * size[1] * R[:, 2]) + c0) - size[0])
        else:
            best = min(best, float(n @ p + c0) - size[0])
    for s in range(m.nsite):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, s)
        if name and name.startswith("rotor"):
            best = min(best, float(n @ d.site_xpos[s] + c0) - m.site_size[s][0])
    return best


@pytest.mark.parametrize("engine", ["mujoco", "rk4"])
def test_ground_clearance_of_every_geom_against_mujocos_own(vehicle, engine):
    rng = np.random.default_rng(5)
    world = World(ground=Ground(z_ned=0.0))
    ref = Plant(vehicle, world, engine="mujoco")
    for trial in range(16):
        roll, pitch, yaw = rng.uniform(-0.8, 0.8, 3)
        x0 = np.zeros(19)
        cr, sr, cp, sp, cy, sy = (
            math.cos(roll / 2),
            math.sin(roll / 2),
            math.cos(pitch / 2),
            math.sin(pitch / 2),
            math.cos(yaw / 2),
            math.sin(yaw / 2),
        )
        x0[6:10] = (
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        )
        x0[13:16] = rng.uniform(-1.5, 1.5, 3)
        # the height that puts the lowest geom at a drawn clearance: within the exact band
        # (-3 .. 4.5 cm) for 12 poses, far above it (0.1 .. 0.5 m) for 4
        ref.reset(x0)
        at_zero = _mujoco_lowest(ref, (0.0, 0.0, -1.0), 0.0)
        target = rng.uniform(-0.03, 0.045) if trial < 12 else rng.uniform(0.1, 0.5)
        x0[2] = at_zero - target
        ref.reset(x0)
        want = _mujoco_lowest(ref, (0.0, 0.0, -1.0), 0.0)
        assert want == pytest.approx(target, abs=1e-9)
        plant = Plant(vehicle, world, engine=engine)
        plant.reset(x0)
        plant.take_extremes()
        plant.step()  # observes the step's start state, x0
        ext = plant.take_extremes()
        if trial < 12:  # exact below 5 cm, and the geom named
            assert ext["ground_clearance_m"] == pytest.approx(want, abs=1e-9), trial
            assert 0 <= ext["ground_clearance_geom"] < len(GEOMS)
        else:  # above it a lower bound
            assert 0.05 - 1e-9 <= ext["ground_clearance_m"] <= want + 1e-9, trial


def test_a_rotor_in_a_wall_is_a_surface_strike(vehicle):
    # a wall 0.15 m ahead of the CoM facing the vehicle (normal -x): the front rotor hubs
    # (x = 0.159 m, radius 2 cm) are inside it, the frame (0.12 m) is not
    wall = ContactPlane(point_ned=(0.15, 0.0, -1.0), normal_ned=(-1.0, 0.0, 0.0))
    plant = Plant(vehicle, World(ground=None, initial_p_ned=(0.0, 0.0, -1.0), contact_planes=(wall,)))
    plant.step()
    ext = plant.take_extremes()
    assert ext["surface_clearance_m"] == pytest.approx(0.15 - 0.159 - 0.02, abs=1e-12)
    assert GEOMS[ext["surface_clearance_geom"]] in ("rotor1", "rotor3")
    log = _log(50, surface_clearance_m=np.full(50, 0.2), surface_clearance_geom=np.full(50, -1))
    log["surface_clearance_m"][30] = -0.004
    log["surface_clearance_geom"][30] = GEOMS.index("rotor3")
    world = World(ground=Ground(z_ned=0.0), contact_planes=(wall,))
    m = _metrics(log, world)
    assert _kinds(m) == {"surface_strike": pytest.approx(0.3)}
    assert "rotor3 4.0 mm into a contact surface" in m["failures"][0]["detail"]
    assert m["surface_clearance_min_m"] == pytest.approx(-0.004)


def test_ground_strike_by_any_geom_from_the_clearance():
    log = _log(100, ground_clearance_m=np.full(100, 0.5), ground_clearance_geom=np.full(100, -1))
    log["step_index"][:10], log["step_kind"][:10] = 0, 1  # a takeoff first: strikes count after it
    log["ground_clearance_m"][:5] = -0.02  # on the ground before it: no strike
    assert _metrics(log)["failures"] == []
    log["ground_clearance_m"][40] = -0.001
    log["ground_clearance_geom"][40] = GEOMS.index("link2")
    m = _metrics(log)
    assert _kinds(m) == {"ground_strike": pytest.approx(0.4)}
    assert m["failures"][0]["detail"].startswith("link2 1.0 mm into the ground")


def test_a_non_finite_physics_step_between_rows_fails_the_run():
    log = _log(100, non_finite_step=np.zeros(100, dtype=bool))
    log["non_finite_step"][70] = True
    m = _metrics(log)
    assert _kinds(m) == {"non_finite": pytest.approx(0.7)} and "physics step" in m["failures"][0]["detail"]


# ----------------------------------------------------------------------------------
# Merging and coverage
# ----------------------------------------------------------------------------------
def test_merge_folds_the_extremes_of_plant_rows_no_controller_row_joined():
    n = 20
    plant = {
        "t": np.arange(n) * 0.01,
        "force_peak_n": np.zeros(n),
        "force_peak_t": np.full(n, np.nan),
        "force_sum_n": np.zeros(n),
        "physics_steps": np.full(n, 10),
        "ground_clearance_m": np.full(n, 1.0),
        "ground_clearance_geom": np.full(n, -1),
        "non_finite_step": np.zeros(n, dtype=bool),
    }
    plant["force_peak_n"][7], plant["force_peak_t"][7], plant["force_sum_n"][7] = 9.0, 0.065, 20.0
    plant["ground_clearance_m"][8], plant["ground_clearance_geom"][8] = -0.01, 3
    plant["non_finite_step"][9] = True
    # the controller missed rows 6-9 (a real-time stall) and logged row 5 twice
    keep = [0, 1, 2, 3, 4, 5, 5, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
    fc = {"t": np.array(keep) * 0.01 + 0.0001, "t_plant": np.array(keep) * 0.01, "x": np.arange(len(keep))}
    fc["t_plant"][-1] = 0.5  # far from any plant row: dropped
    report: dict = {}
    out = merge_logs(fc, plant, extremes=EXTREME_COLUMNS, report=report)
    k = int(np.nonzero(out["t"] == 0.10)[0][0])  # the first joined row after the gap
    assert out["force_peak_n"][k] == 9.0 and out["force_peak_t"][k] == 0.065
    assert out["ground_clearance_m"][k] == -0.01 and out["ground_clearance_geom"][k] == 3
    assert out["non_finite_step"][k] and out["physics_steps"][k] == 50 and out["force_sum_n"][k] == 20.0
    # the repeated row carries its interval once
    assert out["physics_steps"][5] == 10 and out["physics_steps"][6] == 0
    assert report == {
        "fc_rows": 17,
        "plant_rows": 20,
        "dropped_fc_rows": 1,
        "unjoined_plant_rows": 5,
        "repeated_plant_rows": 1,
    }


def test_a_spike_in_a_removed_stretch_is_an_incomplete_log():
    # 43 rows removed around a 50 N spike: a row count alone (98.6 % present) let it pass
    log = _log(3000)
    log["contact_force_n"][1500] = 50.0
    keep = np.ones(3000, dtype=bool)
    keep[1480:1523] = False
    m = compute_metrics(
        {k: v[keep] for k, v in log.items()},
        PLAN,
        WORLD,
        sim_time_s=30.0,
        log_hz=100.0,
        merge_report={"dropped_fc_rows": 43},
    )
    assert _kinds(m) == {"log_incomplete": pytest.approx(14.79)}
    assert "a gap of 0.440 s" in m["failures"][0]["detail"] and "the merge dropped 43" in m["failures"][0]["detail"]


def test_rows_repeating_one_plant_time_beyond_the_share_are_incomplete():
    log = _log(300)
    log["t"][100:120] = log["t"][100]  # 20 rows joined to one stalled plant time (6.7 %)
    m = compute_metrics(log, PLAN, WORLD, sim_time_s=3.0, log_hz=100.0)
    assert "repeat one plant time" in m["failures"][0]["detail"]
    assert m["log_repeat_fraction"] == pytest.approx(19 / 299)


# ----------------------------------------------------------------------------------
# Settling, contact not found, tracking limits
# ----------------------------------------------------------------------------------
def test_settle_is_the_first_second_of_a_stationary_stretch():
    log = _log(400)
    log["p_ref_ned"][:100, 0] = np.linspace(-1.0, 0.0, 100)  # a goto, arriving at 1.0 s
    log["p_ned"][:, 0] = log["p_ref_ned"][:, 0]
    log["p_ned"][130, 0] += 0.005  # 5 mm while settling (0.3 s after arrival)
    log["p_ned"][250, 0] += 0.002  # 2 mm in the hold
    m = _metrics(log)
    assert m["settle_max_deviation_m"] == pytest.approx(0.005, abs=1e-12)
    assert m["hold_max_deviation_m"] == pytest.approx(0.002, abs=1e-12)
    assert m["phases"]["hold"]["settle_max_deviation_m"] == pytest.approx(0.005, abs=1e-12)


def test_a_contact_step_that_never_touches_is_a_failure():
    log = _log(200)
    log["step_index"][50:150] = 2
    log["phase"][50:150] = ["approach"] * 40 + ["retract"] * 40 + ["settle"] * 20
    m = _metrics(log)
    assert _kinds(m) == {"contact_not_found": pytest.approx(0.5)}
    assert m["contact_force_rms_error_n"] is None
    seq = [
        {"kind": "contact_not_found", "t_s": 0.9, "step": 2, "detail": "steps[2] (ee_path): no contact within 0.05 m"}
    ]
    m = compute_metrics(log, PLAN, WORLD, sim_time_s=2.0, log_hz=100.0, sequencer_failures=seq)
    assert m["failures"] == seq  # the sequencer's word for the same step, once


def test_tracking_error_limit_from_the_mission_file():
    doc = json.loads(json.dumps(DOC))
    doc["mission"]["tracking_error_limit"] = {"position": 0.3, "ee": 0.01}
    plan = mission_from_dict(doc, "m.yaml").mission
    assert (plan.tracking_error_limit.position_m, plan.tracking_error_limit.ee_m) == (0.3, 0.01)
    log = _log(300)
    log["p_ned"][100:, 0] = 0.2
    assert _kinds(_metrics(log)) == {"tracking_error": pytest.approx(1.0)}
    assert _metrics(log, plan=plan)["failures"] == []
    doc["mission"]["tracking_error_limit"] = {"position": -1}
    with pytest.raises(ConfigError, match=r"m\.yaml: mission\.tracking_error_limit\.position"):
        mission_from_dict(doc, "m.yaml")


TABLE_LOW = """
mission:
  name: table_low
  vehicle: {vehicle}
  start: air
  steps:
    - {{type: arm_move, target_frd: [0.15, 0.0, 0.25], duration: 1.0}}
    - {{type: ee_path, plane: {{point: [0.9, 0.0, -1.0], normal: [0.0, 0.0, -1.0]}}, start: [0.0, 0.0],
        posture_frd: [0.15, 0.0, 0.25], force: 2.0, speed: 0.05, segments: [{{line: {{by: [0.02, 0.0]}}}}]}}
world:
  initial: {{p_ned: [0.75, 0.0, -1.3]}}
  contact_planes:
    - {{point: [0.9, 0.0, -0.9], normal: [0.0, 0.0, -1.0], stiffness: 3000.0, damping: 20.0, friction: 0.3}}
"""


def test_a_table_lower_than_commanded_fails_the_run(tmp_path):
    path = tmp_path / "low.yaml"
    path.write_text(TABLE_LOW.format(vehicle=REPO / "config" / "vehicle.yaml"))
    res = run_mission(path, RunOptions(out_dir=tmp_path / "out", progress=False, write_figures=False, write_log=False))
    m = res.metrics
    kinds = [f["kind"] for f in m["failures"]]
    assert not m["completed"] and "contact_not_found" in kinds, m["failures"]
    f = next(x for x in m["failures"] if x["kind"] == "contact_not_found")
    assert f["step"] == 1 and "steps[1] (ee_path)" in f["detail"]
    assert m["sequencer_failures"] and m["sequencer_failures"][0]["kind"] == "contact_not_found"
