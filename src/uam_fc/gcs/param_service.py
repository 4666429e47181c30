"""The MAVLink parameter protocol (PARAM_REQUEST_LIST / _READ, PARAM_SET) over the link's ParamStore.

:class:`ParamService` answers reads from the :class:`~uam_fc.gcs.params.ParamStore`, sends
a requested list a few values per pass of the link thread (so a list request cannot delay
the streams), and applies PARAM_SET through the store's checks: an accepted value queues
the whole new ControllerParams for the control loop as a ``"params"``
:class:`~uam_fc.gcs.station.GcsRequest`; every PARAM_SET is answered with the value now in
force, to all peers, and a refusal with a STATUSTEXT saying why.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from .station import GcsRequest
from .udp_peers import Sender, UdpPeers

__all__ = ["ParamService"]

PARAMS_PER_PASS = 40  # PARAM_VALUEs of a list request sent per pass of the link thread


class ParamService:
    """See the module docstring. ``store``: the ParamStore (owned by the link thread);
    ``push``: queues a request for the control loop."""

    def __init__(
        self, store, peers: UdpPeers, counters: collections.Counter, push: Callable[[GcsRequest], bool]
    ) -> None:
        self.store = store
        self._peers = peers
        self._c = counters
        self._push = push
        self._queue: collections.deque = collections.deque()  # (endpoint, addr, index) to send

    def value(self, index: int):
        """PARAM_VALUE of parameter ``index``."""
        from .params import encode_value, wire_name

        st = self.store
        name = st.names()[index]
        ptype = st.ptype(name)
        mtype = mavlink.MAV_PARAM_TYPE_INT32 if ptype == "INT32" else mavlink.MAV_PARAM_TYPE_REAL32
        return mavlink.MAVLink_param_value_message(
            wire_name(name).encode("ascii"), encode_value(ptype, st.get(name)), mtype, st.count, index
        )

    def handle(self, sender: Sender, m) -> None:
        """A PARAM_* message addressed to us."""
        from .params import decode_value, parse_wire_name

        e, addr = sender.endpoint, sender.addr
        st = self.store
        t = m.get_type()
        if t == "PARAM_REQUEST_LIST":
            self._queue.extend((e, addr, i) for i in range(st.count))
            return
        if t == "PARAM_REQUEST_READ":
            if m.param_index >= 0:
                if m.param_index >= st.count:
                    self._c["param_unknown"] += 1
                    return
                self._peers.reply(sender, self.value(m.param_index))
                return
            try:
                name = parse_wire_name(m.param_id)
                idx = st.index(name)
            except (ValueError, KeyError):
                self._c["param_unknown"] += 1
                return
            self._peers.reply(sender, self.value(idx))
            return
        if t == "PARAM_SET":
            try:
                name = parse_wire_name(m.param_id)
                idx = st.index(name)
            except (ValueError, KeyError):
                self._c["param_unknown"] += 1
                self._peers.statustext(f"PARAM_SET: unknown parameter {m.param_id!r}", "warning", only=sender)
                return
            ptype = st.ptype(name)
            want = mavlink.MAV_PARAM_TYPE_INT32 if ptype == "INT32" else mavlink.MAV_PARAM_TYPE_REAL32
            msg = None
            if m.param_type != want:
                msg = f"{name}: type {m.param_type} sent, the parameter is {ptype}"
            else:
                value = decode_value(ptype, m.param_value)
                if ptype == "FLOAT" and math.isfinite(value):  # the float32's shortest decimal: 0.3, not 0.30000001
                    value = float(np.format_float_positional(np.float32(value), unique=True, trim="0"))
                ok, msg = st.set(name, value)
                if ok:
                    msg = None
                    self._push(GcsRequest("params", st.controller_params(), name))
            # Counted first (a client that saw the echo reads the counter), then the value now
            # in force (the old one on refusal) goes to the sender and all, then why.
            self._c["param_refused" if msg is not None else "param_set"] += 1
            self._peers.broadcast(self.value(idx))
            if msg is not None:
                self._peers.statustext(f"Parameter refused: {msg}", "warning", only=sender)
            return
        self._c["rx_ignored"] += 1

    def send_queued(self) -> None:
        """The next values of the list requests."""
        for _ in range(min(len(self._queue), PARAMS_PER_PASS)):
            e, addr, i = self._queue.popleft()
            self._peers.send_one(e, addr, self.value(i))
