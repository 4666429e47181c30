"""uam_fc.contact_plan and uam_fc.mission_check.check_contact_yaw: the heading for a contact
task, the contact's yaw demand, the hover yaw authority, the load-time check; the ee_path keys
yaw / on_abort / friction; the sequencer turning to the task heading (issue 13).

Checked: the heading puts the tool's horizontal offset against the surface's horizontal
normal (slopes facing north, east, south-west, a wall facing west, an arm pointing sideways)
and keeps the yaw on a table; the demand of a line along a wall's strike is |r| mu F, of a
line down a slope ~0, of a tool under the CoM 0; the authority from the mixer matches the
closed form; the check warns, refuses naming file and step, and can be told to fly; mission 2's
references are bit-identical to those before the heading rule (a digest recorded at main
5603b6b); the transfer turns the vehicle round the tool continuously."""

from __future__ import annotations

import dataclasses
import hashlib
import math

import numpy as np
import pytest
import yaml
from test_trajectory import Run, assert_continuous, assert_derivatives_consistent, rz
from tolerances import ulps

from uam_fc.config import ConfigError
from uam_fc.contact_plan import (
    LEVEL_TILT,
    contact_yaw_demand,
    task_heading,
    worst_heading,
    yaw_authority_nm,
    yaw_fit,
)
from uam_fc.mission import DEFAULTS, EePathStep, load_mission, mission_from_dict
from uam_fc.mission_check import MissionCheckError, check_contact_yaw
from uam_fc.trajectory import YAW_ACCEL, MissionSequencer, StartState, minjerk_duration

from helpers import REPO

MISSIONS = REPO / "config" / "missions"
POSTURE = (0.15, 0.0, 0.25)  # mission 2's: tool 0.15 m ahead of the CoM, 0.25 m below
# Headings come from one atan2 difference and one remainder: a few ulps of pi
YAW_ATOL = ulps(8, math.pi)


def wrap(a):
    return math.remainder(a, 2.0 * math.pi)


def tilted(azimuth, tilt):
    """Unit normal of a surface tilted ``tilt`` rad whose horizontal normal points at
    ``azimuth`` (rad from north towards east)."""
    return np.array([math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth), -math.cos(tilt)])


def ee_step(normal, segments, force=2.0, posture=POSTURE, **extra):
    d = {
        "type": "ee_path",
        "plane": {"point": [0.0, 0.0, -1.0], "normal": [float(c) for c in normal]},
        "speed": 0.1,
        "force": force,
        "segments": segments,
    }
    if posture is not None:
        d["posture_frd"] = list(posture)
    d.update(extra)
    return d


def plan_file(steps, source="contact.yaml", start="air"):
    return mission_from_dict({"mission": {"name": "t", "start": start, "steps": steps}}, source)


# ---------------------------------------------------------------------------------------
# Heading rule
# ---------------------------------------------------------------------------------------
def test_a_table_keeps_the_yaw_it_has():
    for yaw in (0.0, 0.7, -3.0):
        assert task_heading((0.0, 0.0, -1.0), POSTURE, yaw) == yaw  # returned as given
        # a 2 deg tilt still counts as level; the unnormalized normal does not matter
        assert task_heading(3.0 * tilted(1.0, math.radians(2.0)), POSTURE, yaw) == yaw
    assert math.radians(2.0) < LEVEL_TILT < math.radians(4.0)
    assert task_heading(tilted(0.0, math.radians(4.0)), POSTURE, 0.7) != 0.7


@pytest.mark.parametrize(
    "name, normal, expected",
    [
        # the tool must reach towards the surface, against its horizontal normal
        ("slope facing north", tilted(0.0, math.radians(20.0)), math.pi),  # tool south of the CoM
        ("slope facing east", tilted(0.5 * math.pi, math.radians(10.0)), -0.5 * math.pi),
        ("slope facing south-west", tilted(-0.75 * math.pi, math.radians(45.0)), 0.25 * math.pi),
        ("wall facing west", (0.0, -1.0, 0.0), 0.5 * math.pi),  # vehicle west of it, facing east
    ],
)
def test_heading_points_the_arm_at_the_surface(name, normal, expected):
    h = task_heading(normal, POSTURE, 0.3)
    assert abs(wrap(h - expected)) <= YAW_ATOL, (name, h)
    assert -math.pi <= h <= math.pi
    r = rz(h, POSTURE)
    n = np.asarray(normal, float)
    # lever anti-parallel to the horizontal normal: no yaw moment of the normal force
    assert abs(r[0] * n[1] - r[1] * n[0]) <= ulps(16, 0.15) and r[0] * n[0] + r[1] * n[1] < 0.0


