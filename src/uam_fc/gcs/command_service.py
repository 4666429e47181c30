"""COMMAND_LONG / COMMAND_INT: what the link answers itself, what it queues for the control loop.

:class:`CommandService` turns a command into a commander request
(:func:`uam_fc.gcs.commands.translate`) and queues it as a ``"command"``
:class:`~uam_fc.gcs.station.GcsRequest` whose token (a :class:`CommandToken`) brings the
loop's :class:`~uam_fc.commander.Reply` back to :meth:`CommandService.answer`, which sends
the COMMAND_ACK. Bad arguments, unknown commands and a full queue are acked at once. The
commands of :data:`~uam_fc.gcs.commands.LINK_COMMANDS` never reach the loop: message
intervals (the endpoint's stream schedule), REQUEST_MESSAGE, AUTOPILOT_VERSION, HOME_POSITION
and PREFLIGHT_STORAGE (the parameter overlay file) are answered here.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from ..commander_types import Reply
from .commands import LINK_COMMANDS, mav_result, translate
from .config import GcsConfig
from .station import GcsRequest
from .telemetry import STREAMED, Snapshot, build, heartbeat
from .udp_peers import Sender, UdpPeers

__all__ = ["VERSION", "MAX_STREAM_HZ", "CommandToken", "CommandService"]

VERSION = (0, 2, 0)
MAX_STREAM_HZ = 100.0  # SET_MESSAGE_INTERVAL faster than this is served at this rate
_MSG_IDS = {name: getattr(mavlink, f"MAVLINK_MSG_ID_{name}") for name in STREAMED}
_CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)


@dataclass(frozen=True, slots=True)
class CommandToken:
    """The token of a ``"command"`` request: who to ack, and the command id."""

    sender: Sender
    command: int


class CommandService:
    """See the module docstring. ``params``: the link's ParamStore (PREFLIGHT_STORAGE saves
    it); ``push``: queues a request for the loop, False when the queue is full;
    ``snapshot``: the newest Snapshot or None; ``clock``: wall clock (s) of the stream schedule."""

    def __init__(
        self,
        cfg: GcsConfig,
        peers: UdpPeers,
        counters: collections.Counter,
        *,
        params,
        push: Callable[[GcsRequest], bool],
        snapshot: Callable[[], Snapshot | None],
        clock: Callable[[], float],
    ) -> None:
        self.cfg = cfg
        self._peers = peers
        self._c = counters
        self._params = params
        self._push = push
        self._snapshot = snapshot
        self._clock = clock

    def answer(self, token: CommandToken, reply: Reply) -> None:
        """The control loop's reply to a queued command: its COMMAND_ACK (and why, if refused)."""
        self.ack(token.sender, token.command, mav_result(reply.result), reply.text)

    def ack(self, to: Sender, command: int, result: int, text: str = "") -> None:
        self._peers.reply(to, mavlink.MAVLink_command_ack_message(command, result, 0, 0, to.sysid, to.compid))
        self._c[f"ack_{result}"] += 1
        if text and result != mavlink.MAV_RESULT_ACCEPTED:
            self._peers.statustext(text, "warning" if result == mavlink.MAV_RESULT_UNSUPPORTED else "critical", only=to)

    def handle(self, sender: Sender, m) -> None:
        """A COMMAND_LONG or COMMAND_INT addressed to us."""
        cmd = int(m.command)
        if m.get_type() == "COMMAND_INT":
            x, y = (
                (m.x * 1e-7, m.y * 1e-7)
                if m.frame
                in (
                    mavlink.MAV_FRAME_GLOBAL,
                    mavlink.MAV_FRAME_GLOBAL_INT,
                    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                )
                else (m.x, m.y)
            )
            p = (m.param1, m.param2, m.param3, m.param4, float(x), float(y), m.z)
        else:
            p = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        p = tuple(float(v) for v in p)
        if cmd in LINK_COMMANDS:
            self._link_command(sender, cmd, p)
            return
        req = translate(cmd, p, self.cfg.home.alt_m)
        if isinstance(req, tuple):
            self.ack(sender, cmd, req[0], req[1])
            return
        if not self._push(GcsRequest("command", req, CommandToken(sender, cmd))):
            self.ack(sender, cmd, mavlink.MAV_RESULT_TEMPORARILY_REJECTED, "command queue full")

    def _link_command(self, sender: Sender, cmd: int, p: tuple) -> None:
        e = sender.endpoint  # its stream schedule is what the message-interval commands change
        ok, bad, unsup = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_UNSUPPORTED
        if cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self.ack(sender, cmd, ok)
            self._peers.reply(sender, self._autopilot_version())
            return
        if cmd in (
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
            mavlink.MAV_CMD_GET_MESSAGE_INTERVAL,
            mavlink.MAV_CMD_REQUEST_MESSAGE,
        ):
            if not math.isfinite(p[0]):
                self.ack(sender, cmd, bad, "message id must be finite")
                return
            msg_id = int(p[0])
            name = next((n for n, i in _MSG_IDS.items() if i == msg_id), None)
            if cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
                if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
                    self.ack(sender, cmd, ok)
                    self._peers.reply(sender, self._autopilot_version())
                    return
                if msg_id == getattr(
                    mavlink, "MAVLINK_MSG_ID_PROTOCOL_VERSION", None
                ):  # not in pymavlink 2.4.50 common
                    self.ack(sender, cmd, ok)
                    self._peers.reply(
                        sender, mavlink.MAVLink_protocol_version_message(200, 100, 200, b"\0" * 8, b"\0" * 8)
                    )
                    return
                if name is None:
                    self.ack(sender, cmd, unsup, f"REQUEST_MESSAGE: message {msg_id} not available")
                    return
                snap = self._snapshot()
                msgs = (
                    build(name, snap, self.cfg.home)
                    if snap is not None
                    else ([heartbeat(None)] if name == "HEARTBEAT" else [])
                )
                self.ack(sender, cmd, ok if msgs else mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
                for m in msgs:
                    self._peers.reply(sender, m)
                return
            if name is None:
                self.ack(sender, cmd, unsup, f"message {msg_id} is not streamed")
                return
            if cmd == mavlink.MAV_CMD_GET_MESSAGE_INTERVAL:
                per = e.period[name]
                self.ack(sender, cmd, ok)
                us = min(int(per * 1e6), 2**31 - 1) if per > 0 else -1
                self._peers.reply(sender, mavlink.MAVLink_message_interval_message(msg_id, us))
                return
            interval = p[1]
            if not math.isfinite(interval) or interval < -1:
                self.ack(sender, cmd, bad, f"SET_MESSAGE_INTERVAL: interval {interval!r} us invalid")
                return
            if interval == -1:
                e.period[name] = 0.0
            elif interval == 0:
                r = self.cfg.stream_rates_hz.get(name, 0.0)
                e.period[name] = 1.0 / r if r > 0 else 0.0
            else:
                # at most MAX_STREAM_HZ, at least one per hour: a hostile request cannot make us flood
                e.period[name] = min(max(interval * 1e-6, 1.0 / MAX_STREAM_HZ), 3600.0)
            e.due[name] = self._clock()
            self.ack(sender, cmd, ok)
            return
        if cmd == mavlink.MAV_CMD_GET_HOME_POSITION:
            snap = self._snapshot()
            msgs = build("HOME_POSITION", snap, self.cfg.home) if snap is not None else []
            self.ack(sender, cmd, ok if msgs else mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
            for m in msgs:
                self._peers.reply(sender, m)
            return
        if cmd == mavlink.MAV_CMD_PREFLIGHT_STORAGE:
            action = int(p[0]) if math.isfinite(p[0]) else -1
            if action == 0:
                self.ack(sender, cmd, ok)  # read: the values are already those of the files
            elif action == 1:
                if self.cfg.params_overlay is None:
                    self.ack(sender, cmd, bad, "no params_overlay file configured")
                    return
                try:
                    from .params import save_overlay

                    save_overlay(self._params, self.cfg.params_overlay)
                except OSError as exc:
                    self.ack(sender, cmd, mavlink.MAV_RESULT_FAILED, f"saving parameters failed: {exc}")
                    return
                self.ack(sender, cmd, ok)
                self._peers.statustext(f"Parameters saved to {self.cfg.params_overlay}", "info")
            else:
                self.ack(sender, cmd, bad, f"PREFLIGHT_STORAGE param1 {p[0]!r}: 0 (read) or 1 (write)")
            return
        self.ack(sender, cmd, unsup)

    def _autopilot_version(self):
        v = (VERSION[0] << 24) | (VERSION[1] << 16) | (VERSION[2] << 8) | mavlink.FIRMWARE_VERSION_TYPE_OFFICIAL
        return mavlink.MAVLink_autopilot_version_message(
            _CAPABILITIES, v, v, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0x7541_4D00 | self.cfg.system_id, [0] * 18
        )
