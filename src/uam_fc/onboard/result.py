"""What a run of the onboard loop reports: its events, timing statistics, the result and
the files written from it (the ``.npz`` log and the JSON summary).

Exit codes (:func:`uam_fc.onboard.cli.main`): ``0`` mission completed, or idle run stopped;
``1`` mission not completed (time limit, failsafe landing, arm link lost at the end, or
:meth:`~uam_fc.onboard.loop.Onboard.stop` without a signal); ``128 + signal`` (130 SIGINT,
143 SIGTERM) mission interrupted by that signal; ``2`` configuration or usage error; ``3``
plant lost (or never connected); ``4`` a link could not be opened; ``5`` internal error (a
bug; traceback on stderr).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..flight_log import ColumnLog
from ..hal.base import LinkStats
from ..scheduler import RingStats, SchedulerStats

__all__ = [
    "EXIT_OK",
    "EXIT_INCOMPLETE",
    "EXIT_CONFIG",
    "EXIT_PLANT_LOST",
    "EXIT_LINK",
    "EXIT_INTERNAL",
    "OnboardEvent",
    "TimingStats",
    "OnboardStats",
    "OnboardResult",
]

EXIT_OK = 0
EXIT_INCOMPLETE = 1
EXIT_CONFIG = 2
EXIT_PLANT_LOST = 3
EXIT_LINK = 4
EXIT_INTERNAL = 5


@dataclass(frozen=True, slots=True)
class OnboardEvent:
    """Something the run reports: ``t_s`` on the controller clock, ``event`` a name
    (``odometry_timeout``, ``failsafe_landed``, ``arm_link_timeout`` ...), a readable detail."""

    t_s: float
    event: str
    detail: str = ""


@dataclass(frozen=True, slots=True)
class TimingStats:
    """Order statistics of a duration (s); NaN when there are no samples."""

    count: int
    p50_s: float
    p99_s: float
    max_s: float

    @classmethod
    def of(cls, r: RingStats, count: int) -> TimingStats:
        return cls(count, r.percentile(50), r.percentile(99), r.max_all)


@dataclass(frozen=True, slots=True)
class OnboardStats:
    """Timing of a run. ``latency``: state-to-actuator (reception of the newest vehicle
    sample to the return of ``send_actuators``); ``update``: ``FlightController.update``;
    ``scheduler``: wake lateness, overruns, missed ticks (real time only)."""

    mode: str  # "lockstep" | "realtime"
    ticks: int
    t_end_s: float  # controller clock at the last tick
    wall_time_s: float
    ticks_per_s_wall: float
    latency: TimingStats
    update: TimingStats
    scheduler: SchedulerStats | None
    arm_state_wait_timeouts: int  # lockstep waits for a due arm state that timed out
    duplicate_samples: int  # samples stamped at or before the last tick (dropped)
    arm_cmd_resent: int  # arm ticks answered with a re-sent setpoint
    arm_cmd_misaligned: int  # controller arm commands produced off the arm-tick grid


@dataclass(frozen=True)
class OnboardResult:
    """Outcome of :meth:`Onboard.run`; :meth:`summary` is what ``--summary`` stores."""

    completed: bool
    exit_code: int
    reason: str
    ticks: int
    stats: OnboardStats
    events: tuple[OnboardEvent, ...]
    vehicle_link: LinkStats
    arm_link: LinkStats
    rejected_samples: int
    control_faults: int
    sequencer_warnings: tuple[str, ...]
    sequencer_failures: tuple  # uam_fc.trajectory.SequencerFailure: tasks not done as planned
    mission: str | None
    mission_time_s: float | None
    odometry_failsafe: bool
    arm_link_lost: bool
    log: ColumnLog
    gcs_link: dict | None = None  # GcsLink.stats() (counters), None without a ground-station link
    commander: dict | None = None
    controller: str | None = None  # the controller's files, overlays included (ControllerParams.source)
    realtime: dict | None = None  # the policy the loop ran with (uam_fc.realtime.LoopPolicy.summary)

    def summary(self) -> dict:
        """JSON-ready dict (NaN and inf become null)."""
        return json_ready(
            {
                "completed": self.completed,
                "exit_code": self.exit_code,
                "reason": self.reason,
                "mode": self.stats.mode,
                "mission": self.mission,
                "controller": self.controller,
                "mission_time_s": self.mission_time_s,
                "ticks": self.ticks,
                "t_end_s": self.stats.t_end_s,
                "wall_time_s": self.stats.wall_time_s,
                "ticks_per_s_wall": self.stats.ticks_per_s_wall,
                "log_rows": len(self.log),
                "links": {
                    "vehicle": dataclasses.asdict(self.vehicle_link),
                    "arm": dataclasses.asdict(self.arm_link),
                },
                "fc": {"rejected_samples": self.rejected_samples, "control_faults": self.control_faults},
                "timing": {
                    "state_to_actuator_latency_s": dataclasses.asdict(self.stats.latency),
                    "fc_update_s": dataclasses.asdict(self.stats.update),
                    "scheduler": None if self.stats.scheduler is None else dataclasses.asdict(self.stats.scheduler),
                },
                "lockstep": {
                    "arm_state_wait_timeouts": self.stats.arm_state_wait_timeouts,
                    "duplicate_samples": self.stats.duplicate_samples,
                    "arm_cmd_resent": self.stats.arm_cmd_resent,
                    "arm_cmd_misaligned": self.stats.arm_cmd_misaligned,
                },
                "failsafe": {"odometry_failsafe": self.odometry_failsafe, "arm_link_lost": self.arm_link_lost},
                "events": [dataclasses.asdict(e) for e in self.events],
                "sequencer_warnings": list(self.sequencer_warnings),
                "sequencer_failures": [f.to_dict() for f in self.sequencer_failures],
                "gcs_link": self.gcs_link,
                "commander": self.commander,
                "realtime": self.realtime,
            }
        )


def result_of(ob, stats: OnboardStats) -> OnboardResult:
    """The :class:`OnboardResult` of the :class:`~uam_fc.onboard.loop.Onboard` ``ob`` so far
    (its counters, links, commander and policy), with its timing ``stats``."""
    cm = ob.commander
    return OnboardResult(
        completed=ob._completed,
        exit_code=ob._exit_code,
        reason=ob._reason,
        ticks=ob._ticks,
        stats=stats,
        events=tuple(ob.events),
        vehicle_link=ob.vehicle_link.stats(),
        arm_link=ob.arm_link.stats(),
        rejected_samples=ob.fc.rejected_samples,
        control_faults=ob.fc.control_faults,
        sequencer_warnings=tuple(cm.warnings) + tuple(w for w in cm.live_warnings() if w not in cm.warnings),
        sequencer_failures=tuple(cm.failures) + tuple(f for f in cm.live_failures() if f not in cm.failures),
        mission=ob.plan.name if ob.plan is not None else None,
        mission_time_s=(ob._t - ob._t0) if ob.started and ob.autostart else None,
        odometry_failsafe=ob.failsafe.active,
        arm_link_lost=ob.failsafe.arm_lost,
        log=ob.log,
        gcs_link=ob.gcs.stats() if ob.gcs is not None else None,
        commander={
            "mode": cm.mode.value,
            "armed": cm.armed,
            "landed": cm.landed,
            "mission_current": cm.mission_current,
            "mission_done": cm.mission_done,
        },
        controller=ob.cp.source,
        realtime=None if ob.realtime is None else ob.realtime.summary(),
    )


def json_ready(x):
    """``x`` with numpy scalars and arrays as Python values, NaN and inf as None."""
    if isinstance(x, dict):
        return {str(k): json_ready(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_ready(v) for v in x]
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.ndarray):
        return json_ready(x.tolist())
    return x


def write_outputs(result: OnboardResult, log_path: Path | None, summary_path: Path | None) -> None:
    """The log (``.npz``) and the JSON summary of ``result``, where paths are given."""
    if log_path is not None:
        log_path.parent.mkdir(parents=True, exist_ok=True)
        result.log.save(log_path)
    if summary_path is not None:
        summary_path.parent.mkdir(parents=True, exist_ok=True)
        summary_path.write_text(json.dumps(result.summary(), indent=2) + "\n")
