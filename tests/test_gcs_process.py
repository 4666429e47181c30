"""GcsProcess: the link in a child process, the control-side API over the socket pair."""

from __future__ import annotations

import os
import signal
import socket
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from uam_fc.commander import ArmRequest, Reply, Result
from uam_fc.control.params import load_controller
from uam_fc.gcs.config import gcs_config_from_dict
from uam_fc.gcs.process import GcsProcess
from uam_fc.gcs.station import GroundStation

from helpers import snapshot, wait_for

pytestmark = pytest.mark.wallclock  # a child process that must be up within its start timeout

CP = load_controller()


def _recv(sock, parser, kind, timeout=5.0):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        sock.settimeout(max(0.01, t_end - time.monotonic()))
        try:
            data, addr = sock.recvfrom(65536)
        except TimeoutError:
            break
        for m in parser.parse_buffer(data) or []:
            if m.get_type() == kind:
                return m, addr
    return None, None


@pytest.fixture
def gcs_socket():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    yield s
    s.close()


def test_commands_round_trip_through_the_child_and_its_death_does_not_hurt_the_loop(gcs_socket):
    port = gcs_socket.getsockname()[1]
    cfg = gcs_config_from_dict({"endpoints": [f"udp://127.0.0.1:{port}?bind=127.0.0.1:0"]})
    gp = GcsProcess(cfg, CP)
    assert isinstance(gp, GroundStation)
    gp.start()
    try:
        parser = mavlink.MAVLink(None)
        enc = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        gp.publish(snapshot(t_s=1.0))
        hb, vehicle = _recv(gcs_socket, parser, "HEARTBEAT")
        assert hb is not None and hb.autopilot == mavlink.MAV_AUTOPILOT_PX4
        # a command reaches the control side with an integer token; the reply becomes the ACK
        gcs_socket.sendto(
            enc.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0).pack(enc),
            vehicle,
        )
        reqs = wait_for(lambda: gp.take_requests(), 5.0)
        assert reqs is not None and reqs[0].kind == "command" and reqs[0].payload == ArmRequest()
        assert isinstance(reqs[0].token, int)
        gp.reply(reqs[0].token, Reply(Result.DENIED, "pre-arm check failed: test"))
        ack, _ = _recv(gcs_socket, parser, "COMMAND_ACK")
        assert ack is not None and ack.result == mavlink.MAV_RESULT_DENIED
        assert ack.target_system == 255 and ack.target_component == 190
        # offboard setpoints arrive as the newest one
        mask = sum(
            getattr(mavlink, f"POSITION_TARGET_TYPEMASK_{a}_IGNORE")  # position only
            for a in ("VX", "VY", "VZ", "AX", "AY", "AZ", "YAW", "YAW_RATE")
        )
        gcs_socket.sendto(
            enc.set_position_target_local_ned_encode(
                0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, mask, 1.0, 2.0, -3.0, 0, 0, 0, 0, 0, 0, 0, 0
            ).pack(enc),
            vehicle,
        )
        wait_for(lambda: gp.take_requests() is not None and gp.offboard is not None, 5.0)
        assert gp.offboard is not None and gp.offboard[0].p_ned == pytest.approx((1.0, 2.0, -3.0))
        assert wait_for(lambda: gp.stats().get("rx_frames", 0) >= 2, 5.0), gp.stats()
        # the child dies: the control side keeps working, says so, raises nothing
        os.kill(gp.pid, signal.SIGKILL)
        assert wait_for(lambda: not gp.alive, 5.0), "the child outlived SIGKILL by 5 s"
        for i in range(200):
            gp.publish(snapshot(t_s=2.0 + i * 0.01))
            assert gp.take_requests() == []
        st = gp.stats()
        assert st["process_alive"] is False
    finally:
        gp.close()


def test_a_child_that_cannot_bind_fails_start_with_the_reason(gcs_socket):
    # udpin on an address that is taken: the child reports the error, start() raises OSError
    port = gcs_socket.getsockname()[1]
    cfg = gcs_config_from_dict({"endpoints": [f"udpin://127.0.0.1:{port}"]})
    gp = GcsProcess(cfg, CP)
    with pytest.raises(OSError, match="ground-station link"):
        gp.start()
    gp.close()
