"""What a run of ``uam-plant`` reports: its exit codes and reasons, :class:`PlantResult`
(also the ``--summary`` JSON), the real-time pacing statistics and how the loop leaves.

Exit codes: :data:`EXIT_OK` 0, :data:`EXIT_PLANT_FAILURE` 1, :data:`EXIT_USAGE` 2 (bad
arguments, configuration files or link URIs; CLI only), :data:`EXIT_NO_CONTROLLER` 3.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from uam_fc.hal import LinkStats

__all__ = [
    "EXIT_OK",
    "EXIT_PLANT_FAILURE",
    "EXIT_USAGE",
    "EXIT_NO_CONTROLLER",
    "REASON_DISCONNECTED",
    "REASON_MAX_TIME",
    "REASON_STOPPED",
    "LoopExit",
    "RealtimeStats",
    "LatenessHistogram",
    "PlantResult",
]

EXIT_OK = 0
EXIT_PLANT_FAILURE = 1
EXIT_USAGE = 2
EXIT_NO_CONTROLLER = 3

REASON_DISCONNECTED = "controller disconnected"
REASON_MAX_TIME = "max time reached"
REASON_STOPPED = "stopped"

# Lateness histogram (real time): 10 us bins up to 100 ms, the last bin collects the rest.
_LATE_BIN_S = 1e-5
_LATE_BINS = 10001


class LoopExit(Exception):
    """Leave the plant's loop: ``reason`` and exit code."""

    def __init__(self, code: int, reason: str) -> None:
        super().__init__(reason)
        self.code = code
        self.reason = reason


@dataclass(frozen=True, slots=True)
class RealtimeStats:
    """Pacing of a real-time run. Lateness = step start minus its deadline (s, >= 0);
    ``late_steps`` started more than one period (1 ms) late; ``skipped_steps`` deadlines
    were dropped after stalls (simulated time lags wall time by that many periods);
    ``kept_clock``: neither happened, every step started within its period. Percentiles come
    from a 10 us histogram. ``policy``: the real-time policy the loop ran with
    (:meth:`uam_fc.realtime.Granted.to_dict`), None when none was asked."""

    skipped_steps: int
    late_steps: int
    lateness_mean_s: float
    lateness_p50_s: float
    lateness_p99_s: float
    lateness_max_s: float
    kept_clock: bool = True
    policy: dict | None = None


class LatenessHistogram:
    """The lateness of every real-time step, in 10 us bins, with its count, sum and
    maximum: what :class:`RealtimeStats` reports, kept in constant memory for a run of any
    length. ``period_s``: the step period; a step later than that is a late step."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self._hist = [0] * _LATE_BINS
        self._count = 0
        self._sum = self._max = 0.0
        self._late = 0

    def note(self, late: float) -> None:
        """One step that started ``late`` s after its deadline (negative counts as 0)."""
        late = max(0.0, late)
        self._count += 1
        self._sum += late
        if late > self._max:
            self._max = late
        if late > self.period_s:
            self._late += 1
        self._hist[min(_LATE_BINS - 1, int(late / _LATE_BIN_S))] += 1

    def percentile(self, p: float) -> float:
        """The upper edge of the bin holding the ``p`` quantile (0..1), at most the maximum;
        0 before any step."""
        n = self._count
        if not n:
            return 0.0
        target = p * n
        acc = 0
        for i, c in enumerate(self._hist):
            acc += c
            if acc >= target:
                return min((i + 1) * _LATE_BIN_S, self._max)
        return self._max

    def stats(self, skipped_steps: int, policy: dict | None = None) -> RealtimeStats:
        """The run's :class:`RealtimeStats`, with the ``skipped_steps`` the loop counted and
        the ``policy`` it ran with."""
        n = self._count
        return RealtimeStats(
            skipped_steps=skipped_steps,
            late_steps=self._late,
            lateness_mean_s=self._sum / n if n else 0.0,
            lateness_p50_s=self.percentile(0.50),
            lateness_p99_s=self.percentile(0.99),
            lateness_max_s=self._max,
            kept_clock=skipped_steps == 0 and self._late == 0,
            policy=policy,
        )


@dataclass(frozen=True, slots=True)
class PlantResult:
    """Outcome of :meth:`PlantProcess.run` (also the ``--summary`` JSON, see :meth:`to_dict`).

    ``steps``: physics steps taken (``sim_time_s = steps * dt``). ``wall_time_s``: the
    whole :meth:`PlantProcess.run`; ``loop_wall_time_s``: from the controller's connection
    to the end. ``exchanges``: actuator
    commands accepted with the expected stamp (lockstep), ``arm_exchanges`` likewise for
    arm commands; in real time ``commands_applied``/``arm_commands_applied`` count the
    commands applied. ``lockstep_timeouts = actuator_timeouts + arm_timeouts``.
    ``stale_*``: commands stamped before the step they arrived for (dropped);
    ``future_commands``: stamped after it (dropped). ``vehicle_link``/``arm_link``: the
    plant ends' :class:`LinkStats` at the end. ``rejected_*``: commands the plant refused
    (:class:`~uam_sitl.plant.PlantStatus`). ``peer_lockstep``: lockstep flag of the last
    HIL_ACTUATOR_CONTROLS (MAVLink only, else None). ``error``: traceback of an internal
    error (exit 1), else None.
    """

    exit_code: int
    reason: str
    lockstep: bool
    steps: int
    sim_time_s: float
    wall_time_s: float
    loop_wall_time_s: float
    exchanges: int
    arm_exchanges: int
    commands_applied: int
    arm_commands_applied: int
    lockstep_timeouts: int
    actuator_timeouts: int
    arm_timeouts: int
    stale_actuator_commands: int
    stale_arm_commands: int
    future_commands: int
    rejected_actuator_commands: int
    rejected_arm_commands: int
    log_rows: int
    vehicle_link: LinkStats
    arm_link: LinkStats
    peer_lockstep: bool | None
    realtime: RealtimeStats | None
    error: str | None = None

    @property
    def steps_per_s_wall(self) -> float | None:
        """Plant steps per second of wall time in the loop (connection wait excluded)."""
        return self.steps / self.loop_wall_time_s if self.loop_wall_time_s > 0.0 else None

    def to_dict(self) -> dict:
        """JSON-ready dict: every field (links and real-time stats as nested dicts), plus
        ``exit`` (= ``exit_code``), ``stale_commands`` (their sum) and
        ``steps_per_s_wall``."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["vehicle_link"] = dataclasses.asdict(self.vehicle_link)
        d["arm_link"] = dataclasses.asdict(self.arm_link)
        d["realtime"] = None if self.realtime is None else dataclasses.asdict(self.realtime)
        d["exit"] = self.exit_code
        d["stale_commands"] = self.stale_actuator_commands + self.stale_arm_commands
        d["steps_per_s_wall"] = self.steps_per_s_wall
        return d
