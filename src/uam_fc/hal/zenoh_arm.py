"""Arm link over Zenoh (eclipse-zenoh 1.x): joint setpoints out, arm state in.

Key expressions (``<vehicle>`` a single chunk of ``[A-Za-z0-9_-]``)::

    uam/<vehicle>/arm/cmd     controller -> plant   ARM_COMMAND payload
    uam/<vehicle>/arm/state   plant -> controller   ARM_STATE payload

Payloads: :mod:`uam_fc.hal.arm_codec` (versioned little-endian struct, ``docs/links.md``).

Sessions run in PEER mode with explicit endpoints, multicast scouting and gossip off, so
nothing is discovered or routed beyond the endpoints given: by default the plant listens
on ``tcp/127.0.0.1:7447`` and the controller connects to it (Zenoh retries the connect in
the background, so either side may start first; opening a session whose connect endpoint
is not up yet takes ~0.5 s). Pass ``listen``/``connect`` lists to put the two sides on
different hosts, or an open ``session`` to share one (the link then does not close it).

Received samples are decoded on Zenoh's callback thread and pushed into a bounded queue
(:class:`~uam_fc.hal.rx_queue.RxQueue`: oldest dropped and counted in ``dropped_overflow``),
so a flood never grows memory; ``poll()`` drains it. Undecodable payloads are dropped and counted by reason. Publishers
use ``express`` (no batching), priority REAL_TIME and congestion control DROP by default
(a stale setpoint is worthless; ``congestion_control="block"`` trades that for delivery).
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Callable, Sequence

import zenoh

from ..messages import ArmCommand, ArmState
from .arm_codec import (
    ArmCodecError,
    ArmCodecErrorReason,
    decode_arm_command,
    decode_arm_state,
    encode_arm_command,
    encode_arm_state,
)
from .base import (
    LinkError,
    LinkStats,
    sanitize_arm_command,
    sanitize_arm_state,
    seq_gap,
)
from .rx_queue import RxQueue

__all__ = [
    "DEFAULT_PLANT_ENDPOINT",
    "arm_cmd_key",
    "arm_state_key",
    "zenoh_config",
    "ZenohArmLink",
    "ZenohPlantArmLink",
]

DEFAULT_PLANT_ENDPOINT = "tcp/127.0.0.1:7447"
_NAME = re.compile(r"^[A-Za-z0-9_-]+$")
_ENDPOINT = re.compile(r"^[a-z0-9]+/\S+$")
_REASON_COUNTER = {
    ArmCodecErrorReason.BAD_MAGIC: "dropped_malformed",
    ArmCodecErrorReason.BAD_TYPE: "dropped_malformed",
    ArmCodecErrorReason.BAD_VALUE: "dropped_invalid",
    ArmCodecErrorReason.BAD_VERSION: "dropped_wrong_version",
    ArmCodecErrorReason.BAD_SIZE: "dropped_wrong_size",
    ArmCodecErrorReason.NONFINITE: "dropped_nonfinite",
}
_CONGESTION = {"drop": zenoh.CongestionControl.DROP, "block": zenoh.CongestionControl.BLOCK}


def _vehicle(name: str) -> str:
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f"vehicle name must match [A-Za-z0-9_-]+, got {name!r}")
    return name


def arm_cmd_key(vehicle_name: str) -> str:
    return f"uam/{_vehicle(vehicle_name)}/arm/cmd"


def arm_state_key(vehicle_name: str) -> str:
    return f"uam/{_vehicle(vehicle_name)}/arm/state"


def _endpoints(eps: Sequence[str], what: str) -> list[str]:
    if isinstance(eps, str):
        eps = [eps]
    out = []
    for e in eps:
        if not isinstance(e, str) or not _ENDPOINT.match(e):
            raise ValueError(f"{what} endpoint must look like 'tcp/127.0.0.1:7447', got {e!r}")
        out.append(e)
    return out


def zenoh_config(listen: Sequence[str] = (), connect: Sequence[str] = ()) -> zenoh.Config:
    """A peer-mode config with exactly these endpoints, multicast scouting and gossip off.

    An empty ``listen`` list means no listener at all (Zenoh's default would listen on
    every interface).
    """
    listen = _endpoints(listen, "listen")
    connect = _endpoints(connect, "connect")
    cfg = zenoh.Config()
    try:
        cfg.insert_json5("mode", json.dumps("peer"))
        cfg.insert_json5("listen/endpoints", json.dumps(listen))
        cfg.insert_json5("connect/endpoints", json.dumps(connect))
        cfg.insert_json5("scouting/multicast/enabled", "false")
        cfg.insert_json5("scouting/gossip/enabled", "false")
    except zenoh.ZError as exc:  # pragma: no cover - would mean an incompatible zenoh
        raise LinkError(f"zenoh rejected the configuration: {exc}") from None
    return cfg


class _ZenohEndpoint:
    """One side: a publisher, a subscriber feeding a bounded queue, counters."""

    def __init__(
        self,
        *,
        pub_key: str,
        sub_key: str,
        decode: Callable[[bytes], tuple],
        listen: Sequence[str],
        connect: Sequence[str],
        session: zenoh.Session | None,
        queue_len: int,
        congestion_control: str,
    ) -> None:
        if queue_len < 1:
            raise ValueError(f"queue_len must be >= 1, got {queue_len}")
        if congestion_control not in _CONGESTION:
            raise ValueError(f"congestion_control must be 'drop' or 'block', got {congestion_control!r}")
        self._decode = decode
        self._rx = RxQueue(int(queue_len))
        self._cond = self._rx.cond  # one lock guards the queue and the counters
        self._counters = self._rx.counters
        self._seq_out = 0
        self._last_seq_in: int | None = None
        if session is None:
            cfg = zenoh_config(listen, connect)
            try:
                session = zenoh.open(cfg)
            except zenoh.ZError as exc:
                raise LinkError(
                    f"cannot open zenoh session (listen={list(listen)}, connect={list(connect)}): {exc}"
                ) from None
            self._owns_session = True
        else:
            self._owns_session = False
        self._session = session
        try:
            self._pub = session.declare_publisher(
                pub_key,
                congestion_control=_CONGESTION[congestion_control],
                priority=zenoh.Priority.REAL_TIME,
                express=True,
            )
            self._sub = session.declare_subscriber(sub_key, self._on_sample)
        except zenoh.ZError as exc:
            if self._owns_session:
                session.close()
            raise LinkError(f"cannot declare zenoh publisher/subscriber: {exc}") from None
        self.pub_key = pub_key
        self.sub_key = sub_key

    # zenoh callback thread
    def _on_sample(self, sample: zenoh.Sample) -> None:
        c = self._counters
        try:
            if sample.kind != zenoh.SampleKind.PUT:
                with self._cond:
                    c.ignored += 1
                return
            seq, msg = self._decode(sample.payload.to_bytes())
        except ArmCodecError as exc:
            with self._cond:
                name = _REASON_COUNTER[exc.reason]
                setattr(c, name, getattr(c, name) + 1)
            return
        except Exception:  # never let a bad sample escape into zenoh's thread
            with self._cond:
                c.dropped_malformed += 1
            return
        rx = self._rx
        with rx.cond:
            if rx.closed:
                return
            c.lost += seq_gap(self._last_seq_in, seq, 1 << 32)
            self._last_seq_in = seq
            rx.put_locked(msg)

    def _publish(self, payload: bytes) -> bool:
        if self._rx.closed:
            raise LinkError("link is closed")
        try:
            self._pub.put(payload)
        except zenoh.ZError:
            with self._cond:
                self._counters.send_failed += 1
            return False
        with self._cond:
            self._counters.sent += 1
        return True

    def _next_seq(self) -> int:
        seq = self._seq_out
        self._seq_out = (seq + 1) & 0xFFFFFFFF
        return seq

    @property
    def connected(self) -> bool:
        """True while a subscriber on the other side matches our publisher."""
        if self._rx.closed:
            return False
        try:
            return bool(self._pub.matching_status.matching)
        except zenoh.ZError:
            return False

    def wait_connected(self, timeout_s: float) -> bool:
        """Wait until the other side subscribes to what we publish; False on timeout."""
        deadline = time.monotonic() + max(0.0, timeout_s)
        while not self.connected:
            if time.monotonic() >= deadline or self._rx.closed:
                return False
            time.sleep(0.005)
        return True

    @property
    def session(self) -> zenoh.Session:
        return self._session

    def stats(self) -> LinkStats:
        return self._counters.snapshot()

    def close(self) -> None:
        if self._rx.closed:
            return
        self._rx.close()
        for entity in (self._sub, self._pub):
            try:
                entity.undeclare()
            except zenoh.ZError:
                pass
        if self._owns_session:
            try:
                self._session.close()
            except zenoh.ZError:
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class ZenohArmLink(_ZenohEndpoint):
    """Controller side: publishes ``uam/<vehicle>/arm/cmd``, subscribes ``.../arm/state``.

    Args:
        vehicle_name: the ``<vehicle>`` chunk of the key expressions.
        listen, connect: endpoint lists (default: no listener, connect to the plant's
            ``tcp/127.0.0.1:7447``).
        session: an open session to use instead of opening one (not closed by us).
        queue_len: bound of the received-state queue.
        congestion_control: "drop" (default) or "block".
    """

    def __init__(
        self,
        vehicle_name: str,
        *,
        listen: Sequence[str] = (),
        connect: Sequence[str] = (DEFAULT_PLANT_ENDPOINT,),
        session: zenoh.Session | None = None,
        queue_len: int = 64,
        congestion_control: str = "drop",
    ) -> None:
        super().__init__(
            pub_key=arm_cmd_key(vehicle_name),
            sub_key=arm_state_key(vehicle_name),
            decode=decode_arm_state,
            listen=listen,
            connect=connect,
            session=session,
            queue_len=queue_len,
            congestion_control=congestion_control,
        )

    def poll(self, timeout_s: float = 0.0) -> list[ArmState]:
        """Arm states received since the last call (oldest first), waiting up to
        ``timeout_s`` for the first if none is queued. Never raises on bad input."""
        return self._rx.drain(timeout_s)

    def send_command(self, cmd: ArmCommand) -> bool:
        """Publish ``cmd``; raises :class:`LinkEncodeError`/ArmCodecError on invalid input."""
        cmd = sanitize_arm_command(cmd)
        return self._publish(encode_arm_command(cmd, self._next_seq()))


class ZenohPlantArmLink(_ZenohEndpoint):
    """Plant side: publishes ``uam/<vehicle>/arm/state``, subscribes ``.../arm/cmd``.

    Defaults: listen on ``tcp/127.0.0.1:7447``, connect nowhere. ``wait_command`` pops the
    oldest queued command, waiting on a condition up to ``timeout_s`` (lockstep).
    """

    def __init__(
        self,
        vehicle_name: str,
        *,
        listen: Sequence[str] = (DEFAULT_PLANT_ENDPOINT,),
        connect: Sequence[str] = (),
        session: zenoh.Session | None = None,
        queue_len: int = 64,
        congestion_control: str = "drop",
    ) -> None:
        super().__init__(
            pub_key=arm_state_key(vehicle_name),
            sub_key=arm_cmd_key(vehicle_name),
            decode=decode_arm_command,
            listen=listen,
            connect=connect,
            session=session,
            queue_len=queue_len,
            congestion_control=congestion_control,
        )

    def send_state(self, state: ArmState) -> bool:
        state = sanitize_arm_state(state)
        return self._publish(encode_arm_state(state, self._next_seq()))

    def poll_commands(self) -> list[ArmCommand]:
        return self._rx.drain(0.0)

    def wait_command(self, timeout_s: float) -> ArmCommand | None:
        return self._rx.pop(timeout_s)