def test_heading_follows_the_arm_direction_in_the_body():
    wall_west = (0.0, -1.0, 0.0)
    # arm to the right (FRD +y): facing north puts it east, at the wall
    assert abs(task_heading(wall_west, (0.0, 0.15, 0.25), 1.0)) <= YAW_ATOL
    # arm 30 deg to the left of forward: heading 90 + 30 deg
    arm = (0.15 * math.cos(-math.pi / 6), 0.15 * math.sin(-math.pi / 6), 0.2)
    assert abs(wrap(task_heading(wall_west, arm, 0.0) - (0.5 * math.pi + math.pi / 6))) <= YAW_ATOL
    # a tool straight under the CoM has no lever: the yaw stays
    assert task_heading(wall_west, (0.0, 0.0, 0.3), 1.25) == 1.25


def test_normal_moment_vanishes_at_the_task_heading_for_any_surface_and_posture():
    rng = np.random.default_rng(13)
    for _ in range(50):
        n = tilted(rng.uniform(-math.pi, math.pi), rng.uniform(math.radians(5.0), 0.5 * math.pi))
        lever, alpha = rng.uniform(0.05, 0.2), rng.uniform(-math.pi, math.pi)
        posture = (lever * math.cos(alpha), lever * math.sin(alpha), 0.25)
        step = plan_file([ee_step(n, [{"line": {"by": [0.1, 0.0]}}], posture=posture)]).mission.steps[0]
        h = task_heading(step.plane.normal_ned, posture, 0.0)
        d = contact_yaw_demand(step, h, posture, 0.0)
        assert abs(d.normal_nm) <= ulps(32, step.force * 0.3)
        # any other heading does worse
        # any other heading does worse: F |r_h| |n_h| sin(0.3) >= 2 x 0.05 x sin(5 deg) x 0.29
        assert abs(contact_yaw_demand(step, h + 0.3, posture, 0.0).normal_nm) > 2e-3


# ---------------------------------------------------------------------------------------
# Yaw demand
# ---------------------------------------------------------------------------------------
def test_line_along_a_wall_strike_needs_lever_times_friction_force():
    # wall facing west: (u, v) = (north, up); a line north along its strike, pressed 2 N
    step = plan_file([ee_step((0.0, -1.0, 0.0), [{"line": {"by": [0.2, 0.0]}}], friction=0.5)]).mission.steps[0]
    h = task_heading(step.plane.normal_ned, POSTURE, 0.0)
    d = contact_yaw_demand(step, h, POSTURE, step.friction)
    assert d.peak_nm == pytest.approx(0.15 * 0.5 * 2.0, rel=ulps(16))
    assert abs(d.normal_nm) <= ulps(16, 0.3) and d.moving and d.segment == 0
    # friction against the northward motion pulls the tool (east of the CoM) south: +yaw
    assert d.friction_nm == pytest.approx(0.15, rel=ulps(16))
    assert (d.lever_m, d.force_n, d.friction, d.heading) == (0.15, 2.0, 0.5, h)
    # a vertical line on the same wall (along the arm's plane) has no horizontal friction
    up = plan_file([ee_step((0.0, -1.0, 0.0), [{"line": {"by": [0.0, 0.1]}}], friction=0.5)]).mission.steps[0]
    assert contact_yaw_demand(up, h, POSTURE, 0.5).peak_nm <= ulps(16, 0.3)


