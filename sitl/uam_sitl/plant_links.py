"""The plant ends of the vehicle link (MAVLink) and the arm link (Zenoh) during a run of
``uam-plant``: waiting for the controller, publishing the measurements, and in lockstep
the exchange of stamped commands (``docs/sitl_protocol.md``).

:class:`PlantLinks` holds what the two links share in a run: the commands that arrived
while the plant waited for something else (kept for the wait they belong to), the arm
states held back in lockstep, and the counts of the exchange. It leaves the plant's loop by
raising :class:`~uam_sitl.plant_result.LoopExit` when the run is stopped, the controller
goes away or never comes.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass

from uam_fc.hal.base import spin_poll
from uam_fc.messages import ActuatorCommand, ArmCommand, ArmState

from .plant_result import EXIT_NO_CONTROLLER, EXIT_OK, REASON_DISCONNECTED, REASON_STOPPED, LoopExit

__all__ = ["us", "StampCounts", "PlantLinks"]

# Longest single blocking call: bounds how late stop() and a closed link are noticed.
_SLICE_S = 0.05


def us(t_s: float) -> int:
    """``t_s`` (s) as the integer microseconds MAVLink stamps carry: how stamps compare."""
    return int(round(t_s * 1e6))


@dataclass(slots=True)
class StampCounts:
    """One command stream's lockstep waits: commands accepted with the awaited stamp
    (``exchanges``), waits that ran out (``timeouts``), commands stamped before the awaited
    one (``stale``, dropped)."""

    exchanges: int = 0
    timeouts: int = 0
    stale: int = 0


class PlantLinks:
    """The plant side of both links in one run (see the module docstring).

    Args:
        vehicle_link: plant side :class:`~uam_fc.hal.PlantVehicleLink`; ``arm_link``: plant
            side :class:`~uam_fc.hal.PlantArmLink` (the caller owns and closes both).
        stop: set from any thread to end the run (noticed within ~50 ms, also while
            waiting for the controller).
        lockstep: hold arm states back and exchange stamped commands (True), or send every
            measurement at once and take the newest commands (False).
        lockstep_timeout_s, lockstep_spin_s: bound of each lockstep wait and how long the
            link is polled before it blocks (s, wall time).
        connect_timeout_s: how long to wait for the controller on each link (s).
        arm_lag_us, arm_state_us: the lockstep delay of an arm state and the arm-state
            period (integer us): a held arm state goes out just before the ``HIL_SENSOR``
            stamped ``t_s + lag`` on that grid.
    """

    def __init__(
        self,
        vehicle_link,
        arm_link,
        stop: threading.Event,
        *,
        lockstep: bool,
        lockstep_timeout_s: float,
        lockstep_spin_s: float,
        connect_timeout_s: float,
        arm_lag_us: int,
        arm_state_us: int,
    ) -> None:
        self.vehicle_link = vehicle_link
        self.arm_link = arm_link
        self._stop = stop
        self.lockstep = lockstep
        self.lockstep_timeout_s = lockstep_timeout_s
        self.lockstep_spin_s = lockstep_spin_s
        self.connect_timeout_s = connect_timeout_s
        self._arm_lag_us = arm_lag_us
        self._arm_state_us = arm_state_us
        self._backlog: deque[ActuatorCommand] = deque()
        self._arm_backlog: deque[ArmCommand] = deque()
        self._arm_held: deque[ArmState] = deque()
        # No arm command can come before the controller has an arm state (lockstep.py): the
        # plant waits for arm commands only once it has sent one (at once without a lag).
        self.arm_released = False
        self._connected_once = False
        self.actuator_counts = StampCounts()
        self.arm_counts = StampCounts()
        self.future_commands = 0

    # ------------------------------------------------------------------ connecting
    def wait_for_controller(self) -> None:
        """Wait for the controller on the vehicle link, then on the arm link, each within
        ``connect_timeout_s``."""
        self._wait_link(self.vehicle_link, "controller (vehicle link)")
        self._connected_once = True
        self._wait_link(self.arm_link, "controller (arm link)")

    def _wait_link(self, link, what: str) -> None:
        deadline = time.monotonic() + self.connect_timeout_s
        wait = getattr(link, "wait_connected", None)
        while not link.connected:
            if self._stop.is_set():
                raise LoopExit(EXIT_OK, REASON_STOPPED)
            if self._connected_once:
                self._service_vehicle()
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                raise LoopExit(
                    EXIT_NO_CONTROLLER,
                    f"{what} did not connect within {self.connect_timeout_s:g} s",
                )
            if wait is not None:
                wait(min(remaining, _SLICE_S))
            else:
                time.sleep(min(remaining, 0.005))

    def check_running(self) -> None:
        """Leave the loop when the run is stopped or the controller closed the vehicle link."""
        if self._stop.is_set():
            raise LoopExit(EXIT_OK, REASON_STOPPED)
        if not self.vehicle_link.connected:
            raise LoopExit(EXIT_OK, REASON_DISCONNECTED)

    def _service_vehicle(self) -> None:
        """While waiting on the arm link: service the vehicle link (notices a closed
        connection); what it brings is kept for the next actuator wait."""
        self._backlog.extend(self.vehicle_link.poll_actuators())
        self.check_running()

    # ------------------------------------------------------------------ measurements out
    def publish(self, meas):
        """Send the delivered measurements (arm state, odometry, IMU), each stamped with the
        time it was measured; returns the IMU sample that went out, or None.

        Lockstep: an arm state is held until the ``HIL_SENSOR`` stamped ``t_s + lag`` on
        the arm-state grid (:func:`~uam_sitl.sensor_delay.lockstep_arm_lag_s`; without a
        delay lag 0: the step that measures it) and sent just before it."""
        if meas.arm is not None:
            if self.lockstep:
                self._arm_held.append(meas.arm)
            else:
                self.arm_link.send_state(meas.arm)
        odo, imu = meas.odometry, meas.imu
        if self.lockstep and self._arm_held and imu is not None:
            t_us = us(imu.t_s)
            if t_us % self._arm_state_us == 0:
                held, floor = self._arm_held, t_us - self._arm_lag_us
                while held and us(held[0].t_s) <= floor:
                    self.arm_link.send_state(held.popleft())
                    self.arm_released = True
        if odo is None and imu is None:
            return None
        vl = self.vehicle_link
        with vl.batch():
            if odo is not None:
                vl.send_state(odo)
            if imu is not None:
                vl.send_imu(imu)
        return imu

    # ------------------------------------------------------------------ commands in
    def newest_commands(self) -> tuple[ActuatorCommand | None, ArmCommand | None]:
        """Real time: the newest actuator and arm commands that arrived (None: none)."""
        acts = self.vehicle_link.poll_actuators()
        if self._backlog:
            acts = [*self._backlog, *acts]
            self._backlog.clear()
        cmds = self.arm_link.poll_commands()
        return (acts[-1] if acts else None), (cmds[-1] if cmds else None)

    def wait_actuator(self, t_us: int) -> ActuatorCommand | None:
        """Lockstep: the actuator command stamped ``t_us`` (None after the timeout)."""
        veh = self.vehicle_link
        return self._wait_stamped(
            t_us, self._backlog, veh.poll_actuators, veh.wait_actuators, self.check_running, self.actuator_counts
        )

    def wait_arm(self, t_us: int) -> ArmCommand | None:
        """Lockstep: the arm command stamped ``t_us`` (None after the timeout)."""
        arm = self.arm_link
        return self._wait_stamped(
            t_us, self._arm_backlog, arm.poll_commands, arm.wait_command, self._service_vehicle, self.arm_counts
        )

    def _wait_stamped(self, t_us: int, backlog: deque, poll_all, wait_one, on_empty, counts: StampCounts):
        """The command stamped ``t_us``: from ``backlog`` first, then from the link, polled
        (``poll_all``) for ``lockstep_spin_s`` and then waited on (``wait_one``) in slices,
        calling ``on_empty`` after each empty slice, ``lockstep_timeout_s`` in all (then
        None). Older commands are stale, newer ones future: dropped and counted."""
        if not backlog and self.lockstep_spin_s:
            backlog.extend(spin_poll(poll_all, self.lockstep_spin_s))
        deadline = time.monotonic() + self.lockstep_timeout_s
        while True:
            if backlog:
                cmd = backlog.popleft()
            else:
                remaining = deadline - time.monotonic()
                if remaining <= 0.0:
                    counts.timeouts += 1
                    return None
                cmd = wait_one(min(remaining, _SLICE_S))
                if cmd is None:
                    on_empty()
                    continue
            c_us = us(cmd.t_s)
            if c_us == t_us:
                counts.exchanges += 1
                return cmd
            if c_us < t_us:
                counts.stale += 1
            else:
                self.future_commands += 1

    def counts(self) -> dict:
        """The exchange's counts and the links' state, as :class:`PlantResult` fields."""
        act, arm = self.actuator_counts, self.arm_counts
        return {
            "exchanges": act.exchanges,
            "arm_exchanges": arm.exchanges,
            "lockstep_timeouts": act.timeouts + arm.timeouts,
            "actuator_timeouts": act.timeouts,
            "arm_timeouts": arm.timeouts,
            "stale_actuator_commands": act.stale,
            "stale_arm_commands": arm.stale,
            "future_commands": self.future_commands,
            "vehicle_link": self.vehicle_link.stats(),
            "arm_link": self.arm_link.stats(),
            "peer_lockstep": getattr(self.vehicle_link, "peer_lockstep", None),
        }
