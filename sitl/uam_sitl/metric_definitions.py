"""The thresholds and log columns the run's metrics and failures are defined by (their
definitions: :mod:`uam_sitl.metrics`): the limits a failure is judged against, the truth columns
checked for non-finite values, the controller's guard and yaw columns, the torque columns
compared, and the contact guard's reason names.
"""

from __future__ import annotations

__all__ = [
    "CONTACT_FORCE_MIN_N",
    "HOLD_STILL_M",
    "HOLD_MIN_S",
    "DIVERGED_M",
    "FORCE_LIMIT_FACTOR",
    "FORCE_LIMIT_MARGIN_N",
    "FORCE_LIMIT_FREE_N",
    "EE_ERROR_LIMIT_M",
    "ARM_UNREACHABLE_S",
    "ARM_UNREACHABLE_M",
    "TRACKING_POSITION_M",
    "TRACKING_EE_M",
    "TORQUE_STEP_DELAY_S",
    "GUARD_REASON",
    "GUARD_MAX_FORCE",
    "YAW_HEADROOM",
    "YAW_LIMITED",
    "YAW_GIVEN_UP",
    "FALLBACK_REASONS",
    "guard_reasons",
    "TORQUE_TRUTH",
    "TORQUE_ESTIMATE",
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
# The controller's guard and yaw columns (:mod:`uam_sitl.metrics`); any may be missing from a log.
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


# The log columns the torque metrics compare (:mod:`uam_sitl.metrics`): the plant's true non-rotor
# torque and the controller's whole estimate of it.
TORQUE_TRUTH, TORQUE_ESTIMATE = "tau_nonrotor_true_frd", "tau_est_total_frd"
