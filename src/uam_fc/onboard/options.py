"""How the onboard loop runs: :class:`OnboardOptions`, values checked once at construction.

The link timeouts are not options: they are ``failsafe:`` of the controller parameters
(:class:`~uam_fc.control.params.FailsafeParams`), their one source.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

__all__ = ["OnboardOptions"]


def _positive(value: float, what: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{what} must be finite and > 0, got {value!r}")
    return v


@dataclass(frozen=True, slots=True)
class OnboardOptions:
    """How :class:`~uam_fc.onboard.loop.Onboard` runs; checked at construction (ValueError). The link timeouts
    are not here: they are ``failsafe:`` of the controller parameters (one source).

    Attributes:
        lockstep: follow the plant's clock (``docs/sitl_protocol.md``) or run in real time.
        arm_state_rate_hz: rate of the plant's arm states (lockstep waits for due ones).
        arm_state_delay_s: lockstep: the plant sends each arm state this long after its
            stamp (whole arm periods; 0: at once), so the state due at a tick ``t`` is the
            one stamped ``t - arm_state_delay_s`` (``docs/sitl_protocol.md``).
        lockstep_timeout_s: longest wall-time wait for a due arm state.
        connect_timeout_s: the vehicle link must first connect within this (wall).
        log_hz: log rows per second of controller time.
        max_mission_time_s: mission time limit (None: ``1.5 x nominal + 30 s``).
        log_path, summary_path: where :meth:`~uam_fc.onboard.loop.Onboard.run` writes the ``.npz`` log and the
            JSON summary at the end (also after a plant death or an internal error).
        poll_interval_s: longest blocking wait on a link, so :meth:`~uam_fc.onboard.loop.Onboard.stop` and link
            loss are noticed within about this (wall).
        lockstep_spin_s: lockstep only: poll the links this long (wall) before a blocking
            wait (:func:`~uam_fc.hal.base.spin_poll`). Pays when the plant is another
            process (``uam-fc`` sets ``DEFAULT_LOCKSTEP_SPIN_S``); 0 (default) for a plant
            in this process, whose threads would only fight over the GIL.
        autostart: with a mission: arm and start it at once (False: wait on the ground for
            a ground station).
    """

    lockstep: bool
    arm_state_rate_hz: float = 500.0  # the plant's default: the wrist sensor's rate
    arm_state_delay_s: float = 0.0
    lockstep_timeout_s: float = 2.0
    connect_timeout_s: float = 30.0
    log_hz: float = 100.0
    max_mission_time_s: float | None = None
    log_path: Path | None = None
    summary_path: Path | None = None
    poll_interval_s: float = 0.05
    lockstep_spin_s: float = 0.0
    autostart: bool = True

    def __post_init__(self) -> None:
        for name in ("lockstep_timeout_s", "connect_timeout_s", "poll_interval_s"):
            _positive(getattr(self, name), name)
        d = self.arm_state_delay_s
        if isinstance(d, bool) or not (isinstance(d, (int, float)) and math.isfinite(d) and 0.0 <= d <= 10.0):
            raise ValueError(f"arm_state_delay_s must be in [0, 10] s, got {d!r}")
        s = self.lockstep_spin_s
        if not (isinstance(s, (int, float)) and 0.0 <= s <= 1.0):
            raise ValueError(f"lockstep_spin_s must be in [0, 1] s, got {s!r}")
        if self.max_mission_time_s is not None:
            _positive(self.max_mission_time_s, "max_mission_time_s")
        for name in ("log_path", "summary_path"):
            p = getattr(self, name)
            if p is not None and not isinstance(p, Path):
                object.__setattr__(self, name, Path(p))
