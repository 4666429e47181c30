"""Plant side of the MAVLink 2 vehicle link over TCP, PX4 SITL style (wire format:
``docs/links.md``).

:class:`MavlinkPlantVehicleLink` listens for the controller
(:mod:`~uam_fc.hal.mavlink_vehicle`), sends :class:`~uam_fc.messages.VehicleState` as
``ODOMETRY`` and :class:`~uam_fc.messages.ImuSample` as ``HIL_SENSOR``, and queues the
``HIL_ACTUATOR_CONTROLS`` it receives as :class:`~uam_fc.messages.ActuatorCommand`. The
field, unit and frame conversions are :mod:`~uam_fc.hal.mavlink_codec`'s; what both
sides share is :class:`~uam_fc.hal.mavlink_endpoint.MavlinkEndpoint`.
"""

from __future__ import annotations

import socket
import time
from collections import deque

from ..messages import ActuatorCommand, ImuSample, VehicleState
from . import mavlink_codec as _codec
from .base import LinkError
from .mavlink_endpoint import DEFAULT_HOST, DEFAULT_PORT, FC_SYSID, PLANT_COMPID, PLANT_SYSID, MavlinkEndpoint
from .tcp_stream import configure_socket, wait_io
from .tlog import TlogWriter

__all__ = ["MavlinkPlantVehicleLink"]

_MSG_HIL_ACTUATOR_CONTROLS = _codec.HIL_ACTUATOR_CONTROLS.msgid  # 93
_HIL_SENSOR, _ODOMETRY = _codec.HIL_SENSOR, _codec.ODOMETRY
_NONFINITE, _INVALID = _codec.Reject.NONFINITE, _codec.Reject.INVALID
# bound once: called per frame
_command_from_hil_actuator_controls = _codec.command_from_hil_actuator_controls
_lockstep_flag = _codec.lockstep_flag
_odometry_values = _codec.odometry_values
_hil_sensor_values = _codec.hil_sensor_values