def test_line_down_a_slope_has_no_friction_moment():
    n = tilted(0.0, math.radians(20.0))  # facing north: it falls towards north
    step = plan_file([ee_step(n, [{"line": {"by": [0.15, 0.0]}}])]).mission.steps[0]  # u: down the slope
    h = task_heading(n, POSTURE, 0.0)
    d = contact_yaw_demand(step, h, POSTURE, 0.6)
    assert d.peak_nm <= ulps(32, 0.6 * 2.0 * 0.15)
    # across the slope, the friction moment is mu F |r| (its tangent is horizontal)
    across = plan_file([ee_step(n, [{"line": {"by": [0.0, 0.15]}}])]).mission.steps[0]
    assert contact_yaw_demand(across, h, POSTURE, 0.6).peak_nm == pytest.approx(0.6 * 2.0 * 0.15, rel=ulps(16))


def test_table_with_the_tool_under_the_com_needs_nothing_and_a_circle_peaks_at_mu_f_r():
    circle = [{"arc": {"center_by": [0.05, 0.0], "angle": 2.0 * math.pi}}]
    step = plan_file([ee_step((0.0, 0.0, -1.0), circle, force=5.0, posture=(0.0, 0.0, 0.3))]).mission.steps[0]
    d = contact_yaw_demand(step, 0.4, (0.0, 0.0, 0.3), 0.6)
    assert d.peak_nm == 0.0 and d.lever_m == 0.0  # zero lever: every product is an exact 0
    d = contact_yaw_demand(step, 0.4, POSTURE, 0.6)
    # the tangent turns through every direction; sampled every 0.25 deg: cos(0.125 deg) below
    assert 0.6 * 5.0 * 0.15 * math.cos(math.radians(0.125)) <= d.peak_nm <= 0.6 * 5.0 * 0.15 * (1 + ulps(16))
    assert d.normal_nm == 0.0 and d.moving


def test_at_rest_the_normal_force_counts_and_worst_heading_is_the_largest():
    # a wall pressed at a sideways heading: the normal moment F |r| even where nothing moves
    step = plan_file([ee_step((0.0, -1.0, 0.0), [{"line": {"by": [0.0, 0.1]}}], force=1.0)]).mission.steps[0]
    d = contact_yaw_demand(step, 0.0, POSTURE, 0.0)  # facing north, arm north, wall pushes west
    assert d.peak_nm == pytest.approx(0.15, rel=ulps(16)) and not d.moving
    table = plan_file([ee_step((0.0, 0.0, -1.0), [{"line": {"by": [0.1, 0.1]}}])]).mission.steps[0]
    w = worst_heading(table, POSTURE, 0.5)
    worst = contact_yaw_demand(table, w, POSTURE, 0.5).peak_nm
    assert worst == pytest.approx(0.5 * 2.0 * 0.15, rel=ulps(16))
    for h in np.linspace(-math.pi, math.pi, 37):
        assert contact_yaw_demand(table, h, POSTURE, 0.5).peak_nm <= worst * (1 + ulps(16))
    with pytest.raises(ValueError, match="friction"):
        contact_yaw_demand(table, 0.0, POSTURE, -0.1)


# ---------------------------------------------------------------------------------------
# Yaw authority
# ---------------------------------------------------------------------------------------
def test_yaw_authority_from_the_mixer_matches_the_closed_form(vehicle):
    tau = yaw_authority_nm(vehicle)
    m = vehicle.motor
    f_hover = vehicle.total_mass * vehicle.gravity / 4.0
    closed = 4.0 * m.torque_coefficient * min(f_hover - m.min_thrust, m.max_thrust - f_hover)
    assert tau == pytest.approx(closed, rel=ulps(64))  # a 4x4 pseudo-inverse and a few sums
    assert tau == pytest.approx(0.29, abs=0.005)
    # heavier: the lower band edge is further away, the upper one closer; the smaller one counts
    heavy = dataclasses.replace(vehicle, mass=3.5)
    f_h = heavy.total_mass * heavy.gravity / 4.0
    assert f_h > m.max_thrust / 2.0
    assert yaw_authority_nm(heavy) == pytest.approx(4.0 * m.torque_coefficient * (m.max_thrust - f_h), rel=ulps(64))


# ---------------------------------------------------------------------------------------
# The load-time check
# ---------------------------------------------------------------------------------------
def wall_mission(force, friction=0.5, **extra):
    return plan_file(
        [
            {"type": "goto", "position": [0.0, 0.0, -1.2], "yaw": 0.0},
            {"type": "arm_move", "target_frd": list(POSTURE), "duration": 1.0},
            {"type": "hold", "duration": 1.0},
            ee_step(
                (0.0, -1.0, 0.0), [{"line": {"by": [0.2, 0.0]}}], force=force, posture=None, friction=friction, **extra
            ),
        ]
    )


