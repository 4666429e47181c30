"""Mission metrics and failures from a merged time-series log (:mod:`uam_fc.flight_log`).

Forces and clearances are judged at the physics rate: each row carries the extremes of the
physics steps since the row before (:mod:`uam_sitl.extremes`): ``F_peak`` (``force_peak_n``)
and the interval's mean ``F_mean`` (``force_sum_n / physics_steps``) below; a log without
those columns (an older plant, a synthetic test) falls back to the row's own ``F``.

Everything is computed from the plant's truth (``p_ned``, ``ee_ned``, ``contact_force_n``,
the true torques), against what the controller was told to do (its references, the
mission's steps) - never against its own estimates, except where an estimate is what is
scored (the torque estimate). ``t`` is the plant's time. The formulas are also in the
README ("Metrics"); thresholds are the module constants below.

Sample sets
-----------
* *mission samples*: ``step_index >= 0``; every definition below is over mission samples
  only. The onboard process logs -1 before the mission starts (phase ``waiting``) and
  during a failsafe descent (``descend``, ``landed``): those rows are not scored, and a run
  with a failsafe descent has not completed (its sequencer did not finish).
* *flying*: ``airborne`` and not a takeoff or land step.
* *EE samples*: the end effector has a world-fixed (NED) reference (``ee_tracking``) that
  is finite. Body-fixed tool targets (``arm_move target_frd``, the arm riding along in
  takeoff/goto/land/hold) are not EE samples: their error is the arm's servo error
  relative to the vehicle, not a task error.
* *in contact*: true normal force ``contact_force_n`` > :data:`CONTACT_FORCE_MIN_N`.
* *pressing*: the sequencer is in a pressing phase (``contact``, ``press``, ``dwell``,
  ``path``, ``release``; :data:`uam_fc.flight_log.PRESSING_PHASES`).
* *touchdown* of an ``ee_path`` step: its first sample with ``F_peak`` above the contact
  threshold (the approach included); a step that never touches has its touchdown at its
  first pressing sample (and a ``contact_not_found`` failure).
* *contact window*: pressing samples of an ``ee_path`` step from its touchdown on.

Metrics
-------
* ``pos_rms_error_m``, ``pos_max_error_m``: ``|p - p_ref|`` (vehicle CoM against the
  vehicle reference of that tick) over the flying samples.
* ``ee_rms_error_m``, ``ee_max_error_m``: the 3-D error ``e = tool - tool_ref`` over every EE
  sample. Only on samples that are pressing *and* in contact is the normal component
  removed, ``e - (e . n) n`` with ``n`` the plane normal: there the force controller, not
  the position reference, sets the depth. ``ee_normal_offset_max_m``: the largest
  ``|e . n|`` so removed (null without such samples). Transfer, approach and retract are
  scored in 3-D.
* ``hold_max_deviation_m``: max ``|p - p_ref|`` over the airborne samples at which the
  vehicle reference has been stationary for at least :data:`HOLD_MIN_S` (every sample of
  the stretch within :data:`HOLD_STILL_M` of its first), whatever the arm does meanwhile.
* ``settle_max_deviation_m``: the same over the first :data:`HOLD_MIN_S` of every such
  stretch that lasts at least :data:`HOLD_MIN_S`: the settling after a hold starts or a goto
  arrives (outside takeoff and land steps).
* ``disturbance_max_deviation_m``: max ``|p - p_ref|`` from the first scheduled disturbance
  start (``world.disturbances``) on; null without disturbances.
* ``contact_force_rms_error_n``: RMS of (``F_mean`` - commanded force) over the
  contact window (the touchdown's ``contact`` phase, at a commanded 0 N, included).
* ``contact_impact_peak_n``: the largest ``F_peak`` from a touchdown to the end of
  that step's force ramp (the approach after touchdown, ``contact`` and ``press``).
* ``contact_force_max_n``: the largest ``F_peak`` over the whole mission.
* ``contact_loss_fraction``: the share of contact-window samples outside ``release`` that
  are not in contact. Contact metrics are null without a contact window.
* ``torque_estimate_rmse_nm``: RMS of ``|tau_est - tau_true|`` over airborne samples, where
  ``tau_true`` is the plant's true non-rotor torque on the vehicle (``tau_nonrotor_true_frd``:
  arm reaction, environment, payload; FRD, about the body CoM) and ``tau_est`` the
  controller's whole estimate of it (``tau_est_total_frd``: Kalman filter plus RNEA
  feedforward). Every configuration is scored on this truth: a controller without an
  estimate scores its zero.
* ``torque_step_error_0p5s_nm``: that error :data:`TORQUE_STEP_DELAY_S` after the first
  disturbance starts (null without disturbances).
* ``contact_impact_ratio``: per ``ee_path`` step with a touchdown and a ``force`` > 0, its
  impact peak (as ``contact_impact_peak_n``, over that step's impact window) divided by its
  ``force``; the largest over the steps. Null without such a step.

Contact guard and yaw authority (the controller's columns ``guard_reason``,
``guard_max_force_n``, ``yaw_headroom``, ``yaw_limited``, ``yaw_given_up``; a log without
a column - an older controller, another test - has no guard or no yaw data: the metrics
from it are null and no ``contact_aborted`` is recorded):

* ``contact_guard_trips``: the number of trips, each a row where ``guard_reason`` turns
  non-zero (from 0, or on the first row). 0 when the column is there and never trips.
* ``contact_force_over_guard_n``: max over mission samples with a finite
  ``guard_max_force_n`` (the guard's force limit, set in ``ee_path`` steps) of (``F_peak``
  - ``guard_max_force_n``): above 0 the true force went past the guard's limit,
  below 0 it is the margin kept. Null without such samples.
* ``yaw_headroom_min``: min of ``yaw_headroom`` (``1 - |yaw torque asked| / yaw torque
  available``; <= 0: saturated) over airborne mission samples (finite values).
* ``yaw_limited_fraction``: the share of airborne mission samples on which the mixer gave
  up part of the yaw torque (``yaw_limited``).
* ``yaw_given_up``: true if the attitude loop let the heading go (``yaw_given_up``) on any
  mission sample.
* ``friction_estimate``: the Coulomb friction the controller measured while the tool slid
  (``friction_mu``), its last finite value on a mission sample; ``friction_force_scale_min``:
  the least share of the mission's force it pressed with to keep the friction's yaw moment
  within bounds (``friction_force_scale``). Null without the columns (or a sliding sample).
Sensing (the controller's columns ``nav_p_ned`` and ``contact_force_meas_n``; null when a
log does not have them):

* ``nav_pos_rms_error_m``, ``nav_pos_max_error_m``: ``|p_nav - p|``, the navigation filter's
  position of *now* (at the tick, whatever the odometry's latency) against the truth, over
  the airborne mission samples.
* ``contact_force_meas_rms_error_n``: RMS of (the controller's normal force - the true normal
  force) over the contact window: what the controller's force reading (wrist sensor, its
  compensation, tare and filter) got wrong.

Truth checks:

* ``tool_target_error_max_m``: the largest distance of the true tool from its commanded
  target wherever the arm has one: the EE error above on world-fixed references; for a
  body-fixed target (the controller's ``arm_ref_frd``), ``|R^T (tool - p) - target|`` with the
  true attitude.
* ``ground_clearance_min_m`` (over the rows a ground strike is judged on),
  ``surface_clearance_min_m``, ``forearm_clearance_min_m``: the least clearances of the
  rows (:mod:`uam_sitl.extremes`); null without the columns, the ground or planes.
* ``log_max_gap_s``, ``log_repeat_fraction``, ``log_period_coverage``:
  :func:`uam_sitl.log_coverage.log_coverage`.

* ``phases``: for each phase name present, ``samples`` and, over that phase's samples of the
  sets above, ``ee_rms_error_m``, ``ee_max_error_m``, ``pos_max_error_m``,
  ``contact_force_rms_error_n``, ``contact_force_max_n``, ``settle_max_deviation_m``,
  ``hold_max_deviation_m``.
* ``samples``, ``samples_expected``: rows in the log; simulated time times the log rate.

Failures
--------
``failures``: the first occurrence of each kind, ``{kind, t_s, detail}``, by time
(``contact_aborted``: every occurrence); defined in :mod:`uam_sitl.failures`:

* ``diverged``: the true CoM more than :data:`DIVERGED_M` from the vehicle reference.
* ``tracking_error``: flying, ``|p - p_ref|`` above the mission's
  ``tracking_error_limit.position`` (default :data:`TRACKING_POSITION_M`), or on an EE
  sample outside pressing the EE error above ``tracking_error_limit.ee`` (default
  :data:`TRACKING_EE_M`).
* ``force_limit``: ``F_peak`` above the contact limit: in an ``ee_path`` step
  ``max(FORCE_LIMIT_FACTOR F, F + FORCE_LIMIT_MARGIN_N)`` with ``F`` the step's ``force``,
  elsewhere :data:`FORCE_LIMIT_FREE_N`; at the peak's physics step.
* ``ee_error_limit``: the EE error (normal removed as above) over :data:`EE_ERROR_LIMIT_M`
  on a pressing sample.
* ``arm_unreachable``: the true tool more than :data:`ARM_UNREACHABLE_M` from its commanded
  target (``tool_target_error_max_m``'s error) for longer than :data:`ARM_UNREACHABLE_S`
  without a break.
* ``ground_strike``: after take-off (from the start for ``mission.start: air``), outside
  takeoff and land steps, any geom of the vehicle or the arm at or below the ground on a
  physics step (``ground_clearance_m <= 0``; without the column: the CoM or the tool point
  of the row; no check without a ground).
* ``surface_strike``: a rotor, the frame or links 1-2 at or inside a contact surface on a
  physics step (``surface_clearance_m <= 0``).
* ``contact_not_found``: an ``ee_path`` step whose tool never touched on the truth (no
  ``F_peak`` above the threshold), unless the guard aborted it; the sequencer's own record
  of an approach that found nothing (passed in, with the depth searched) stands for its step.
* ``timeout``: passed in from the sequencer (a settle or wait that timed out).
* ``non_finite``: a non-finite value in a truth column (state, tool, contact force, environment
  wrench; not the non-rotor wrench, a read-out of the last step that is NaN before the first)
  or a non-finite state or force on any physics step (``non_finite_step``).
* ``nav_lost``: airborne, the navigation filter's odometry older than its dead-reckoning
  horizon (``nav.dead_reckoning_s``; the controller's ``nav_lost`` column, age in
  ``odometry_age_s``). The in-process run ends there.
* ``log_incomplete``: the log is empty; the largest gap between distinct plant times exceeds
  :data:`LOG_GAP_PERIODS` log periods; more than :data:`LOG_REPEAT_FRACTION` of the rows
  repeat the plant time of the row before; or fewer than ``1 - LOG_MISSING_FRACTION`` of the
  log periods (from the first row to the end) hold a row. The merge's report of what it
  dropped is named in the detail.
* ``contact_aborted``: one per contact guard trip (``contact_guard_trips``), at the trip's
  row, with ``reason`` the trip reason's name (``uam_fc.control.contact_guard.REASONS``
  indexed by ``guard_reason``; ``code <n>`` for a code it does not name), e.g. ``guard tripped
  (force) at t = 31.20 s in steps[5] (ee_path, phase path)``. ``force_limit`` is the
  metric's own limit, independent of the guard's.

``completed`` (set by :func:`uam_sitl.outputs.write_outputs`) is true only when the
sequencer finished and ``failures`` is empty.
"""

