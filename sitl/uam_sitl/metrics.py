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

from uam_fc.geometry import quat_rotate_inv
from uam_fc.mission import EePathStep, MissionPlan

from .log_coverage import LOG_GAP_PERIODS, LOG_MISSING_FRACTION, LOG_REPEAT_FRACTION, log_coverage, log_incomplete
from .world import World

__all__ = [
    "compute_metrics",
    "TORQUE_TRUTH",
    "TORQUE_ESTIMATE",
    "CONTACT_FORCE_MIN_N",
    "HOLD_STILL_M",
    "HOLD_MIN_S",
    "DIVERGED_M",
    "FORCE_LIMIT_FACTOR",
    "FORCE_LIMIT_MARGIN_N",
    "FORCE_LIMIT_FREE_N",
    "EE_ERROR_LIMIT_M",
    "ARM_UNREACHABLE_S",
    "LOG_MISSING_FRACTION",
    "LOG_GAP_PERIODS",
    "LOG_REPEAT_FRACTION",
    "ARM_UNREACHABLE_M",
    "TRACKING_POSITION_M",
    "TRACKING_EE_M",
    "TORQUE_STEP_DELAY_S",
    "FALLBACK_REASONS",
    "guard_reasons",
]

CONTACT_FORCE_MIN_N = 0.1  # N: true normal force above which the tool is in contact
HOLD_STILL_M = 1e-6  # m: a vehicle reference that moves less than this is stationary
HOLD_MIN_S = 1.0  # s: stationary at least this long before a sample counts as a hold
DIVERGED_M = 0.5  # m: CoM this far from its reference is a failure
FORCE_LIMIT_FACTOR = 2.0  # contact limit: max(FACTOR * F, F + MARGIN) in an ee_path step
FORCE_LIMIT_MARGIN_N = 2.0  # N
FORCE_LIMIT_FREE_N = 2.0  # N: contact limit outside ee_path steps
EE_ERROR_LIMIT_M = 0.05  # m: EE error while pressing
ARM_UNREACHABLE_S = 0.5  # s: ... for longer than this without a break is arm_unreachable
ARM_UNREACHABLE_M = 0.05  # m: the true tool this far from its commanded target ...
TRACKING_POSITION_M = 0.15  # m: default tracking_error limit of the vehicle position (flying)
TRACKING_EE_M = 0.03  # m: default tracking_error limit of the EE error outside pressing
TORQUE_STEP_DELAY_S = 0.5  # s: torque_step_error_0p5s_nm is read this long after the step

# Truth columns checked for non-finite values (those present; the plant may log more). Not the
# non-rotor wrench: it is a read-out of the last step, NaN by definition before the first one.
_TRUTH_COLUMNS = (
    "p_ned",
    "v_ned",
    "q_wxyz",
    "omega_frd",
    "q_arm",
    "ee_ned",
    "contact_force_n",
    "tau_true_frd",
    "f_true_ned",
)
_IMPACT_PHASES = ("approach", "contact", "press")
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
# The controller's guard and yaw columns (module docstring); any may be missing from a log.
GUARD_REASON, GUARD_MAX_FORCE = "guard_reason", "guard_max_force_n"
YAW_HEADROOM, YAW_LIMITED, YAW_GIVEN_UP = "yaw_headroom", "yaw_limited", "yaw_given_up"
# uam_fc.control.contact_guard.REASONS as of its introduction (index = guard_reason code),
# for a controller package that does not have it.
FALLBACK_REASONS = ("", "force", "ee_error", "saturation", "tilt", "force_lost", "contact_lost")


def guard_reasons() -> tuple:
    """The guard's reason names, index = ``guard_reason`` code (imported when first needed)."""
    try:
        from uam_fc.control.contact_guard import REASONS
    except ImportError:
        REASONS = FALLBACK_REASONS
    return tuple(REASONS)


def _rms(x: np.ndarray) -> float | None:
    return None if x.size == 0 else float(np.sqrt(np.mean(x * x)))


def _max(x: np.ndarray) -> float | None:
    return None if x.size == 0 else float(np.max(x))


def _min(x: np.ndarray) -> float | None:
    return None if x.size == 0 else float(np.min(x))


