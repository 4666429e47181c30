"""The onboard loop's tick grid in integer microseconds, and arm commands aligned to it.

Pure: no clocks, no I/O. In lockstep the plant owns time and every timestamp the loop
compares is an integer number of microseconds (:func:`us`), so that a rate divides the
tick exactly and a timeout trips at an exact tick (``docs/sitl_protocol.md``).

* Arm states are due at every multiple of ``1 / arm_state_rate_hz`` (the loop waits for them).
* Arm commands: exactly one per tick on the multiples of ``1 / rates.arm_hz`` (what the
  plant waits for), stamped with the tick. The flight controller's own arm loop is made to
  fall on those ticks: its tick counter starts with the first odometry it is given, so the
  start waits for a tick on the common grid of the outer and arm loops
  (:meth:`TickGrid.start_due`, at most one grid period after the controller is ready).
  :class:`ArmCommandAligner` answers an arm tick without a controller command (only
  possible before the mission starts, or with misaligned rates) with the last setpoint (or,
  before any, the measured joint angles) at zero rate (``resent``); a command produced off
  the grid is kept for the next arm tick (``misaligned``). Without any arm state there is
  nothing to hold and nothing is sent.
* Log rows fall on the multiples of ``1 / log_hz`` of controller time, in both modes.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..messages import ArmCommand, ArmState

__all__ = ["us", "period_us", "TickGrid", "ArmCommandAligner"]


def mono_us() -> int:
    """Monotonic wall time, integer microseconds (the loop's one time unit)."""
    return time.monotonic_ns() // 1000


def us(t_s: float) -> int:
    """``t_s`` seconds as the nearest integer microsecond."""
    return int(round(t_s * 1e6))


def period_us(rate_hz: float, what: str) -> int:
    """The period of ``rate_hz`` in integer microseconds; ValueError (naming ``what``) for a
    rate that is not finite and positive or faster than 1 MHz."""
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ValueError(f"{what} must be finite and > 0 Hz, got {rate_hz!r}")
    p = int(round(1e6 / rate_hz))
    if p < 1:
        raise ValueError(f"{what} {rate_hz} Hz is faster than 1 MHz")
    return p


@dataclass(frozen=True, slots=True)
class TickGrid:
    """Periods of the loop, integer microseconds: arm states due (``arm_state_us``), arm
    commands (``arm_cmd_us``), the common grid of the outer and arm loops where the
    controller starts (``start_us``), log rows (``log_us``)."""

    arm_state_us: int
    arm_cmd_us: int
    start_us: int
    log_us: int

    @classmethod
    def of(cls, arm_state_rate_hz: float, arm_hz: float, outer_hz: float, log_hz: float) -> TickGrid:
        """From the rates (Hz); ValueError for a rate :func:`period_us` refuses."""
        arm_state = period_us(arm_state_rate_hz, "arm_state_rate_hz")
        arm_cmd = period_us(arm_hz, "rates.arm_hz")
        outer = period_us(outer_hz, "rates.outer_hz")
        return cls(arm_state, arm_cmd, math.lcm(arm_cmd, outer), period_us(log_hz, "log_hz"))

    def first_log_us(self, t_us: int) -> int:
        """The first log row at or after ``t_us``."""
        return -(-t_us // self.log_us) * self.log_us

    def next_log_us(self, t_us: int) -> int:
        """The log row after the one at ``t_us``."""
        return (t_us // self.log_us + 1) * self.log_us

    def start_due(self, t_s: float, t_us: int, t_ready_s: float) -> bool:
        """Lockstep: may the controller start at this tick (``t_s``, ``t_us``), ready since
        ``t_ready_s``? On the start grid, or one grid period after it became ready."""
        return t_us % self.start_us == 0 or (t_s - t_ready_s) * 1e6 >= self.start_us


class ArmCommandAligner:
    """Lockstep: the arm command of each tick on the arm-command grid (module docstring).

    ``last`` is the newest command sent or kept; ``resent`` and ``misaligned`` count the
    ticks answered by a re-sent setpoint and the commands produced off the grid."""

    __slots__ = ("period_us", "last", "resent", "misaligned")

    def __init__(self, period_us: int) -> None:
        self.period_us = period_us
        self.last: ArmCommand | None = None
        self.resent = 0
        self.misaligned = 0

    def align(self, t_s: float, t_us: int, cmd: ArmCommand | None, arm: ArmState | None) -> ArmCommand | None:
        """What to send at the tick ``t_s`` (``t_us``) for the controller's ``cmd`` (None:
        it produced none) with ``arm`` the newest arm state; None: send nothing."""
        if t_us % self.period_us != 0:
            if cmd is not None:  # rates that do not line up: keep it for the next arm tick
                self.misaligned += 1
                self.last = cmd
            return None
        if cmd is None:
            if self.last is not None:
                q = self.last.q_sp
            elif arm is not None:
                q = arm.q
            else:
                return None
            self.resent += 1
            cmd = ArmCommand(t_s, np.array(q, dtype=float), np.zeros(3))
        self.last = cmd
        return cmd
