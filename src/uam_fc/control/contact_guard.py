"""Contact guard: the safety supervisor of an ``ee_path`` step.

It watches every arm-loop tick of a step in which the tool may touch the surface (from the
approach to the end of the step) and trips, once per step, on the first of:

* ``force``: the measured (filtered) normal force above the limit: ``contact.max_force``
  when set (> 0), else ``max(2 F, F + 2 N)`` with ``F`` the step's commanded force; with the
  wrist sensor also checked on every wrist sample (:meth:`ContactGuard.check_force`, on the
  lightly filtered touch signal), so a stiff surface's force is caught at the sensor's rate;
* ``ee_error``: while pressing, the tool's in-plane tracking error (the error with its
  part along the normal removed: the force loop owns that part) above
  ``contact.guard_ee_error``;
* ``saturation``: the mixer gave up yaw or roll/pitch torque on every tick for longer than
  ``contact.guard_saturation_s``;
* ``tilt``: the vehicle's tilt above ``contact.guard_tilt``;
* ``force_lost``: no finite wrist-force sample for longer than ``contact.guard_force_timeout``
  (only with the wrist sensor: without it the force is estimated and never lost);
* ``contact_lost``: while pressing with a commanded force of at least twice the contact
  threshold, no contact for longer than ``contact.guard_contact_lost_s``;
* ``friction_exceeds_yaw_authority``: the friction measured while sliding makes the path's yaw
  moment larger than the vehicle's yaw authority even at the lowest force the controller may
  press with (:mod:`uam_fc.control.friction_yaw`); the controller trips the guard with
  :meth:`ContactGuard.trip`, which keeps the figures in ``detail``.

After a trip the commanded normal force is ramped from its value at the trip to 0 over
``contact.abort_ramp_s`` (:meth:`ContactGuard.force_cap`) and the admittance's push into the
surface with it (:meth:`ContactGuard.depth_cap`), and the tool backs off the contact point
(:meth:`ContactGuard.back_off`), whatever the measurement says: the
flight controller applies both itself, so the tool lets go even before the mission
sequencer hears of the trip (it then retracts and skips the rest of the path).

Pure: no I/O, clocks or globals; the caller passes the time.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["REASONS", "REASON_TEXT", "ContactGuard", "GuardInput", "force_limit"]

BACK_OFF_SPEED = 0.05  # m/s, the tool's speed off the surface after a trip
BACK_OFF_MAX = 0.005  # m: then the mission's retract takes over

#: Trip reasons; the index is the code in logs and telemetry (0: not tripped).
REASONS = (
    "",
    "force",
    "ee_error",
    "saturation",
    "tilt",
    "force_lost",
    "contact_lost",
    "friction_exceeds_yaw_authority",
)
REASON_TEXT = {
    "force": "contact force above the limit",
    "ee_error": "end-effector tracking error above the bound",
    "saturation": "mixer saturated for too long",
    "tilt": "vehicle tilt above the bound",
    "force_lost": "wrist force reading lost",
    "contact_lost": "contact lost while pressing",
    "friction_exceeds_yaw_authority": "measured friction needs more yaw torque than the vehicle has",
}


def force_limit(force_n: float, max_force: float) -> float:
    """The guard's force limit for a step commanding ``force_n`` (N): ``max_force`` when > 0,
    else ``max(2 F, F + 2 N)``."""
    if max_force > 0.0:
        return float(max_force)
    return max(2.0 * force_n, force_n + 2.0)


@dataclass(frozen=True, slots=True)
class GuardInput:
    """One arm-loop tick as the guard sees it (SI).

    ``force_n``: measured normal force, filtered; ``force_ok``: the wrist force sample of this
    tick is fresh and finite (always True without the sensor); ``pressing``: a contact
    setpoint is commanded (phases ``contact`` to ``release``); ``force_cmd_n``: the commanded
    normal force of this tick; ``in_contact``: the controller's contact detector;
    ``ee_error_m``: in-plane EE error (0 when not pressing); ``yaw_limited``,
    ``rp_limited``: the mixer's flags of the last inner tick; ``tilt_rad``."""

    t_s: float
    force_n: float
    force_ok: bool
    pressing: bool
    force_cmd_n: float
    in_contact: bool
    ee_error_m: float
    yaw_limited: bool
    rp_limited: bool
    tilt_rad: float