def _clean(v):
    """JSON-ready: non-finite floats become None, nested dicts and lists too."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_clean(x) for x in v]
    return v


# The log columns the torque metrics compare (module docstring): the plant's true non-rotor
# torque and the controller's whole estimate of it.
TORQUE_TRUTH, TORQUE_ESTIMATE = "tau_nonrotor_true_frd", "tau_est_total_frd"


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


def _column(log: dict, name: str, fallback: np.ndarray) -> np.ndarray:
    return np.asarray(log[name], dtype=float) if name in log else fallback


class _Samples:
    """The sample sets of one log (module docstring), computed once."""

    def __init__(self, log: dict, mission: MissionPlan):
        self.log, self.mission = log, mission
        t = self.t = np.asarray(log["t"], dtype=float)
        n = t.size
        steps = mission.steps
        self.step = np.asarray(log["step_index"], dtype=int)
        self.mission_rows = self.step >= 0
        self.phase = np.asarray(log["phase"]).astype(str)
        self.airborne = np.asarray(log["airborne"], dtype=bool) & self.mission_rows
        step_kind = np.asarray(log["step_kind"])
        self.step_kind = step_kind
        self.flying = self.airborne & (step_kind == 0)
        self.pos_err = np.linalg.norm(log["p_ned"] - log["p_ref_ned"], axis=1)
        self.force = np.asarray(log["contact_force_n"], dtype=float)
        # the physics-rate extremes of each row's interval (the row's own value without them)
        self.force_peak = _column(log, "force_peak_n", self.force)
        self.force_peak_t = _column(log, "force_peak_t", t)
        self.force_peak_t = np.where(np.isfinite(self.force_peak_t), self.force_peak_t, t)
        steps_n = _column(log, "physics_steps", np.zeros(n))
        fsum = _column(log, "force_sum_n", self.force)
        self.force_mean = np.where(steps_n > 0, fsum / np.maximum(steps_n, 1.0), self.force)
        self.force_cmd = np.asarray(log["contact_force_cmd_n"], dtype=float)
        self.touching = self.force > CONTACT_FORCE_MIN_N
        self.touched = self.force_peak > CONTACT_FORCE_MIN_N
        self.pressing = np.asarray(log["pressing"], dtype=bool) & self.mission_rows
        # EE error: 3-D, the normal part removed only where pressing and in contact.
        ee_ref = np.asarray(log["ee_ref_ned"], dtype=float)
        tracking = np.asarray(log["ee_tracking"], dtype=bool)
        self.ee_ok = tracking & np.all(np.isfinite(ee_ref), axis=1) & self.mission_rows
        e = log["ee_ned"] - ee_ref
        nrm = np.asarray(log["contact_normal_ned"], dtype=float)
        e_n = np.sum(e * nrm, axis=1)
        self.normal_removed = self.pressing & self.touching & self.ee_ok
        e = np.where(self.normal_removed[:, None], e - e_n[:, None] * nrm, e)
        self.ee_err = np.linalg.norm(e, axis=1)
        self.e_n = e_n
        self.tool_err, self.tool_cmd = self._tool_target_error()
        # Contact window and impact window, per ee_path step (touchdown of each).
        self.window = np.zeros(n, dtype=bool)
        self.impact = np.zeros(n, dtype=bool)
        self.impact_by_step: list[tuple[int, np.ndarray]] = []
        self.untouched_steps: list[tuple[int, int]] = []  # (step, first row) of ee_path steps that never touch
        for i, s in enumerate(steps):
            if not isinstance(s, EePathStep):
                continue
            rows = self.step == i
            if not rows.any():
                continue
            first = np.nonzero(rows & self.touched)[0]
            if first.size == 0:
                self.untouched_steps.append((i, int(np.nonzero(rows)[0][0])))
                first = np.nonzero(rows & self.pressing)[0]
            if first.size == 0:
                continue
            after = rows & (t >= t[first[0]])
            self.window |= after & self.pressing
            impact = after & np.isin(self.phase, _IMPACT_PHASES)
            self.impact |= impact
            self.impact_by_step.append((i, impact))
        self.has_window = bool(self.window.any())
        ref = np.asarray(log["p_ref_ned"], dtype=float)
        self.still_age = _stationary_age(t, ref)
        self.settle_rows, self.hold_rows = _settle_and_hold(self.still_age, self.airborne & (step_kind == 0))

    def _tool_target_error(self) -> tuple[np.ndarray, np.ndarray]:
        """``(error m, commanded)`` of the plant's true tool against the commanded tool target
        on every row: the world-fixed reference (the EE error above) or the body-fixed one
        (``arm_ref_frd``, against the true tool in the true body frame from the airframe point
        the controller steers)."""
        log = self.log
        err = np.where(self.ee_ok, self.ee_err, np.nan)
        if "arm_ref_frd" in log:
            a = np.asarray(log["arm_ref_frd"], dtype=float)
            ok = np.all(np.isfinite(a), axis=1) & self.mission_rows & ~self.ee_ok
            if ok.any():
                q = np.asarray(log["q_wxyz"], dtype=float)[ok]
                d = np.asarray(log["ee_ned"], dtype=float)[ok] - np.asarray(log["p_ned"], dtype=float)[ok]
                tool_frd = np.array([quat_rotate_inv(qk, dk) for qk, dk in zip(q, d)]).reshape(-1, 3)
                err[ok] = np.linalg.norm(tool_frd - a[ok], axis=1)
        cmd = np.isfinite(err)
        return np.where(cmd, err, 0.0), cmd

    # -- metrics -------------------------------------------------------------------------
    def position(self) -> dict:
        return {"pos_rms_error_m": _rms(self.pos_err[self.flying]), "pos_max_error_m": _max(self.pos_err[self.flying])}

    def end_effector(self) -> dict:
        ok = self.ee_ok
        return {
            "ee_rms_error_m": _rms(self.ee_err[ok]),
            "ee_max_error_m": _max(self.ee_err[ok]),
            "ee_normal_offset_max_m": _max(np.abs(self.e_n[self.normal_removed])),
        }

    def holds(self, world: World) -> dict:
        starts = [d.t_start for d in world.disturbances]
        dist = None
        if starts:
            dist = _max(self.pos_err[self.mission_rows & (self.t >= min(starts))])
        return {
            "hold_max_deviation_m": _max(self.pos_err[self.hold_rows]),
            "settle_max_deviation_m": _max(self.pos_err[self.settle_rows]),
            "disturbance_max_deviation_m": dist,
        }

    def contact(self) -> dict:
        w = self.window
        peak = self.force_peak
        if not self.has_window:
            return {
                "contact_force_rms_error_n": None,
                "contact_impact_peak_n": None,
                "contact_force_max_n": _max(peak[self.mission_rows]),
                "contact_loss_fraction": None,
                "contact_impact_ratio": None,
            }
        lossy = w & (self.phase != "release")
        ratios = [
            float(np.max(peak[rows])) / self.mission.steps[i].force
            for i, rows in self.impact_by_step
            if rows.any() and self.mission.steps[i].force > 0.0
        ]
        return {
            "contact_force_rms_error_n": _rms(self.force_mean[w] - self.force_cmd[w]),
            "contact_impact_peak_n": _max(peak[self.impact]),
            "contact_force_max_n": _max(peak[self.mission_rows]),
            "contact_loss_fraction": float(np.mean(~self.touching[lossy])) if lossy.any() else None,
            "contact_impact_ratio": max(ratios) if ratios else None,
        }

    def truth_checks(self, world: World) -> dict:
        """Clearances (over the rows the strikes are judged on) and the tool's worst error
        against its commanded target."""

        def least(column: str, present: bool, rows: np.ndarray) -> float | None:
            if not present or column not in self.log:
                return None
            return _min(np.asarray(self.log[column], dtype=float)[rows])

        planes = bool(world.contact_planes)
        return {
            "ground_clearance_min_m": least("ground_clearance_m", world.ground is not None, self.strike_rows()),
            "surface_clearance_min_m": least("surface_clearance_m", planes, self.mission_rows),
            "forearm_clearance_min_m": least("forearm_clearance_m", planes, self.mission_rows),
            "tool_target_error_max_m": _max(self.tool_err[self.tool_cmd]),
        }

    def strike_rows(self) -> np.ndarray:
        """Mission rows after take-off (from the start for ``mission.start: air``), outside
        takeoff and land steps: where touching the ground is a strike."""
        took_off = np.maximum.accumulate(self.step_kind == 1) | (self.mission.start == "air")
        return self.mission_rows & took_off & (self.step_kind == 0)

    def sensing(self) -> dict:
        log, air = self.log, self.airborne
        nav = None
        if "nav_p_ned" in log and air.any():
            nav = np.linalg.norm(np.asarray(log["nav_p_ned"], dtype=float)[air] - np.asarray(log["p_ned"])[air], axis=1)
        meas = None
        if "contact_force_meas_n" in log and self.has_window:
            meas = _rms(np.asarray(log["contact_force_meas_n"], dtype=float)[self.window] - self.force[self.window])
        return {
            "nav_pos_rms_error_m": None if nav is None else _rms(nav),
            "nav_pos_max_error_m": None if nav is None else _max(nav),
            "contact_force_meas_rms_error_n": meas,
        }

    def torque(self, world: World) -> dict:
        err = np.linalg.norm(
            np.asarray(self.log[TORQUE_ESTIMATE], dtype=float) - np.asarray(self.log[TORQUE_TRUTH], dtype=float), axis=1
        )
        starts = [d.t_start for d in world.disturbances]
        step = None
        if starts:
            k = int(np.searchsorted(self.t, min(starts) + TORQUE_STEP_DELAY_S))
            step = float(err[k]) if k < self.t.size else None
        return {"torque_estimate_rmse_nm": _rms(err[self.airborne]), "torque_step_error_0p5s_nm": step}

    def trips(self) -> np.ndarray | None:
        """Row indices of the guard's trips (``guard_reason`` 0 -> non-zero; a non-finite
        code counts as 0), or None without the column."""
        if GUARD_REASON not in self.log:
            return None
        code = np.asarray(self.log[GUARD_REASON], dtype=float)
        code = np.where(np.isfinite(code), code, 0.0)
        on = code != 0.0
        return np.nonzero(on & ~np.concatenate(([False], on[:-1])))[0]

    def guard(self) -> dict:
        trips = self.trips()
        over = None
        if GUARD_MAX_FORCE in self.log:
            limit = np.asarray(self.log[GUARD_MAX_FORCE], dtype=float)
            rows = self.mission_rows & np.isfinite(limit)
            over = _max(self.force_peak[rows] - limit[rows])
        return {"contact_guard_trips": None if trips is None else int(trips.size), "contact_force_over_guard_n": over}

    def yaw(self) -> dict:
        log, air = self.log, self.airborne
        headroom = limited = given_up = None
        if YAW_HEADROOM in log:
            h = np.asarray(log[YAW_HEADROOM], dtype=float)[air]
            h = h[np.isfinite(h)]
            headroom = float(np.min(h)) if h.size else None
        if YAW_LIMITED in log and air.any():
            limited = float(np.mean(np.asarray(log[YAW_LIMITED], dtype=bool)[air]))
        if YAW_GIVEN_UP in log:
            given_up = bool(np.any(np.asarray(log[YAW_GIVEN_UP], dtype=bool)[self.mission_rows]))
        return {"yaw_headroom_min": headroom, "yaw_limited_fraction": limited, "yaw_given_up": given_up}

    def phases(self) -> dict:
        out = {}
        names = self.phase[self.mission_rows]
        _, first = np.unique(names, return_index=True)
        for name in names[np.sort(first)]:
            p = self.mission_rows & (self.phase == name)
            w = self.window & p
            out[str(name)] = {
                "samples": int(p.sum()),
                "ee_rms_error_m": _rms(self.ee_err[self.ee_ok & p]),
                "ee_max_error_m": _max(self.ee_err[self.ee_ok & p]),
                "pos_max_error_m": _max(self.pos_err[self.flying & p]),
                "contact_force_rms_error_n": _rms(self.force_mean[w] - self.force_cmd[w]),
                "contact_force_max_n": _max(self.force_peak[p]),
                "settle_max_deviation_m": _max(self.pos_err[self.settle_rows & p]),
                "hold_max_deviation_m": _max(self.pos_err[self.hold_rows & p]),
            }
        return out

    def step_label(self, k: int) -> str:
        i = int(self.step[k])
        if 0 <= i < len(self.mission.steps):
            return f"steps[{i}] ({self.mission.steps[i].type}, phase {self.phase[k]})"
        return f"phase {self.phase[k]}"


def _stationary_age(t: np.ndarray, p_ref: np.ndarray) -> np.ndarray:
    """Per sample, how long (s) ``p_ref`` has stayed within :data:`HOLD_STILL_M` of its value
    at the start of the current stretch (0 where it moved; NaN where not finite). A plain
    loop: metrics run once per run, on a few thousand rows."""
    n = t.size
    out = np.full(n, np.nan)
    if n == 0:
        return out
    rows = p_ref.tolist()
    times = t.tolist()
    a0, a1, a2 = rows[0]
    t0 = times[0]
    lim2 = HOLD_STILL_M * HOLD_STILL_M
    for k in range(n):
        x0, x1, x2 = rows[k]
        d0, d1, d2 = x0 - a0, x1 - a1, x2 - a2
        if not d0 * d0 + d1 * d1 + d2 * d2 < lim2:  # moved (or not finite): a new stretch starts here
            a0, a1, a2, t0 = x0, x1, x2, times[k]
        if math.isfinite(x0 + x1 + x2):
            out[k] = times[k] - t0
    return out


def _settle_and_hold(age: np.ndarray, eligible: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(settle, hold)`` rows among ``eligible``: a stationary stretch that lasts at least
    :data:`HOLD_MIN_S` is scored for its first :data:`HOLD_MIN_S` as the settling (from the
    hold's start, the goto's arrival) and from then on as the hold."""
    ok = np.isfinite(age)
    a = np.where(ok, age, 0.0)
    hold = ok & (a >= HOLD_MIN_S - 1e-9)  # 1 ns: sample times are sums of float periods
    # a stretch's rows: from its start (age 0) to its last row; it qualifies if any row holds
    starts = np.concatenate(([True], a[1:] <= a[:-1])) | ~ok
    sid = np.cumsum(starts)
    qualifies = np.zeros(int(sid[-1]) + 1 if sid.size else 1, dtype=bool)
    np.logical_or.at(qualifies, sid[hold], True)
    settle = ok & ~hold & qualifies[sid]
    return settle & eligible, hold & eligible
