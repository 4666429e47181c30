"""HAL interfaces: the links between the flight controller, the plant and the clock.

The flight controller (pure, no I/O) talks to the world only through these objects:

* controller side: :class:`VehicleLink` (vehicle state and IMU in, motor commands out) and
  :class:`ArmLink` (arm state in, joint setpoints out);
* plant side (the simulator, or a hardware bridge): :class:`PlantVehicleLink` and
  :class:`PlantArmLink`, the mirror images;
* :class:`Clock`: monotonic time and absolute-deadline sleeping, real
  (:class:`MonotonicClock`) or simulated (:class:`SimClock`, driven by lockstep).

Every backend (MAVLink over TCP, Zenoh, in-process queues) implements the same protocols
and converts its wire format into the typed SI messages of :mod:`uam_fc.messages` at the
edge. Receiving never raises on bad input: malformed, non-finite, foreign or
out-of-range data is dropped and counted in :class:`LinkStats`. Sending validates the
outgoing message and raises :class:`LinkEncodeError` on non-finite or ill-shaped data,
which is a bug on the sending side, not link noise.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass, fields
from typing import Protocol, TypeVar, runtime_checkable

import numpy as np

from ..messages import ActuatorCommand, ArmCommand, ArmState, ImuSample, VehicleState

__all__ = [
    "LinkError",
    "LinkEncodeError",
    "ClockError",
    "LinkStats",
    "LinkCounters",
    "VehicleMessage",
    "VehicleLink",
    "ArmLink",
    "PlantVehicleLink",
    "PlantArmLink",
    "Clock",
    "MonotonicClock",
    "SimClock",
    "QUAT_NORM_TOLERANCE",
    "check_floats",
    "check_motors",
    "check_time",
    "check_unit_quat",
    "sanitize_vehicle_state",
    "sanitize_imu_sample",
    "sanitize_actuator_command",
    "sanitize_arm_state",
    "sanitize_arm_command",
    "seq_gap",
    "spin_poll",
    "DEFAULT_LOCKSTEP_SPIN_S",
]

#: A received quaternion whose norm differs from 1 by more than this is rejected.
#: float32 rounding of a unit quaternion stays below ~3e-7.
QUAT_NORM_TOLERANCE = 1e-3


class LinkError(RuntimeError):
    """A link could not be set up or used (bind/listen failure, bad endpoint, closed link)."""


class LinkEncodeError(ValueError):
    """An outgoing message cannot be encoded: non-finite value, wrong shape, out of range."""


class ClockError(ValueError):
    """A simulated clock was asked to run backwards."""


@dataclass(frozen=True, slots=True)
class LinkStats:
    """Snapshot of one link endpoint's counters (receive side unless noted).

    ``received`` counts valid messages accepted from the wire, including any a bounded
    queue later evicted (those are also in ``dropped_overflow``). The ``dropped_*``
    counters are disjoint: each rejected message is counted once, under the first check
    it failed. ``dropped_malformed`` counts runs of bytes (MAVLink) or payloads (Zenoh)
    that did not form a valid frame; ``bytes_discarded`` the bytes in those runs.
    """

    received: int = 0
    sent: int = 0  # messages handed to the transport
    send_failed: int = 0  # messages that could not be sent (no peer, buffer full, error)
    dropped_malformed: int = 0
    dropped_nonfinite: int = 0
    dropped_wrong_sysid: int = 0
    dropped_wrong_version: int = 0
    dropped_wrong_size: int = 0
    dropped_invalid: int = 0  # finite but out of range: quaternion norm, motors, frames
    dropped_overflow: int = 0  # evicted from a full receive queue (oldest first)
    ignored: int = 0  # well-formed messages of a type this link does not consume
    lost: int = 0  # gaps in the sender's sequence numbers
    bytes_discarded: int = 0
    connects: int = 0  # successful (re)connections or accepted peers
    last_rx_t_s: float | None = None  # sample time t_s of the last accepted message
    last_rx_monotonic_s: float | None = None  # local time.monotonic() at that reception


class LinkCounters:
    """Mutable counters behind :class:`LinkStats`; guarded by ``lock`` when shared by threads."""

    __slots__ = tuple(f.name for f in fields(LinkStats)) + ("lock",)

    def __init__(self) -> None:
        for f in fields(LinkStats):
            setattr(self, f.name, f.default)
        self.lock = threading.Lock()

    def accept(self, t_s: float) -> None:
        """Record one accepted message with sample time ``t_s``."""
        self.received += 1
        self.last_rx_t_s = t_s
        self.last_rx_monotonic_s = time.monotonic()

    def snapshot(self) -> LinkStats:
        with self.lock:
            return LinkStats(**{f.name: getattr(self, f.name) for f in fields(LinkStats)})


VehicleMessage = VehicleState | ImuSample


@runtime_checkable
class VehicleLink(Protocol):
    """Controller side of the vehicle link: state and IMU in, motor commands out."""

    @property
    def connected(self) -> bool: ...

    def poll(self, timeout_s: float = 0.0) -> list[VehicleMessage]:
        """Messages received since the last call, oldest first. Waits up to ``timeout_s``
        for the first one if none is pending (0: never blocks). Never raises on bad input."""
        ...

    def send_actuators(self, cmd: ActuatorCommand) -> bool:
        """Queue ``cmd`` for the plant; False if it could not be sent (counted)."""
        ...

    @property
    def last_rx_monotonic_s(self) -> float | None:
        """``stats().last_rx_monotonic_s`` without building the snapshot: the local
        ``time.monotonic()`` of the last accepted message (None before any), read every
        tick for link-loss detection."""
        ...

    def stats(self) -> LinkStats: ...

    def close(self) -> None: ...


@runtime_checkable
class ArmLink(Protocol):
    """Controller side of the arm link: arm state in, joint setpoints out."""

    @property
    def connected(self) -> bool: ...

    def poll(self, timeout_s: float = 0.0) -> list[ArmState]: ...

    def send_command(self, cmd: ArmCommand) -> bool: ...

    def stats(self) -> LinkStats: ...

    def close(self) -> None: ...


@runtime_checkable
class PlantVehicleLink(Protocol):
    """Plant side of the vehicle link: publishes state and IMU, receives motor commands."""

    @property
    def connected(self) -> bool: ...

    def send_state(self, state: VehicleState) -> bool: ...

    def send_imu(self, imu: ImuSample) -> bool: ...

    def batch(self) -> AbstractContextManager:
        """A context in which sends may be held back and go out together at its end (one
        wake-up of the controller per tick); a backend without transport batching is a no-op."""
        ...

    def poll_actuators(self) -> list[ActuatorCommand]:
        """Commands received since the last call, oldest first; never blocks."""
        ...

    def wait_actuators(self, timeout_s: float) -> ActuatorCommand | None:
        """The next command in arrival order (lockstep), or None after ``timeout_s``."""
        ...

    def stats(self) -> LinkStats: ...

    def close(self) -> None: ...


@runtime_checkable
class PlantArmLink(Protocol):
    """Plant side of the arm link: publishes arm state, receives joint setpoints."""

    @property
    def connected(self) -> bool: ...

    def send_state(self, state: ArmState) -> bool: ...

    def poll_commands(self) -> list[ArmCommand]: ...

    def wait_command(self, timeout_s: float) -> ArmCommand | None: ...

    def stats(self) -> LinkStats: ...

    def close(self) -> None: ...


# ---------------------------------------------------------------------------- clocks


@runtime_checkable
class Clock(Protocol):
    """Monotonic time in seconds and sleeping to an absolute deadline.

    ``sleep_until(t_s)`` returns True once ``now_s() >= t_s``; a clock that cannot reach
    the deadline by itself (a :class:`SimClock` driven by another party) returns False
    instead of blocking forever.
    """

    def now_s(self) -> float: ...

    def sleep_until(self, t_s: float) -> bool: ...


class MonotonicClock:
    """Real time from ``time.perf_counter_ns()`` (CLOCK_MONOTONIC on Linux), zero at creation.

    ``sleep_until`` sleeps with ``time.sleep`` (which also uses the monotonic clock) and
    never returns before the deadline. ``spin_s`` > 0 busy-waits the last ``spin_s``
    seconds to cut wake-up lateness at the cost of CPU; 0 (default) never spins.
    """

    __slots__ = ("_t0_ns", "_spin_s")

    def __init__(self, *, spin_s: float = 0.0) -> None:
        if not (spin_s >= 0.0 and math.isfinite(spin_s)):
            raise ValueError(f"spin_s must be finite and >= 0, got {spin_s!r}")
        self._t0_ns = time.perf_counter_ns()
        self._spin_s = float(spin_s)

    def now_s(self) -> float:
        return (time.perf_counter_ns() - self._t0_ns) * 1e-9

    def sleep_until(self, t_s: float) -> bool:
        if not math.isfinite(t_s):
            raise ClockError(f"deadline must be finite, got {t_s!r}")
        spin = self._spin_s
        while True:
            remaining = t_s - self.now_s()
            if remaining <= 0.0:
                return True
            if remaining > spin:
                time.sleep(remaining - spin)


#: How long a lockstep wait polls before it sleeps in the kernel (s): see :func:`spin_poll`.
DEFAULT_LOCKSTEP_SPIN_S = 1e-3

_T = TypeVar("_T")
# sched_yield releases the GIL and lets another runnable thread have this CPU; where the OS
# has none (Windows), a zero sleep does both.
_yield_cpu = getattr(os, "sched_yield", None) or (lambda: time.sleep(0))


def spin_poll(poll: Callable[[], _T], spin_s: float) -> _T:
    """Call the non-blocking ``poll()`` until it returns something truthy or ``spin_s``
    seconds (wall) have passed; returns its last result. ``spin_s`` <= 0: one call.

    For lockstep, where each side waits for the other's answer, which usually comes within
    a few hundred microseconds. A process that sleeps in the kernel for it leaves its CPU
    idle, and waking an idle CPU is slow on a virtual machine (the host has to run the
    virtual CPU again): a loopback TCP round trip between two processes that work 150 us
    each cost 85 us beyond the work when both slept and 24 us when both polled, on the
    2-core machine. Between polls the thread yields the CPU (``os.sched_yield``, which also
    releases the GIL for the link's own receive threads). The caller then blocks as before
    if nothing came.
    """
    got = poll()
    if got or spin_s <= 0.0:
        return got
    clock = time.perf_counter
    end = clock() + spin_s
    yield_cpu = _yield_cpu
    while True:
        yield_cpu()
        got = poll()
        if got or clock() >= end:
            return got


class SimClock:
    """Simulated time, advanced explicitly (lockstep).

    Two ways to drive it, chosen at construction:

    * ``advance_on_sleep=True`` (default): the loop owns time. ``sleep_until(t)`` jumps
      the clock to ``t`` (if later) and returns True at once, so a single-threaded loop
      calling ``Scheduler.step()`` runs ticks back to back, deterministically.
    * ``advance_on_sleep=False``: somebody else owns time, e.g. the plant's sample
      timestamps, fed through :meth:`set` / :meth:`advance_to`. ``sleep_until(t)`` then
      returns True if the clock already reached ``t``; otherwise it waits up to
      ``wait_timeout_s`` (default 0: no wait, suitable for a single-threaded loop that
      polls its links and then calls ``Scheduler.run_due()``) on a condition that
      :meth:`set` notifies from another thread, and returns False if time did not reach
      ``t``.

    Thread-safe. Time never runs backwards: :meth:`set` raises :class:`ClockError`.
    """

    __slots__ = ("_t_s", "_advance_on_sleep", "_wait_timeout_s", "_cond")

    def __init__(self, t0_s: float = 0.0, *, advance_on_sleep: bool = True, wait_timeout_s: float = 0.0) -> None:
        if not math.isfinite(t0_s):
            raise ClockError(f"t0_s must be finite, got {t0_s!r}")
        if not (wait_timeout_s >= 0.0):
            raise ValueError(f"wait_timeout_s must be >= 0, got {wait_timeout_s!r}")
        self._t_s = float(t0_s)
        self._advance_on_sleep = bool(advance_on_sleep)
        self._wait_timeout_s = float(wait_timeout_s)
        self._cond = threading.Condition()

    def now_s(self) -> float:
        with self._cond:
            return self._t_s

    def set(self, t_s: float) -> None:
        """Set the time to ``t_s`` >= now; raises :class:`ClockError` if earlier or non-finite."""
        with self._cond:
            if not math.isfinite(t_s):
                raise ClockError(f"time must be finite, got {t_s!r}")
            if t_s < self._t_s:
                raise ClockError(f"time cannot run backwards: {t_s!r} < now {self._t_s!r}")
            self._t_s = float(t_s)
            self._cond.notify_all()

    def advance(self, dt_s: float) -> float:
        """Advance by ``dt_s`` >= 0 and return the new time."""
        if not (dt_s >= 0.0 and math.isfinite(dt_s)):
            raise ClockError(f"dt_s must be finite and >= 0, got {dt_s!r}")
        with self._cond:
            self._t_s += float(dt_s)
            self._cond.notify_all()
            return self._t_s

    def advance_to(self, t_s: float) -> bool:
        """Move to ``t_s`` if it is later than now (a stale stamp is ignored); True if moved."""
        with self._cond:
            if not math.isfinite(t_s) or t_s <= self._t_s:
                return False
            self._t_s = float(t_s)
            self._cond.notify_all()
            return True

    def sleep_until(self, t_s: float) -> bool:
        if not math.isfinite(t_s):
            raise ClockError(f"deadline must be finite, got {t_s!r}")
        with self._cond:
            if self._t_s >= t_s:
                return True
            if self._advance_on_sleep:
                self._t_s = float(t_s)
                self._cond.notify_all()
                return True
            if self._wait_timeout_s > 0.0:
                return self._cond.wait_for(lambda: self._t_s >= t_s, self._wait_timeout_s)
            return False


# ------------------------------------------------------------- outgoing validation


def check_floats(a, n: int, what: str) -> tuple[float, ...]:
    """``a`` as a tuple of ``n`` finite Python floats, or :class:`LinkEncodeError`."""
    if type(a) is np.ndarray and a.dtype == np.float64:  # the common case: no conversion
        arr = a
    else:
        try:
            arr = np.asarray(a, dtype=float)
        except (TypeError, ValueError) as exc:
            raise LinkEncodeError(f"{what}: not numeric ({exc})") from None
    if arr.shape != (n,):
        raise LinkEncodeError(f"{what}: expected shape ({n},), got {arr.shape}")
    vals = tuple(arr.tolist())
    for v in vals:
        if not math.isfinite(v):
            raise LinkEncodeError(f"{what}: non-finite value in {vals}")
    return vals


def check_time(t_s, what: str) -> float:
    """``t_s`` as a finite, non-negative float, or :class:`LinkEncodeError`."""
    try:
        t = float(t_s)
    except (TypeError, ValueError):
        raise LinkEncodeError(f"{what}.t_s: not a number: {t_s!r}") from None
    if not math.isfinite(t) or t < 0.0:
        raise LinkEncodeError(f"{what}.t_s: must be finite and >= 0, got {t_s!r}")
    return t


def check_unit_quat(q, what: str) -> tuple[float, float, float, float]:
    """``q`` renormalized, if its norm is within ``QUAT_NORM_TOLERANCE`` of 1."""
    w, x, y, z = check_floats(q, 4, what)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if abs(n - 1.0) > QUAT_NORM_TOLERANCE:
        raise LinkEncodeError(f"{what}: not a unit quaternion (norm {n:.6g})")
    return (w / n, x / n, y / n, z / n)


def check_motors(motors) -> tuple[float, float, float, float]:
    """Four finite motor commands in [0, 1], or :class:`LinkEncodeError`."""
    vals = check_floats(motors, 4, "ActuatorCommand.motors")
    for u in vals:
        if not (0.0 <= u <= 1.0):
            raise LinkEncodeError(f"ActuatorCommand.motors: must lie in [0, 1], got {vals}")
    return vals


def sanitize_vehicle_state(state: VehicleState) -> VehicleState:
    """A validated copy of ``state`` (unit quaternion renormalized); :class:`LinkEncodeError`."""
    return VehicleState(
        t_s=check_time(state.t_s, "VehicleState"),
        p_ned=np.array(check_floats(state.p_ned, 3, "VehicleState.p_ned")),
        v_ned=np.array(check_floats(state.v_ned, 3, "VehicleState.v_ned")),
        q_wxyz=np.array(check_unit_quat(state.q_wxyz, "VehicleState.q_wxyz")),
        omega_frd=np.array(check_floats(state.omega_frd, 3, "VehicleState.omega_frd")),
    )


def sanitize_imu_sample(imu: ImuSample) -> ImuSample:
    return ImuSample(
        t_s=check_time(imu.t_s, "ImuSample"),
        omega_frd=np.array(check_floats(imu.omega_frd, 3, "ImuSample.omega_frd")),
        specific_force_frd=np.array(check_floats(imu.specific_force_frd, 3, "ImuSample.specific_force_frd")),
    )


def sanitize_actuator_command(cmd: ActuatorCommand) -> ActuatorCommand:
    """Validated copy; motors must be 4 values in [0, 1]."""
    motors = check_motors(cmd.motors)
    return ActuatorCommand(t_s=check_time(cmd.t_s, "ActuatorCommand"), motors=np.array(motors), armed=bool(cmd.armed))


def sanitize_arm_state(state: ArmState) -> ArmState:
    return ArmState(
        t_s=check_time(state.t_s, "ArmState"),
        q=np.array(check_floats(state.q, 3, "ArmState.q")),
        qdot=np.array(check_floats(state.qdot, 3, "ArmState.qdot")),
        f_tip_frd=np.array(check_floats(state.f_tip_frd, 3, "ArmState.f_tip_frd")),
        tau_ft_frd=None
        if state.tau_ft_frd is None
        else np.array(check_floats(state.tau_ft_frd, 3, "ArmState.tau_ft_frd")),
    )


def sanitize_arm_command(cmd: ArmCommand) -> ArmCommand:
    return ArmCommand(
        t_s=check_time(cmd.t_s, "ArmCommand"),
        q_sp=np.array(check_floats(cmd.q_sp, 3, "ArmCommand.q_sp")),
        qdot_sp=np.array(check_floats(cmd.qdot_sp, 3, "ArmCommand.qdot_sp")),
    )


def seq_gap(last: int | None, seq: int, modulus: int) -> int:
    """Messages lost between sequence numbers ``last`` and ``seq`` (mod ``modulus``).

    A step forward of less than half the sequence space counts the skipped numbers; a
    duplicate, a step backwards (reordering) or a jump of more than half the space (a
    restarted sender) counts nothing.
    """
    if last is None:
        return 0
    step = (seq - last) % modulus
    if 1 <= step < modulus // 2:
        return step - 1
    return 0
