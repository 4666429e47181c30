"""uam_sitl.metrics for the contact guard and the yaw authority (issue 13), on synthetic logs:
``contact_aborted`` once per trip, ``contact_guard_trips``, ``contact_force_over_guard_n``,
``contact_impact_ratio``, ``yaw_headroom_min``, ``yaw_limited_fraction``, ``yaw_given_up``;
a log without the controller's columns (an older controller) has no guard and no yaw data.

The logs are those of test_metrics_truth (100 Hz rows built column by column), so every
expected value is written down from the definition.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_metrics_truth import DT, PLAN, WORLD, _contact_step, _log, _metrics, _pressing_log
from tolerances import ulps

from uam_sitl import metrics as M

NEW = ("contact_guard_trips", "contact_force_over_guard_n", "yaw_headroom_min", "yaw_limited_fraction", "yaw_given_up")


def _aborts(m) -> list:
    return [f for f in m["failures"] if f["kind"] == "contact_aborted"]


def test_a_log_without_the_columns_has_no_guard_and_no_yaw_data():
    m = _metrics(_log(300))
    assert {k: m[k] for k in NEW} == dict.fromkeys(NEW)
    assert m["failures"] == []
    empty = M.compute_metrics({}, PLAN, WORLD, sim_time_s=1.0, log_hz=100.0)
    assert all(empty[k] is None for k in NEW + ("contact_impact_ratio",))


def test_the_fallback_reasons_are_the_guards_codes():
    assert M.FALLBACK_REASONS == ("", "force", "ee_error", "saturation", "tilt", "force_lost", "contact_lost")
    names = M.guard_reasons()
    assert names[0] == "" and len(names) >= 2  # the controller's own tuple when it has one


# ----------------------------------------------------------------------------------
# Trips
# ----------------------------------------------------------------------------------
def _guard_log(n=300):
    """Hold (rows 0-99), ee_path step 2 (100-199, phase path), ee_path step 3 (200-299)."""
    log = _log(n, guard_reason=np.zeros(n, dtype=int))
    _contact_step(log, slice(100, 200), 2, ["path"] * 100)
    _contact_step(log, slice(200, 300), 3, ["path"] * 100)
    return log


def test_no_trip_is_zero_trips_and_no_failure():
    m = _metrics(_guard_log())
    assert m["contact_guard_trips"] == 0 and _aborts(m) == []


def test_each_trip_is_one_contact_aborted_with_its_reason_time_and_step():
    log = _guard_log()
    g = log["guard_reason"]
    g[120:200] = 1  # force, latched to the end of step 2
    g[200:230] = 0
    g[230:260] = 5  # force_lost
    g[260:300] = 2  # the code changes without going through 0: the same trip
    m = _metrics(log)
    assert m["contact_guard_trips"] == 2
    aborts = _aborts(m)
    assert [(a["t_s"], a["reason"]) for a in aborts] == [
        (pytest.approx(1.2, abs=ulps(16, 4.0)), "force"),
        (pytest.approx(2.3, abs=ulps(16, 4.0)), "force_lost"),
    ]
    assert aborts[0]["detail"] == "guard tripped (force) at t = 1.20 s in steps[2] (ee_path, phase path)"
    assert aborts[1]["detail"] == "guard tripped (force_lost) at t = 2.30 s in steps[3] (ee_path, phase path)"
    assert [f["t_s"] for f in m["failures"]] == sorted(f["t_s"] for f in m["failures"])


def test_a_trip_on_the_first_row_counts_and_an_unknown_code_is_named_by_number():
    log = _guard_log()
    log["guard_reason"][0:10] = 9
    m = _metrics(log)
    assert m["contact_guard_trips"] == 1
    (a,) = _aborts(m)
    assert a["t_s"] == 0.0 and a["reason"] == "code 9" and "in steps[1] (hold, phase hold)" in a["detail"]


def test_a_float_reason_column_with_gaps_reads_nan_as_no_trip():
    log = _guard_log()
    g = np.zeros(300)
    g[50:60] = np.nan  # a merged row without a controller sample
    g[150:160] = 3.0
    log["guard_reason"] = g
    m = _metrics(log)
    assert m["contact_guard_trips"] == 1 and _aborts(m)[0]["reason"] == "saturation"


# ----------------------------------------------------------------------------------
# The true force against the guard's limit
# ----------------------------------------------------------------------------------
def test_force_over_guard_is_the_worst_excess_or_the_margin_kept():
    log = _guard_log()
    limit = np.full(300, np.nan)
    limit[100:200] = 4.0
    limit[200:300] = 7.0
    log["guard_max_force_n"] = limit
    f = log["contact_force_n"]
    f[:] = 0.0
    f[50] = 1.9  # the hold step has no guard limit (NaN): not scored here
    f[150] = 3.2  # 0.8 N under the 4 N limit
    f[250] = 6.5  # 0.5 N under 7 N: the worst margin
    m = _metrics(log)
    assert m["contact_force_over_guard_n"] == pytest.approx(-0.5, abs=ulps(16, 7.0))
    f[160] = 4.6  # 0.6 N beyond the guard's limit
    assert _metrics(log)["contact_force_over_guard_n"] == pytest.approx(0.6, abs=ulps(16, 4.6))
    log["step_index"][160] = -1  # not a mission sample: not scored
    assert _metrics(log)["contact_force_over_guard_n"] == pytest.approx(-0.5, abs=ulps(16, 7.0))
    log["guard_max_force_n"] = np.full(300, np.nan)  # never in a guarded step
    assert _metrics(log)["contact_force_over_guard_n"] is None


# ----------------------------------------------------------------------------------
# Impact against the commanded force
# ----------------------------------------------------------------------------------
def test_impact_ratio_is_the_largest_over_the_ee_path_steps():
    log, f, _ = _pressing_log()  # step 2 (2 N): impact peak 3.5 N
    m = _metrics(log)
    assert m["contact_impact_ratio"] == pytest.approx(3.5 / 2.0, rel=ulps(4))
    # the same pattern again as step 3 (5 N), hitting at 9 N: 1.8 > 1.75
    n = 160
    two = {k: np.concatenate((v, v)) for k, v in log.items()}
    two["t"] = np.arange(n) * DT
    two["step_index"][80:] = 3
    two["contact_force_n"][80 + 10] = 9.0
    m = _metrics(two)
    assert m["contact_impact_peak_n"] == 9.0
    assert m["contact_impact_ratio"] == pytest.approx(9.0 / 5.0, rel=ulps(4))
    # step 3 hitting at only 5.5 N (1.1): step 2's 1.75 is the largest
    two["contact_force_n"][80 + 10] = 5.5
    assert _metrics(two)["contact_impact_ratio"] == pytest.approx(1.75, rel=ulps(4))


def test_impact_ratio_is_null_without_a_contact_window():
    assert _metrics(_log(50))["contact_impact_ratio"] is None


# ----------------------------------------------------------------------------------
# Yaw authority
# ----------------------------------------------------------------------------------
def _yaw_log(n=200):
    """Airborne mission rows but the first 20 (on the ground) and the last 20 (step -1)."""
    log = _log(
        n, yaw_headroom=np.full(n, 0.6), yaw_limited=np.zeros(n, dtype=bool), yaw_given_up=np.zeros(n, dtype=bool)
    )
    log["airborne"][:20] = False
    log["step_index"][180:] = -1
    return log


def test_yaw_headroom_min_over_airborne_mission_samples():
    log = _yaw_log()
    h = log["yaw_headroom"]
    h[5] = -3.0  # on the ground: not scored
    h[190] = -2.0  # outside the mission: not scored
    h[60] = np.nan  # no value: skipped
    h[100] = 0.25
    assert _metrics(log)["yaw_headroom_min"] == 0.25
    h[101] = -0.1  # saturated
    assert _metrics(log)["yaw_headroom_min"] == -0.1
    log["yaw_headroom"] = np.full(200, np.nan)
    assert _metrics(log)["yaw_headroom_min"] is None


def test_yaw_limited_fraction_of_airborne_mission_samples():
    log = _yaw_log()
    lim = log["yaw_limited"]
    lim[:20] = True  # on the ground
    lim[180:] = True  # outside the mission
    assert _metrics(log)["yaw_limited_fraction"] == 0.0
    lim[40:80] = True  # 40 of the 160 airborne mission samples
    assert _metrics(log)["yaw_limited_fraction"] == pytest.approx(0.25, rel=ulps(4))


def test_yaw_given_up_on_any_mission_sample():
    log = _yaw_log()
    m = _metrics(log)
    assert m["yaw_given_up"] is False
    log["yaw_given_up"][190] = True  # after the mission (step -1): not counted
    assert _metrics(log)["yaw_given_up"] is False
    log["yaw_given_up"][10] = True  # a mission sample, even on the ground
    assert _metrics(log)["yaw_given_up"] is True