def test_check_passes_mission2_and_warns_then_refuses_with_the_step_named(vehicle):
    assert check_contact_yaw(load_mission(MISSIONS / "mission2.yaml"), vehicle) == []
    authority = yaw_authority_nm(vehicle)
    # demand = 0.15 m x 0.5 x F: 3 N -> 0.225 (below 0.8 x 0.290), 3.6 N -> 0.270, 5 N -> 0.375
    assert check_contact_yaw(wall_mission(3.0), vehicle) == []
    (w,) = check_contact_yaw(wall_mission(3.6), vehicle)
    assert w.startswith("contact.yaml: mission.steps[3] (ee_path): the contact needs 0.270 N m"), w
    for part in (
        f"{authority:.3f} N m",
        "friction 0.5",
        "force 3.6 N",
        "lever 0.150 m",
        "heading 90 deg",
        "slower path does not help",
    ):
        assert part in w, (part, w)
    with pytest.raises(MissionCheckError) as exc:
        check_contact_yaw(wall_mission(5.0), vehicle)
    msg = str(exc.value)
    assert isinstance(exc.value, ConfigError)
    assert msg.startswith("contact.yaml: mission.steps[3] (ee_path): the contact needs 0.375 N m") and "refused" in msg
    (w,) = check_contact_yaw(wall_mission(5.0), vehicle, refuse=False)
    assert "0.375 N m" in w and "exceeds" in w
    # a lower assumed friction passes the same path
    assert check_contact_yaw(wall_mission(5.0, friction=0.2), vehicle) == []
    with pytest.raises(ValueError, match="margin"):
        check_contact_yaw(wall_mission(1.0), vehicle, margin=1.5)


def test_refusal_says_what_force_or_friction_would_fit(vehicle):
    # the wall line at 5 N, friction 0.5: 0.375 N m against A; every moment is proportional to
    # F and, at the task heading (no normal moment), to mu: F <= 5 A / 0.375, mu <= 0.5 A / 0.375
    authority = yaw_authority_nm(vehicle)
    with pytest.raises(MissionCheckError) as exc:
        check_contact_yaw(wall_mission(5.0), vehicle)
    msg = str(exc.value)
    f_max, mu_max = 5.0 * authority / 0.375, 0.5 * authority / 0.375
    expect = (
        f"0.375 N m needed against {authority:.3f} N m available: at most {f_max:.2f} N at friction 0.5, "
        f"or friction <= {mu_max:.2f} at 5 N"
    )
    assert expect in msg, msg
    # what it names fits: the path at that force, or at that friction, passes the check
    assert not any("exceeds" in w for w in check_contact_yaw(wall_mission(round(f_max - 0.005, 2)), vehicle))
    assert not any("exceeds" in w for w in check_contact_yaw(wall_mission(5.0, friction=mu_max - 0.005), vehicle))


def test_fit_says_no_friction_fits_where_the_normal_force_alone_is_too_much(vehicle):
    # a wall pressed at a heading 90 deg off the task heading: the normal force's moment is F |r|
    step = ee_step((0.0, -1.0, 0.0), [{"line": {"by": [0.2, 0.0]}}], force=3.0, posture=None, friction=0.3)
    step = plan_file([step]).mission.steps[0]
    d = contact_yaw_demand(step, 0.0, POSTURE, 0.3)
    assert abs(d.normal_nm) == pytest.approx(3.0 * 0.15, rel=1e-9)
    force_max, mu_max = yaw_fit(step, d, 0.29)
    assert mu_max is None and force_max == pytest.approx(3.0 * 0.29 / d.peak_nm, rel=1e-12)


