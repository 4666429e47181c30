"""uam_sitl.metrics for sensing (issue 15), on synthetic logs: the navigation filter's position
error against the truth over the airborne samples, and the controller's force reading against
the true normal force over the contact window; a log without the columns has neither.

The logs are those of test_metrics_truth (100 Hz rows built column by column), so every
expected value is written down from the definition.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_metrics_truth import _log, _metrics, _pressing_log
from tolerances import ulps

NEW = ("nav_pos_rms_error_m", "nav_pos_max_error_m", "contact_force_meas_rms_error_n")


def test_a_log_without_the_columns_has_no_sensing_data():
    m = _metrics(_log(50))
    assert {k: m[k] for k in NEW} == dict.fromkeys(NEW)


def test_nav_error_is_the_distance_to_the_truth_over_airborne_samples():
    n = 40
    log = _log(n)
    nav = np.array(log["p_ned"], dtype=float)
    nav[:10, 0] += 0.003  # 3 mm north on 10 rows
    nav[10:20, 1] -= 0.004  # 4 mm west on 10 rows
    nav[30:, 2] += 0.5  # 0.5 m off, but on the ground: not scored
    log["airborne"][30:] = False
    log["nav_p_ned"] = nav
    m = _metrics(log)
    expected = math.sqrt((10 * 0.003**2 + 10 * 0.004**2) / 30)
    assert m["nav_pos_rms_error_m"] == pytest.approx(expected, rel=ulps(64))
    assert m["nav_pos_max_error_m"] == pytest.approx(0.004, abs=ulps(8, 3.0))  # differences of ~3 m coordinates


def test_force_reading_error_is_over_the_contact_window_only():
    log, f, _ = _pressing_log()
    meas = f.copy()
    meas[20:30] += 0.2  # the reading 0.2 N high on 10 window rows
    meas[:10] = 5.0  # the approach (touchdown at row 7 included) is not pressing: not scored
    meas[70:] = 5.0  # nor is the retract
    log["contact_force_meas_n"] = meas
    m = _metrics(log)
    # the window: the pressing rows after the touchdown, contact .. release (rows 10-69)
    assert m["contact_force_meas_rms_error_n"] == pytest.approx(math.sqrt(10 * 0.2**2 / 60), rel=ulps(64))
