"""Link failsafes of the onboard loop, in the manner of PX4's ``commander/failsafe/``.

Pure and deterministic: no clocks, no I/O. The loop tells :class:`Failsafe`, once a tick,
its time base ``now_us`` (integer microseconds: controller time in lockstep, so a timeout
trips at an exact tick and a fast or slow simulation cannot trip one; monotonic wall time
in real time) and which samples arrived; it keeps the health of the two links from those
reception times. The action on a loss is a request to the
:class:`~uam_fc.commander.Commander` through its public API (:meth:`Failsafe.act`,
:meth:`Failsafe.land`): the commander's own descent and land detector fly it. Every
timeout comes from :class:`~uam_fc.control.params.FailsafeParams` (``failsafe:`` of the
controller configuration, also set from the ground station).

* **Odometry timeout** (no odometry for ``odometry_timeout`` s after the start; loaded by
  default as ``nav.dead_reckoning_s``, so the failsafe trips where the navigation filter's
  IMU dead reckoning ends and a VIO dropout shorter than that is flown through): in flight,
  :class:`~uam_fc.commander.Descend` (land without position control: level, descending at
  the commander's ``land_speed`` from the estimate at the onset, the arm held; the
  navigation filter keeps propagating on the IMU). The failsafe is **latched until the end
  of the run** (PX4: a mission is not resumed after a navigation failsafe); odometry that
  comes back is fed to the navigation filter (a better descent) and reported
  (``odometry_restored``), nothing more. When the commander's land detector fires (or the
  vehicle is disarmed otherwise), :meth:`Failsafe.land` disarms; the onboard loop then ends
  the run (exit 1), or, with a ground station flying, the failsafe is cleared and the
  commander holds disarmed on the ground. On the ground or disarmed there is no action:
  the timeout and the return are only reported.
* **Arm-link timeout** (no arm state for ``arm_timeout`` s after the first one, or, with a
  mission, after the first odometry): ``arm_lost``; the loop holds the arm's last setpoint.
  An arm state that arrives again clears it (``arm_link_restored``).
* **Plant death** (:meth:`Failsafe.vehicle_link`, wall time): the vehicle link is not
  connected for ``plant_timeout`` s after having been connected, or never connects within
  the loop's connect timeout. The loop ends the run (exit 3) with the reason returned.

The contact guard sits beside this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .commander import Commander, Descend, Disarm, Mode, NavInput, SetMode
from .control.params import FailsafeParams

__all__ = ["FailsafeEvent", "Failsafe"]


@dataclass(frozen=True, slots=True)
class FailsafeEvent:
    """What the failsafe reports: ``t_s`` controller time, ``event`` a name
    (``odometry_timeout``, ``odometry_restored``, ``arm_link_timeout``,
    ``arm_link_restored``, ``failsafe_landed``, ``failsafe_cleared``), a readable detail."""

    t_s: float
    event: str
    detail: str = ""


def _timeout_us(value_s: float, what: str) -> int:
    v = float(value_s)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"failsafe.{what} must be finite and > 0 s, got {value_s!r}")
    return int(round(v * 1e6))


class Failsafe:
    """Link health and the failsafe policy (module docstring).

    Args:
        params: the timeouts (replace with :meth:`set_params` at a tick boundary).
        mission: a mission waits for its first arm state: the arm-link timeout then counts
            from the first odometry.

    Attributes read by the loop: ``odometry_lost``, ``arm_lost``, ``active`` (the descent,
    latched), ``t_onset_s``, ``events`` (appended; the loop takes them), and the timeouts in
    microseconds ``odometry_timeout_us``, ``arm_timeout_us``, ``plant_timeout_us``.
    """

    __slots__ = (
        "params",
        "mission",
        "odometry_timeout_us",
        "arm_timeout_us",
        "plant_timeout_us",
        "odometry_rx_us",
        "first_odometry_rx_us",
        "arm_rx_us",
        "odometry_lost",
        "arm_lost",
        "active",
        "t_onset_s",
        "events",
        "_trip_at",
        "connect_timeout_s",
        "_connect_timeout_us",
        "_ever_connected",
        "_down_since_us",
    )

    def __init__(self, params: FailsafeParams, *, mission: bool, connect_timeout_s: float = 30.0) -> None:
        self.set_params(params)
        self.mission = bool(mission)
        self.connect_timeout_s = connect_timeout_s
        self._connect_timeout_us = int(round(float(connect_timeout_s) * 1e6))  # checked by OnboardOptions
        self._ever_connected = False
        self._down_since_us: int | None = None
        self.odometry_rx_us: int | None = None
        self.first_odometry_rx_us: int | None = None
        self.arm_rx_us: int | None = None
        self.odometry_lost = False
        self.arm_lost = False
        self.active = False
        self.t_onset_s = 0.0
        self.events: list[FailsafeEvent] = []
        self._trip_at = 0

    def set_params(self, params: FailsafeParams) -> None:
        """New timeouts (ValueError for one that is not finite and positive)."""
        odo = _timeout_us(params.odometry_timeout, "odometry_timeout")
        arm = _timeout_us(params.arm_timeout, "arm_timeout")
        plant = _timeout_us(params.plant_timeout, "plant_timeout")
        self.params = params
        self.odometry_timeout_us, self.arm_timeout_us, self.plant_timeout_us = odo, arm, plant

    # -- link health ---------------------------------------------------------------
    def update(self, t_s: float, now_us: int, odometry: bool, arm: bool, started: bool) -> bool:
        """One tick at controller time ``t_s`` and time base ``now_us``: ``odometry`` /
        ``arm`` tell whether a sample of that link arrived, ``started`` whether the
        controller flies (the odometry timeout counts from then). True when the odometry
        has just timed out: call :meth:`act` (the timeout's event is placed here)."""
        if odometry:
            self.odometry_rx_us = now_us
            if self.first_odometry_rx_us is None:
                self.first_odometry_rx_us = now_us
            if self.odometry_lost:
                self.odometry_lost = False
                self.events.append(
                    FailsafeEvent(t_s, "odometry_restored", "failsafe stays latched" if self.active else "")
                )
        if arm:
            self.arm_rx_us = now_us
            if self.arm_lost:
                self.arm_lost = False
                self.events.append(FailsafeEvent(t_s, "arm_link_restored"))
        tripped = False
        if started and not self.odometry_lost and now_us - self.odometry_rx_us > self.odometry_timeout_us:
            self.odometry_lost = tripped = True
            self._trip_at = len(self.events)
        if not self.arm_lost:
            base = self.arm_rx_us
            if base is None and self.mission:
                base = self.first_odometry_rx_us  # a mission waits for its first arm state
            if base is not None and now_us - base > self.arm_timeout_us:
                self.arm_lost = True
                what = "no arm state yet" if self.arm_rx_us is None else f"no arm state for {self.params.arm_timeout} s"
                self.events.append(
                    FailsafeEvent(t_s, "arm_link_timeout", f"{what}: arm setpoint held, arm feedforward frozen")
                )
        return tripped

    def vehicle_link(self, t_s: float, wall_us: int, start_us: int, connected: bool) -> str | None:
        """The vehicle link's connection at wall time ``wall_us`` (the loop started at
        ``start_us``; controller time ``t_s`` for the events). A reason when the plant is
        lost (or never connected), else None."""
        if connected:
            if self._down_since_us is not None:
                self.events.append(
                    FailsafeEvent(t_s, "vehicle_link_restored", f"after {(wall_us - self._down_since_us) * 1e-6:.3f} s")
                )
            self._ever_connected = True
            self._down_since_us = None
            return None
        if not self._ever_connected:
            if wall_us - start_us > self._connect_timeout_us:
                return f"no plant: the vehicle link did not connect within {self.connect_timeout_s} s"
            return None
        if self._down_since_us is None:
            self._down_since_us = wall_us
            self.events.append(FailsafeEvent(t_s, "vehicle_link_lost"))
        elif wall_us - self._down_since_us > self.plant_timeout_us:
            return (
                f"plant lost: vehicle link closed at t = {t_s:.3f} s and not back within {self.params.plant_timeout} s"
            )
        return None

    # -- policy --------------------------------------------------------------------
    def act(self, cm: Commander, t_s: float, wall_s: float, nav: NavInput) -> None:
        """The odometry has just timed out (:meth:`update` returned True): descend if flying."""
        timeout = self.params.odometry_timeout
        if self.active:
            detail = f"no odometry for {timeout} s (failsafe already active)"
        elif cm.armed and not cm.landed:
            cm.request(Descend(), t_s, wall_s, nav)
            self.active = True
            self.t_onset_s = t_s
            detail = (
                f"no odometry for {timeout} s: failsafe descent at {cm.params.land_speed} m/s "
                f"from z = {float(nav.p_ned[2]):.3f} m (estimate)"
            )
        else:
            detail = f"no odometry for {timeout} s (disarmed: no action)"
        self.events.insert(self._trip_at, FailsafeEvent(t_s, "odometry_timeout", detail))

    @staticmethod
    def descent_over(cm: Commander) -> bool:
        """While :attr:`active`: has the commander's descent ended (landed, or disarmed)?"""
        return cm.landed or not cm.armed

    def land(self, cm: Commander, t_s: float, wall_s: float, nav: NavInput, *, clear: bool) -> None:
        """The descent is over (:meth:`descent_over`): disarm. ``clear`` (a ground station
        flies): the failsafe ends and the commander holds on the ground."""
        self.events.append(
            FailsafeEvent(t_s, "failsafe_landed", f"landed at z = {float(nav.p_ned[2]):.3f} m (estimate): disarming")
        )
        cm.request(Disarm(), t_s, wall_s, nav)
        if clear:
            cm.request(SetMode(Mode.LOITER), t_s, wall_s, nav)
            self.active = False
            self.events.append(FailsafeEvent(t_s, "failsafe_cleared", "disarmed on the ground"))

    def take_events(self) -> list[FailsafeEvent]:
        ev, self.events = self.events, []
        return ev
