"""Controller side of the MAVLink 2 vehicle link over TCP, PX4 SITL style (wire format:
``docs/links.md``).

:class:`MavlinkVehicleLink` connects to the plant (:mod:`~uam_fc.hal.mavlink_plant`),
reconnecting with bounded exponential backoff, turns ``HIL_SENSOR`` and ``ODOMETRY`` into
:class:`~uam_fc.messages.ImuSample` and :class:`~uam_fc.messages.VehicleState`, and sends
:class:`~uam_fc.messages.ActuatorCommand` as ``HIL_ACTUATOR_CONTROLS``. The field, unit
and frame conversions are :mod:`~uam_fc.hal.mavlink_codec`'s; what both sides share is
:class:`~uam_fc.hal.mavlink_endpoint.MavlinkEndpoint`.
"""

from __future__ import annotations

import errno
import socket
import time

from ..messages import ActuatorCommand
from . import mavlink_codec as _codec
from .base import LinkError, VehicleMessage
from .mavlink_endpoint import DEFAULT_HOST, DEFAULT_PORT, FC_COMPID, FC_SYSID, PLANT_SYSID, MavlinkEndpoint
from .tcp_stream import configure_socket, wait_io

__all__ = ["MavlinkVehicleLink"]

_MSG_HIL_SENSOR = _codec.HIL_SENSOR.msgid  # 107
_MSG_ODOMETRY = _codec.ODOMETRY.msgid  # 331
_HIL_ACT = _codec.HIL_ACTUATOR_CONTROLS
_NONFINITE, _INVALID = _codec.Reject.NONFINITE, _codec.Reject.INVALID
# bound once: called per frame
_imu_from_hil_sensor = _codec.imu_from_hil_sensor
_state_from_odometry = _codec.state_from_odometry
_hil_actuator_controls_values = _codec.hil_actuator_controls_values
_ODOMETRY_RESET_COUNTER = _codec.ODOMETRY_RESET_COUNTER


