"""What the onboard loop talks to: the :class:`GroundStation` protocol and its :class:`GcsRequest`.

Two implementations: :class:`~uam_fc.gcs.link.GcsLink` (the link in a thread of this
process) and :class:`~uam_fc.gcs.process.GcsProcess` (the same link in a child process,
the default). Every method is cheap and never blocks the caller on the link's work: the
link side talks to the loop only through bounded queues and one-slot values.

* loop -> station: :meth:`~GroundStation.publish` (the newest telemetry snapshot, one slot),
  :meth:`~GroundStation.reply` (the answer to a ``"command"`` request) and
  :meth:`~GroundStation.post_events` (commander events: STATUSTEXT, mission item reached);
* station -> loop: :meth:`~GroundStation.take_requests` and :attr:`~GroundStation.offboard`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from ..commander_types import CommanderEvent, OffboardSetpoint, Reply

if TYPE_CHECKING:  # telemetry imports pymavlink; the loop imports this module without a GCS too
    from .telemetry import Snapshot

__all__ = ["GcsRequest", "GroundStation"]


@dataclass(frozen=True, slots=True)
class GcsRequest:
    """``kind``: ``"command"`` (``payload`` a commander request, ``token`` for :meth:`GroundStation.reply`),
    ``"params"`` (``payload`` the new ControllerParams), ``"mission"`` (``payload`` the
    accepted items, a list of MissionItem; ``[]`` = cleared), ``"set_current"`` (item seq)."""

    kind: str
    payload: Any
    token: Any = None


@runtime_checkable
class GroundStation(Protocol):
    """The ground-station side as the onboard loop sees it (see the module docstring)."""

    @property
    def offboard(self) -> tuple[OffboardSetpoint, float] | None:
        """The newest offboard setpoint and the wall-clock time (s, ``time.monotonic``) it came, or None."""
        ...

    def start(self) -> None:
        """Start the link (bind its sockets); raises OSError if it cannot."""
        ...

    def close(self) -> None:
        """Stop the link and release its sockets (idempotent)."""
        ...

    def publish(self, snap: Snapshot) -> None:
        """The newest telemetry snapshot (replaces the one before)."""
        ...

    def take_requests(self, max_count: int = 8) -> list[GcsRequest]:
        """At most ``max_count`` requests, oldest first (the newest parameters and mission first of all)."""
        ...

    def reply(self, token: Any, reply: Reply) -> None:
        """Answer the ``"command"`` request that carried ``token``."""
        ...

    def post_events(self, events: list[CommanderEvent]) -> None:
        """Commander events for the ground stations."""
        ...

    def stats(self) -> dict:
        """Counters for the run summary (``gcs_link``)."""
        ...