def test_check_follows_the_heading_and_posture_through_the_steps(vehicle):
    # A table, a line straight ahead (along the lever): with the goto's yaw 0 no friction moment
    # at all; with the yaw unknown (no goto yaw, no start_yaw) the worst heading is checked.
    table_line = ee_step((0.0, 0.0, -1.0), [{"line": {"by": [0.2, 0.0]}}], force=5.0, posture=None, friction=0.6)
    known = plan_file(
        [
            {"type": "goto", "position": [0.0, 0.0, -1.2], "yaw": 0.0},
            {"type": "arm_move", "target_frd": list(POSTURE)},
            table_line,
        ]
    )
    assert check_contact_yaw(known, vehicle) == []
    unknown = plan_file([{"type": "arm_move", "target_frd": list(POSTURE)}, table_line])
    with pytest.raises(MissionCheckError, match=r"mission.steps\[1\] \(ee_path\).*0.450 N m.*worst heading"):
        check_contact_yaw(unknown, vehicle)
    assert check_contact_yaw(unknown, vehicle, start_yaw=0.0) == []
    # the step's own yaw overrides: facing east the lever is across the motion
    across = plan_file([{"type": "arm_move", "target_frd": list(POSTURE)}, table_line | {"yaw": 0.5 * math.pi}])
    with pytest.raises(MissionCheckError, match="heading 90 deg"):
        check_contact_yaw(across, vehicle, start_yaw=0.0)
    # a posture that depends on the vehicle position is not known at load: said, not guessed
    ned = plan_file([{"type": "arm_move", "target_ned": [0.2, 0.0, -1.0]}, table_line])
    (w,) = check_contact_yaw(ned, vehicle, start_yaw=0.0)
    assert "steps[1] (ee_path): yaw authority not checked" in w and "posture_frd" in w
    assert check_contact_yaw(ned, vehicle, start_yaw=0.0, start_tool_frd=POSTURE) == [w]  # target_ned resets it
    assert check_contact_yaw(plan_file([table_line]), vehicle, start_yaw=0.0, start_tool_frd=POSTURE) == []


# ---------------------------------------------------------------------------------------
# Mission keys
# ---------------------------------------------------------------------------------------
def test_new_ee_path_keys_defaults_values_and_old_constructors():
    step = load_mission(MISSIONS / "mission2.yaml").mission.steps[5]
    assert (step.yaw, step.on_abort, step.friction) == (None, "continue", 0.3)
    assert DEFAULTS["ee_path.on_abort"] == "continue" and DEFAULTS["ee_path.friction"] == 0.3
    s = plan_file(
        [ee_step((0.0, 0.0, -1.0), [{"line": {"by": [0.1, 0.0]}}], yaw=1.5, on_abort="land", friction=0.0)]
    ).mission.steps[0]
    assert (s.yaw, s.on_abort, s.friction) == (1.5, "land", 0.0)
    assert plan_file([ee_step((0.0, 0.0, -1.0), [{"line": {"by": [0.1, 0.0]}}], yaw=None)]).mission.steps[0].yaw is None
    # the fields of before the issue, by keyword: the new ones take their defaults
    old = {
        f.name: getattr(step, f.name)
        for f in dataclasses.fields(EePathStep)
        if f.name not in ("yaw", "on_abort", "friction", "release_tolerance", "release_timeout")
    }
    assert EePathStep(**old).friction == 0.3


@pytest.mark.parametrize(
    "key, value, fragment",
    [
        ("yaw", "north", "must be a number"),
        ("yaw", float("nan"), "must be finite"),
        ("on_abort", "retry", "must be one of continue, hold, land"),
        ("friction", -0.1, "must be >= 0.0"),
        ("friction", True, "must be a number"),
    ],
)
def test_new_ee_path_keys_are_validated_with_the_key_path(tmp_path, key, value, fragment):
    doc = {
        "mission": {
            "name": "t",
            "start": "air",
            "steps": [
                {"type": "hold", "duration": 1.0},
                ee_step((0.0, 0.0, -1.0), [{"line": {"by": [0.1, 0.0]}}], **{key: value}),
            ],
        }
    }
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.raises(ConfigError) as exc:
        load_mission(path)
    msg = str(exc.value)
    assert msg.startswith(f"{path}: mission.steps[1] (ee_path).{key}: ") and fragment in msg, msg