from __future__ import annotations

import math

import numpy as np

from uam_fc.mission import MissionPlan

from . import metric_definitions as _definitions
from .log_coverage import LOG_GAP_PERIODS, LOG_MISSING_FRACTION, LOG_REPEAT_FRACTION, log_coverage, log_incomplete

# The definitions, re-exported: callers (uam_sitl.failures, tests, figures) read them as ``metrics.<name>``.
from .metric_definitions import (  # noqa: F401
    _TRUTH_COLUMNS,
    ARM_UNREACHABLE_M,
    ARM_UNREACHABLE_S,
    CONTACT_FORCE_MIN_N,
    DIVERGED_M,
    EE_ERROR_LIMIT_M,
    FALLBACK_REASONS,
    FORCE_LIMIT_FACTOR,
    FORCE_LIMIT_FREE_N,
    FORCE_LIMIT_MARGIN_N,
    GUARD_MAX_FORCE,
    GUARD_REASON,
    HOLD_MIN_S,
    HOLD_STILL_M,
    TORQUE_ESTIMATE,
    TORQUE_STEP_DELAY_S,
    TORQUE_TRUTH,
    TRACKING_EE_M,
    TRACKING_POSITION_M,
    YAW_GIVEN_UP,
    YAW_HEADROOM,
    YAW_LIMITED,
    guard_reasons,
)
from .metric_samples import _Samples
from .world import World