class ContactGuard:
    """See the module docstring. ``arm(step, force_n)`` when a step is watched (a new step
    resets it), ``disarm()`` when none is; ``update(GuardInput)`` every arm tick."""

    def __init__(self, params) -> None:
        self.set_params(params)
        self.disarm()

    def set_params(self, params) -> None:
        """``params``: the controller's ``contact`` section (:class:`ContactParams`)."""
        self.p = params

    # -- lifecycle ---------------------------------------------------------------------
    def disarm(self) -> None:
        self.step = None
        self.limit_n = float("nan")
        self._clear()

    def arm(self, step: int, force_n: float) -> None:
        """Watch step ``step`` commanding ``force_n`` N; a new step starts untripped."""
        if step != self.step:
            self._clear()
            self.step = step
        self.limit_n = force_limit(force_n, self.p.max_force)

    def _clear(self) -> None:
        self.reason = 0
        self.detail = ""  # the figures of a trip by :meth:`trip` (empty otherwise)
        self.t_trip = None
        self.force_at_trip = 0.0
        self.depth_at_trip = 0.0
        self._sat_since = None
        self._force_seen = None
        self._lost_since = None

    @property
    def armed(self) -> bool:
        return self.step is not None

    @property
    def tripped(self) -> bool:
        return self.reason != 0

    # -- the tick ------------------------------------------------------------------------
    def update(self, g: GuardInput, depth_m: float) -> int:
        """Check one tick; returns the trip reason code (latched; 0: none). ``depth_m`` is
        the admittance's push into the surface now (kept for :meth:`depth_cap`)."""
        if self.step is None or self.reason:
            return self.reason
        p, t = self.p, g.t_s
        # saturation and force freshness are durations: remember when they began
        if g.yaw_limited or g.rp_limited:
            if self._sat_since is None:
                self._sat_since = t
        else:
            self._sat_since = None
        if g.force_ok or self._force_seen is None:
            self._force_seen = t
        lost = g.pressing and g.force_cmd_n >= 2.0 * p.contact_threshold and not g.in_contact
        if lost:
            if self._lost_since is None:
                self._lost_since = t
        else:
            self._lost_since = None
        reason = ""
        if g.force_ok and g.force_n > self.limit_n:
            reason = "force"
        elif not g.force_ok and t - self._force_seen > p.guard_force_timeout:
            reason = "force_lost"
        elif g.pressing and g.ee_error_m > p.guard_ee_error:
            reason = "ee_error"
        elif self._sat_since is not None and t - self._sat_since > p.guard_saturation_s:
            reason = "saturation"
        elif g.tilt_rad > p.guard_tilt:
            reason = "tilt"
        elif self._lost_since is not None and t - self._lost_since > p.guard_contact_lost_s:
            reason = "contact_lost"
        if reason:
            self.trip(t, reason, g.force_cmd_n, depth_m)
        return self.reason

    def trip(self, t_s: float, reason: str, force_cmd_n: float, depth_m: float, detail: str = "") -> int:
        """Trip now for ``reason`` (a name in :data:`REASONS`), from the commanded force and the
        admittance's depth of this tick; a no-op when disarmed or tripped already. Returns the
        code. ``detail``: the figures behind it (kept in :attr:`detail`)."""
        if self.step is None or self.reason:
            return self.reason
        self.reason = REASONS.index(reason)
        self.detail = detail
        self.t_trip = t_s
        self.force_at_trip = max(0.0, force_cmd_n)
        self.depth_at_trip = max(0.0, depth_m)
        return self.reason

    def check_force(self, t_s: float, force_n: float, force_cmd_n: float, depth_m: float) -> int:
        """The force check alone, on a fresh wrist sample between arm ticks (``force_n``: its
        normal force, N): the same ``force`` trip as :meth:`update`'s, at the sensor's rate.
        Returns the reason code (latched; 0: none)."""
        if self.step is None or self.reason:
            return self.reason
        if force_n > self.limit_n:
            self.reason = REASONS.index("force")
            self.t_trip = t_s
            self.force_at_trip = max(0.0, force_cmd_n)
            self.depth_at_trip = max(0.0, depth_m)
        return self.reason

    # -- what a trip does to the force loop -------------------------------------------
    def fraction(self, t_s: float) -> float:
        """1 -> 0 linearly over ``abort_ramp_s`` from the trip (1 before a trip)."""
        if not self.reason:
            return 1.0
        ramp = self.p.abort_ramp_s
        if ramp <= 0.0:
            return 0.0
        return min(1.0, max(0.0, 1.0 - (t_s - self.t_trip) / ramp))

    def force_cap(self, t_s: float, force_cmd_n: float) -> float:
        """The commanded normal force after a trip: ramped to 0 from its value at the trip."""
        if not self.reason:
            return force_cmd_n
        return min(force_cmd_n, self.force_at_trip * self.fraction(t_s))

    def depth_cap(self, t_s: float, depth_m: float) -> float:
        """The admittance's push into the surface after a trip, ramped to 0 the same way."""
        if not self.reason:
            return depth_m
        return min(depth_m, self.depth_at_trip * self.fraction(t_s))

    def back_off(self, t_s: float) -> float:
        """How far (m) the tool backs off the surface after a trip, beyond the contact point:
        at :data:`BACK_OFF_SPEED` up to :data:`BACK_OFF_MAX`. Without it the tool would rest
        at the point the approach stopped at, a little inside the surface, still pressing
        (on a surface that stiffened, with the stiffness that tripped the guard)."""
        if not self.reason:
            return 0.0
        return min(BACK_OFF_SPEED * max(0.0, t_s - self.t_trip), BACK_OFF_MAX)

    @property
    def reason_name(self) -> str:
        return REASONS[self.reason]

    @property
    def abort(self) -> tuple[int, str] | None:
        """``(step, reason)`` once tripped (what the mission sequencer's ``abort`` takes)."""
        return (self.step, REASONS[self.reason]) if self.reason and self.step is not None else None