# ---------------------------------------------------------------------------------------
# The sequencer
# ---------------------------------------------------------------------------------------
# Digest of mission 2's references sampled every 5 ms by mission2_digest() (without a
# touchdown model: one approach speed, the reference stopped at once where contact is seen): a
# table keeps the yaw, so the heading rule must leave every reference the same float (exact
# equality: the same arithmetic on the same inputs).
MISSION2_DIGEST = ("d53114eff3d6d84b7cc15b98c1bf78d03d7d491738893d7c91946441fc6208e3", 8704)


def mission2_digest(dt=0.005):
    mf = load_mission(MISSIONS / "mission2.yaml")
    plane = mf.mission.steps[5].plane
    seq = MissionSequencer(mf.mission, StartState(np.zeros(3), 0.0, np.array([0.0, 0.0, 0.41])))
    h = hashlib.sha256()
    prev, k = None, 0
    while True:
        in_contact = prev is not None and prev.ee is not None and plane.coords(prev.ee.p_ned)[2] <= 0.0
        ref = seq.reference(k * dt, in_contact=in_contact)
        tool = ref.ee if ref.ee is not None else ref.arm_frd
        tv = (tool.p_ned, tool.v_ned, tool.a_ned) if ref.ee is not None else (tool.p_frd, tool.v_frd, tool.a_frd)
        vals = [ref.t_s, ref.vehicle.yaw, ref.yaw_rate, -1.0 if ref.contact is None else ref.contact.force_n]
        for a in (ref.vehicle.p_ned, ref.vehicle.v_ned, ref.vehicle.a_ned) + tv:
            vals.extend(float(x) for x in a)
        h.update((f"{ref.step_index}{ref.phase}" + ",".join(float(x).hex() for x in vals)).encode())
        prev, k = ref, k + 1
        if ref.done:
            return h.hexdigest(), k


def test_mission2_references_are_bit_identical_to_before_the_heading_rule():
    assert mission2_digest() == MISSION2_DIGEST


def test_a_wall_facing_west_turns_the_vehicle_round_the_tool_in_the_transfer():
    wall = (0.0, -1.0, 0.0)  # at NED east 0.3 (plane point below), tool reaches east
    plan = plan_file(
        [
            ee_step(wall, [{"line": {"by": [0.1, 0.0]}}], posture=POSTURE, start=[0.0, 0.0])
            | {"plane": {"point": [0.0, 0.3, -1.0], "normal": list(wall)}},
        ]
    ).mission
    step = plan.steps[0]
    start = StartState(np.array([0.0, 0.0, -1.0]), 0.0, np.array(POSTURE))
    run = Run(plan, start=start, contact_plane=step.plane, dt=2e-3)
    assert run.refs[-1].done and not run.seq.status().warnings
    assert_continuous(run, v_max=0.5, a_max=1.0, force_rate_max=2.0 * 1.875)
    assert_derivatives_consistent(run, accel_jumps=0)
    kt = run.window(step=0, phase="transfer")
    # the turn takes at least the goto yaw rate's time; the yaw ends at the task heading
    assert run.t[kt[-1] + 1] - run.t[kt[0]] >= minjerk_duration(0.5 * math.pi, DEFAULTS["goto.yaw_rate"], YAW_ACCEL)
    assert np.max(np.abs(run.yaw_rate[kt])) <= DEFAULTS["goto.yaw_rate"] * (1 + 1e-9)
    after = run.window(step=0)[run.phase[run.window(step=0)] != "transfer"]
    assert np.all(run.yaw[after] == 0.5 * math.pi)
    np.testing.assert_allclose(run.vp[after], run.tool[after] - rz(0.5 * math.pi, POSTURE), atol=ulps(16, 2.0))
    # the posture in the body holds all through the turn: the vehicle swings round the tool
    body = np.array([rz(-y, t - v) for y, t, v in zip(run.yaw[kt], run.tool[kt], run.vp[kt])])
    np.testing.assert_allclose(body, np.tile(POSTURE, (len(kt), 1)), atol=ulps(64, 2.0))
    # a given yaw wins over the task heading
    given = dataclasses.replace(step, yaw=0.25)
    seq = MissionSequencer(dataclasses.replace(plan, steps=(given,)), start)
    assert seq.reference(1000.0, in_contact=True).vehicle.yaw == 0.25