class MavlinkVehicleLink(MavlinkEndpoint):
    """Controller side: connects to the plant, yields VehicleState/ImuSample, sends motors.

    Args:
        host, port: the plant's listening address (default 127.0.0.1:4560).
        sysid, compid: our MAVLink identity (default 1 / 1, MAV_COMP_ID_AUTOPILOT1).
        plant_sysid: frames from any other system id are dropped (default 1).
        lockstep: set ``HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP`` in every command.
        tlog_path: if given, every received and sent frame is written there (.tlog).
        backoff_initial_s, backoff_max_s: reconnect delays, doubling after each failure.
        connect_timeout_s: give up a pending connect after this long.
        max_read_bytes: at most this much is read per :meth:`poll` (bounds a tick; the
            rest waits in the kernel).

    Connection attempts and reads happen inside :meth:`poll` and :meth:`send_actuators`,
    never blocking longer than the ``timeout_s`` given to :meth:`poll`.
    """

    def __init__(
        self,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        *,
        sysid: int = FC_SYSID,
        compid: int = FC_COMPID,
        plant_sysid: int = PLANT_SYSID,
        lockstep: bool = True,
        tlog_path=None,
        backoff_initial_s: float = 0.05,
        backoff_max_s: float = 1.0,
        connect_timeout_s: float = 1.0,
        max_read_bytes: int = 1 << 16,
        tx_buffer_bytes: int = 1 << 16,
    ) -> None:
        if not (0 < backoff_initial_s <= backoff_max_s):
            raise ValueError("need 0 < backoff_initial_s <= backoff_max_s")
        try:
            info = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
        except (OSError, UnicodeError) as exc:
            raise LinkError(f"cannot resolve {host}:{port}: {exc}") from None
        super().__init__(
            sysid=sysid,
            compid=compid,
            peer_sysid=plant_sysid,
            tlog_path=tlog_path,
            max_read_bytes=max_read_bytes,
            tx_buffer_bytes=tx_buffer_bytes,
        )
        self._family, self._addr = info[0], info[4]
        self._flags = _codec.actuator_flags(lockstep)
        self._backoff0 = float(backoff_initial_s)
        self._backoff_max = float(backoff_max_s)
        self._backoff = self._backoff0
        self._connect_timeout = float(connect_timeout_s)
        self._pending_sock: socket.socket | None = None
        self._pending_since = 0.0
        self._next_attempt = 0.0
        self._reset_counter: int | None = None

    @property
    def address(self) -> tuple:
        return self._addr

    @property
    def reset_counter(self) -> int | None:
        """Last ODOMETRY ``reset_counter`` seen (None before the first): a change means the
        plant reset its state and estimators should reset too."""
        return self._reset_counter

    # -- connection state machine
    def _start_connect(self, now: float) -> None:
        try:
            sock = socket.socket(self._family, socket.SOCK_STREAM)
        except OSError:  # out of descriptors: try again later
            self._schedule_retry(now)
            return
        try:
            configure_socket(sock)
            err = sock.connect_ex(self._addr)
        except OSError as exc:
            err = exc.errno or errno.ECONNREFUSED
        if err == 0:
            self._connected(sock)
        elif err in (errno.EINPROGRESS, errno.EWOULDBLOCK, errno.EALREADY, errno.EAGAIN):
            self._pending_sock = sock
            self._pending_since = now
        else:
            sock.close()
            self._schedule_retry(now)

    def _schedule_retry(self, now: float) -> None:
        self._next_attempt = now + self._backoff
        self._backoff = min(2.0 * self._backoff, self._backoff_max)

    def _connected(self, sock: socket.socket) -> None:
        self._pending_sock = None
        self._backoff = self._backoff0
        self._attach(sock)

    def _on_disconnect(self) -> None:
        was = self._stream is not None
        super()._on_disconnect()
        if was:
            self._next_attempt = time.monotonic() + self._backoff0

    def close(self) -> None:
        if self._pending_sock is not None:
            self._pending_sock.close()
            self._pending_sock = None
        super().close()

    def _service(self, wait_s: float) -> list:
        """One round of I/O, waiting at most ``wait_s``; returns accepted MAVLink messages."""
        now = time.monotonic()
        if self._stream is None and self._pending_sock is None:
            if now < self._next_attempt:
                if wait_s > 0.0:
                    time.sleep(min(wait_s, self._next_attempt - now))
                return []
            self._start_connect(now)
            return []
        if self._pending_sock is not None:
            sock = self._pending_sock
            _, w = wait_io((), (sock,), wait_s)
            if sock.fileno() in w:
                err = sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
                if err == 0:
                    self._connected(sock)
                    return []
                sock.close()
                self._pending_sock = None
                self._schedule_retry(time.monotonic())
            elif time.monotonic() - self._pending_since > self._connect_timeout:
                sock.close()
                self._pending_sock = None
                self._schedule_retry(time.monotonic())
            return []
        r, w = self._stream.wait(wait_s)
        return self._pump_stream(r, w)

    # -- VehicleLink API
    def poll(self, timeout_s: float = 0.0) -> list[VehicleMessage]:
        """VehicleState / ImuSample received since the last call, in arrival order.

        Waits up to ``timeout_s`` for the first message if none is ready; also drives
        (re)connection. Never raises on bad input: it is dropped and counted.
        """
        if self._closed:
            return []
        timeout_s = max(0.0, timeout_s)
        deadline = time.monotonic() + timeout_s
        out: list[VehicleMessage] = []
        wait = timeout_s  # poll returns at once when data is there already
        while True:
            for msg in self._service(wait):
                try:
                    m = self._convert(msg)
                except Exception:  # a field pymavlink decoded into something unusable
                    self._counters.dropped_malformed += 1
                    continue
                if m is not None:
                    out.append(m)
            remaining = deadline - time.monotonic()
            if out or remaining <= 0.0:
                return out
            wait = remaining

    def _convert(self, msg) -> VehicleMessage | None:
        c = self._counters
        mid = msg.get_msgId()
        if mid == _MSG_HIL_SENSOR:
            m = _imu_from_hil_sensor(msg.values)
        elif mid == _MSG_ODOMETRY:
            m = _state_from_odometry(msg.values)
        else:
            c.ignored += 1
            return None
        if m is _NONFINITE:
            c.dropped_nonfinite += 1
            return None
        if m is _INVALID:
            c.dropped_invalid += 1
            return None
        if mid == _MSG_ODOMETRY:
            self._reset_counter = msg.values[_ODOMETRY_RESET_COUNTER]
        c.accept(m.t_s)
        return m

    def send_actuators(self, cmd: ActuatorCommand) -> bool:
        """Send ``cmd`` as HIL_ACTUATOR_CONTROLS; False (counted) if not connected.

        Raises :class:`LinkEncodeError` for non-finite motors, motors outside [0, 1] or a
        negative time: those are bugs of the caller, not link noise.
        """
        if self._closed:
            raise LinkError("link is closed")
        frame = self._pack(_HIL_ACT, _hil_actuator_controls_values(cmd, self._flags))
        if self._stream is None:
            self._service(0.0)  # a send is also a chance to (re)connect
        return self._send_frame(frame)