class MavlinkPlantVehicleLink(MavlinkEndpoint):
    """Plant side: listens for the controller, sends ODOMETRY and HIL_SENSOR, receives
    HIL_ACTUATOR_CONTROLS.

    Args:
        host, port: listen address (default 127.0.0.1:4560; port 0 picks a free port, see
            :attr:`port`). Binding fails with :class:`LinkError`.
        sysid, compid: our identity (default 1 / 200, PX4 SITL's simulator).
        fc_sysid: actuator frames from any other system id are dropped (default 1).
        tlog_path: optional .tlog of every frame received and sent.
        queue_len: bound of the received-command queue (oldest dropped and counted).

    A new connection replaces the current one, so a restarted controller is served at
    once. Sending while no controller is connected returns False and counts
    ``send_failed``.
    """

    def __init__(
        self,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        *,
        sysid: int = PLANT_SYSID,
        compid: int = PLANT_COMPID,
        fc_sysid: int = FC_SYSID,
        tlog_path=None,
        queue_len: int = 256,
        max_read_bytes: int = 1 << 16,
        tx_buffer_bytes: int = 1 << 20,
    ) -> None:
        if queue_len < 1:
            raise ValueError(f"queue_len must be >= 1, got {queue_len}")
        super().__init__(
            sysid=sysid,
            compid=compid,
            peer_sysid=fc_sysid,
            tlog_path=None,
            max_read_bytes=max_read_bytes,
            tx_buffer_bytes=tx_buffer_bytes,
        )
        try:
            info = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
            lst = socket.socket(info[0], socket.SOCK_STREAM)
            try:
                lst.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                lst.bind(info[4])
                lst.listen(4)
                lst.setblocking(False)
            except OSError:
                lst.close()
                raise
        except (OSError, UnicodeError) as exc:
            raise LinkError(f"cannot listen on {host}:{port}: {exc}") from None
        self._listener = lst
        if tlog_path is not None:
            self._tlog = TlogWriter(tlog_path)
        self._pending: deque[ActuatorCommand] = deque()
        self._queue_len = int(queue_len)
        self._peer_lockstep: bool | None = None
        self._reset_counter = 0

    @property
    def port(self) -> int:
        """The bound TCP port (useful with ``port=0``)."""
        return self._listener.getsockname()[1]

    @property
    def peer_lockstep(self) -> bool | None:
        """Lockstep flag of the last HIL_ACTUATOR_CONTROLS received (None before any)."""
        return self._peer_lockstep

    def notify_reset(self) -> None:
        """Increment ODOMETRY's ``reset_counter``: call after teleporting the vehicle."""
        self._reset_counter = (self._reset_counter + 1) % 256

    def _accept(self) -> None:
        while True:
            try:
                sock, _ = self._listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            try:
                configure_socket(sock)
            except OSError:  # the peer is already gone
                sock.close()
                continue
            self._attach(sock)

    def _extra_poll_fds(self) -> tuple[int, ...]:
        return (self._listener.fileno(),)  # a new controller replaces the current one

    def _service(self, wait_s: float) -> None:
        lfd = self._listener.fileno()
        s = self._stream
        if s is None:
            r, w = wait_io((self._listener,), (), wait_s)
        else:
            r, w = s.wait(wait_s)
        if lfd in r:
            self._accept()
            if self._stream is not s:
                return  # new peer: read it on the next round
        for msg in self._pump_stream(r, w):
            try:
                self._convert(msg)
            except Exception:  # a field pymavlink decoded into something unusable
                self._counters.dropped_malformed += 1

    def _convert(self, msg) -> None:
        c = self._counters
        if msg.get_msgId() != _MSG_HIL_ACTUATOR_CONTROLS:
            c.ignored += 1
            return
        cmd = _command_from_hil_actuator_controls(msg.values)
        if cmd is _NONFINITE:
            c.dropped_nonfinite += 1
            return
        if cmd is _INVALID:
            c.dropped_invalid += 1
            return
        self._peer_lockstep = _lockstep_flag(msg.values)
        c.accept(cmd.t_s)
        if len(self._pending) >= self._queue_len:
            self._pending.popleft()
            c.dropped_overflow += 1
        self._pending.append(cmd)

    # -- PlantVehicleLink API
    def wait_connected(self, timeout_s: float) -> bool:
        """Wait until a controller is connected (True) or ``timeout_s`` passed (False)."""
        deadline = time.monotonic() + max(0.0, timeout_s)
        while self._stream is None and not self._closed:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                return False
            self._service(remaining)
        return self._stream is not None

    def poll_actuators(self) -> list[ActuatorCommand]:
        if self._closed:
            return []
        self._service(0.0)
        out = list(self._pending)
        self._pending.clear()
        return out

    def wait_actuators(self, timeout_s: float) -> ActuatorCommand | None:
        """The next command in arrival order, waiting up to ``timeout_s``; None on timeout."""
        if self._closed:
            return None
        timeout_s = max(0.0, timeout_s)
        deadline = time.monotonic() + timeout_s
        wait = timeout_s  # poll returns at once when data is there already
        while True:
            if self._pending:
                return self._pending.popleft()
            self._service(wait)
            if self._pending:
                return self._pending.popleft()
            wait = deadline - time.monotonic()
            if wait <= 0.0:
                return None

    def send_state(self, state: VehicleState) -> bool:
        """Send ``state`` as ODOMETRY (velocity rotated into body FRD, covariances unknown)."""
        if self._closed:
            raise LinkError("link is closed")
        return self._send_state_frame(self._pack(_ODOMETRY, _odometry_values(state, self._reset_counter)))

    def send_imu(self, imu: ImuSample) -> bool:
        """Send ``imu`` as HIL_SENSOR (accelerometer and gyro; mag/baro zero, bits clear)."""
        if self._closed:
            raise LinkError("link is closed")
        return self._send_state_frame(self._pack(_HIL_SENSOR, _hil_sensor_values(imu)))

    def _send_state_frame(self, frame: bytes) -> bool:
        if self._stream is None:
            self._service(0.0)  # pick up a controller that connected meanwhile
        return self._send_frame(frame)

    def close(self) -> None:
        super().close()
        try:
            self._listener.close()
        except OSError:
            pass
