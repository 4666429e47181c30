"""In-process links: the HAL interfaces over bounded, thread-safe queues.

For tests and ``--transport inproc``: controller and plant share an :class:`InprocBus`
(no module-level registry) and open the two ends of a named channel::

    bus = InprocBus()
    fc_vehicle, plant_vehicle = bus.vehicle_links("uam")
    fc_arm, plant_arm = bus.arm_links("uam")

Messages cross as validated copies (the same checks the wire backends apply before
encoding, so a sender bug fails the same way on every transport), never as shared
arrays. Each direction is a deque bounded by ``queue_len``; when full the oldest message
is dropped and counted in the receiver's ``dropped_overflow``.
"""

from __future__ import annotations

import contextlib
import threading

from ..messages import ActuatorCommand, ArmCommand, ArmState, ImuSample, VehicleState
from .base import (
    LinkError,
    LinkStats,
    VehicleMessage,
    sanitize_actuator_command,
    sanitize_arm_command,
    sanitize_arm_state,
    sanitize_imu_sample,
    sanitize_vehicle_state,
)
from .rx_queue import RxQueue

__all__ = [
    "InprocBus",
    "InprocVehicleLink",
    "InprocPlantVehicleLink",
    "InprocArmLink",
    "InprocPlantArmLink",
]


class _End:
    def __init__(self, rx: RxQueue, tx: RxQueue) -> None:
        self._rx = rx
        self._tx = tx
        self._sent = 0
        self._send_failed = 0
        self._closed = False

    def _send(self, msg) -> bool:
        if self._closed:
            raise LinkError("link is closed")
        if self._tx.closed:  # the other end is gone
            self._send_failed += 1
            return False
        self._tx.put(msg)
        self._sent += 1
        return True

    @property
    def connected(self) -> bool:
        return not (self._closed or self._tx.closed)

    @property
    def last_rx_monotonic_s(self) -> float | None:
        """``stats().last_rx_monotonic_s`` without building the snapshot (read every tick)."""
        return self._rx.counters.last_rx_monotonic_s

    def stats(self) -> LinkStats:
        s = self._rx.counters.snapshot()
        return LinkStats(
            **{
                **{f: getattr(s, f) for f in LinkStats.__dataclass_fields__},
                "sent": self._sent,
                "send_failed": self._send_failed,
                "connects": 1,
            }
        )

    def close(self) -> None:
        self._closed = True
        self._rx.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class InprocVehicleLink(_End):
    """Controller end of an in-process vehicle channel (:class:`VehicleLink`)."""

    def poll(self, timeout_s: float = 0.0) -> list[VehicleMessage]:
        return self._rx.drain(timeout_s)

    def send_actuators(self, cmd: ActuatorCommand) -> bool:
        return self._send(sanitize_actuator_command(cmd))


class InprocPlantVehicleLink(_End):
    """Plant end of an in-process vehicle channel (:class:`PlantVehicleLink`)."""

    def send_state(self, state: VehicleState) -> bool:
        return self._send(sanitize_vehicle_state(state))

    def send_imu(self, imu: ImuSample) -> bool:
        return self._send(sanitize_imu_sample(imu))

    def batch(self):
        return contextlib.nullcontext(self)  # each sample is delivered as it is sent

    def poll_actuators(self) -> list[ActuatorCommand]:
        return self._rx.drain(0.0)

    def wait_actuators(self, timeout_s: float) -> ActuatorCommand | None:
        return self._rx.pop(timeout_s)


class InprocArmLink(_End):
    """Controller end of an in-process arm channel (:class:`ArmLink`)."""

    def poll(self, timeout_s: float = 0.0) -> list[ArmState]:
        return self._rx.drain(timeout_s)

    def send_command(self, cmd: ArmCommand) -> bool:
        return self._send(sanitize_arm_command(cmd))


class InprocPlantArmLink(_End):
    """Plant end of an in-process arm channel (:class:`PlantArmLink`)."""

    def send_state(self, state: ArmState) -> bool:
        return self._send(sanitize_arm_state(state))

    def poll_commands(self) -> list[ArmCommand]:
        return self._rx.drain(0.0)

    def wait_command(self, timeout_s: float) -> ArmCommand | None:
        return self._rx.pop(timeout_s)


class InprocBus:
    """Named in-process channels; both ends of a name are created together, once."""

    def __init__(self, queue_len: int = 64) -> None:
        if queue_len < 1:
            raise ValueError(f"queue_len must be >= 1, got {queue_len}")
        self._queue_len = int(queue_len)
        self._vehicle: dict[str, tuple[InprocVehicleLink, InprocPlantVehicleLink]] = {}
        self._arm: dict[str, tuple[InprocArmLink, InprocPlantArmLink]] = {}
        self._lock = threading.Lock()

    def vehicle_links(self, name: str) -> tuple[InprocVehicleLink, InprocPlantVehicleLink]:
        """(controller end, plant end) of the vehicle channel ``name``."""
        with self._lock:
            if name not in self._vehicle:
                to_fc, to_plant = RxQueue(self._queue_len), RxQueue(self._queue_len)
                self._vehicle[name] = (
                    InprocVehicleLink(rx=to_fc, tx=to_plant),
                    InprocPlantVehicleLink(rx=to_plant, tx=to_fc),
                )
            return self._vehicle[name]

    def arm_links(self, name: str) -> tuple[InprocArmLink, InprocPlantArmLink]:
        """(controller end, plant end) of the arm channel ``name``."""
        with self._lock:
            if name not in self._arm:
                to_fc, to_plant = RxQueue(self._queue_len), RxQueue(self._queue_len)
                self._arm[name] = (
                    InprocArmLink(rx=to_fc, tx=to_plant),
                    InprocPlantArmLink(rx=to_plant, tx=to_fc),
                )
            return self._arm[name]
