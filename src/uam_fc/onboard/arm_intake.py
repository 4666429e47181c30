"""The arm states the onboard loop takes from the arm link.

Each tick takes the newest state received; in lockstep a state stamped at or before the
last one the loop used is a duplicate (counted, dropped). On a tick where an arm state is
due (``t`` on the arm-state grid; the one stamped ``t - arm_state_delay_s``), lockstep waits
for it, polling for ``lockstep_spin_s`` before each blocking poll, at most
``lockstep_timeout_s`` of wall time. After one such wait times out it stops waiting (it
only polls) until an arm state arrives again, so a dead arm link costs one timeout, not one
per arm tick. All times are integer microseconds (:func:`uam_fc.onboard.lockstep.us`).
"""

from __future__ import annotations

from ..hal.base import ArmLink, spin_poll
from ..messages import ArmState
from .lockstep import mono_us, us

__all__ = ["ArmIntake"]


class ArmIntake:
    """See the module docstring. ``wait_timeouts`` and ``duplicates`` count for the summary."""

    def __init__(
        self,
        arm_link: ArmLink,
        *,
        lockstep: bool,
        spin_s: float,
        poll_interval_us: int,
        timeout_us: int,
        state_us: int,
        delay_us: int,
    ) -> None:
        self.link = arm_link
        self.lockstep = lockstep
        self.spin_s = spin_s
        self._poll0 = lambda: arm_link.poll(timeout_s=0.0)
        self._poll_interval_us = poll_interval_us
        self._timeout_us = timeout_us
        self._state_us = state_us
        self._delay_us = delay_us
        self.waiting = True  # False after a timed-out wait, until an arm state arrives again
        self.wait_timeouts = 0
        self.duplicates = 0

    def drain(self, timeout_s: float, last: ArmState | None, spin: bool = False) -> ArmState | None:
        """The newest arm state received after ``last`` (waiting up to ``timeout_s`` for one,
        after polling ``spin_s`` if ``spin``), or None."""
        states = spin_poll(self._poll0, self.spin_s) if spin and self.spin_s else None
        if not states:
            states = self.link.poll(timeout_s=timeout_s)
        if not states:
            return None
        newest = None
        floor_us = us(last.t_s) if last is not None else -1
        for s in states:
            s_us = us(s.t_s)
            if s_us <= floor_us and self.lockstep:
                self.duplicates += 1
                continue
            if newest is None or s.t_s >= newest.t_s:
                newest = s
        if newest is not None:
            self.waiting = True
        return newest

    def for_tick(self, t_us: int, last: ArmState | None, stop) -> ArmState | None:
        """Lockstep: the newest arm state for the tick at ``t_us``, waited for when one is
        due (``stop``: an event that ends the wait)."""
        arm_new = self.drain(0.0, last)
        due_us = t_us - self._delay_us  # the stamp of the arm state due (none before t = delay)
        if self.waiting and t_us % self._state_us == 0 and due_us > 0:
            newest = arm_new if arm_new is not None else last
            if newest is None or us(newest.t_s) < due_us:
                deadline_us = mono_us() + self._timeout_us
                while True:
                    remaining_us = deadline_us - mono_us()
                    if remaining_us <= 0:
                        self.wait_timeouts += 1
                        self.waiting = False
                        break
                    got = self.drain(min(remaining_us, self._poll_interval_us) * 1e-6, last, spin=True)
                    if got is not None:
                        arm_new = got
                        if us(got.t_s) >= due_us:
                            break
                    if stop.is_set():
                        break
        return arm_new