# compute_metrics, and (re-exported) the definitions it judges by and the log's coverage bounds
__all__ = ["compute_metrics", "LOG_MISSING_FRACTION", "LOG_GAP_PERIODS", "LOG_REPEAT_FRACTION", *_definitions.__all__]

_PHASE_KEYS = (
    "samples",
    "ee_rms_error_m",
    "ee_max_error_m",
    "pos_max_error_m",
    "contact_force_rms_error_n",
    "contact_force_max_n",
    "settle_max_deviation_m",
    "hold_max_deviation_m",
)
_METRIC_KEYS = (
    "samples",
    "samples_expected",
    "pos_rms_error_m",
    "pos_max_error_m",
    "ee_rms_error_m",
    "ee_max_error_m",
    "ee_normal_offset_max_m",
    "hold_max_deviation_m",
    "disturbance_max_deviation_m",
    "contact_force_rms_error_n",
    "contact_impact_peak_n",
    "contact_force_max_n",
    "contact_loss_fraction",
    "torque_estimate_rmse_nm",
    "torque_step_error_0p5s_nm",
    "contact_impact_ratio",
    "contact_guard_trips",
    "contact_force_over_guard_n",
    "yaw_headroom_min",
    "yaw_limited_fraction",
    "yaw_given_up",
    "friction_estimate",
    "friction_force_scale_min",
    "nav_pos_rms_error_m",
    "nav_pos_max_error_m",
    "contact_force_meas_rms_error_n",
    "settle_max_deviation_m",
    "tool_target_error_max_m",
    "ground_clearance_min_m",
    "surface_clearance_min_m",
    "forearm_clearance_min_m",
    "log_max_gap_s",
    "log_repeat_fraction",
    "log_period_coverage",
)


def _clean(v):
    """JSON-ready: non-finite floats become None, nested dicts and lists too."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_clean(x) for x in v]
    return v


def compute_metrics(
    log: dict[str, np.ndarray],
    mission: MissionPlan,
    world: World,
    *,
    sim_time_s: float,
    log_hz: float,
    sequencer_failures=(),
    merge_report: dict | None = None,
) -> dict:
    """Metrics and failures (module docstring) of the merged log ``log`` of ``mission``
    flown in ``world`` for ``sim_time_s`` of simulated time, logged at ``log_hz`` rows per
    second. ``sequencer_failures``: what the mission sequencer recorded as failed (dicts with
    ``kind``, ``t_s``, ``step``, ``detail``: ``contact_not_found``, ``timeout``);
    ``merge_report``: what :func:`uam_fc.flight_log.merge_logs` dropped (its rows count as
    missing). Returns a JSON-ready dict (non-finite values as None)."""
    n = int(np.asarray(log["t"]).size) if "t" in log else 0
    expected = float(sim_time_s) * float(log_hz)
    failures: list[dict] = [dict(f) for f in sequencer_failures]
    coverage, gap_at = log_coverage(np.asarray(log["t"], dtype=float) if n else np.zeros(0), sim_time_s, log_hz)
    bad = log_incomplete(coverage, gap_at, n, expected, log_hz, merge_report)
    if bad is not None:
        failures.append(bad)
    if n == 0:
        out = {k: None for k in _METRIC_KEYS}
        out.update(samples=0, samples_expected=expected, phases={}, failures=failures)
        return out
    m = _Samples(log, mission)
    out = {"samples": n, "samples_expected": expected}
    out.update(coverage)
    out.update(m.position())
    out.update(m.end_effector())
    out.update(m.holds(world))
    out.update(m.contact())
    out.update(m.torque(world))
    out.update(m.guard())
    out.update(m.yaw())
    out.update(m.sensing())
    out.update(m.truth_checks(world))
    out["phases"] = m.phases()
    from .failures import run_failures

    failures = _dedupe(failures + run_failures(m, world))
    failures.sort(key=lambda f: f["t_s"])
    out["failures"] = failures
    return _clean(out)


def _dedupe(failures: list[dict]) -> list[dict]:
    """One ``contact_not_found`` per step: the sequencer's (it knows the depth searched) over
    the truth's for the same step."""
    seen, out = set(), []
    for f in sorted(failures, key=lambda f: f.get("source") == "truth"):
        if f["kind"] == "contact_not_found":
            key = f.get("step")
            if key in seen:
                continue
            seen.add(key)
        out.append({k: v for k, v in f.items() if k != "source"})
    return out
