"""The arm from a ground station (raw pymavlink, idle SITL vehicle): MAV_CMD_USER_1 moves the
end effector, and the NAMED_VALUE_FLOAT arm telemetry (joint angles, EE position) shows it."""

from __future__ import annotations

import math
import time

import pytest
from pymavlink import mavutil

from helpers import accepted, command, disarmed, fc_summary, free_udp_port, idle_sitl, landing_overlay, recv

pytestmark = pytest.mark.wallclock  # a real-time SITL vehicle flown from a ground station over loopback UDP

MAV = mavutil.mavlink
TOOL = MAV.MAV_CMD_USER_1


def _drain(m) -> None:
    while m.recv_match(blocking=False) is not None:
        pass


def _arm_values(m, timeout=3.0) -> dict:
    """Fresh values of each arm NAMED_VALUE_FLOAT (what was queued before is dropped first)."""
    _drain(m)
    vals: dict = {}
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end and len(vals) < 9:
        msg = m.recv_match(type="NAMED_VALUE_FLOAT", blocking=True, timeout=0.5)
        if msg is not None:
            vals[msg.name] = msg.value
    return vals


def test_tool_target_command_moves_the_end_effector_and_telemetry_shows_it(tmp_path):
    port = free_udp_port()
    with idle_sitl(tmp_path, [f"udp://127.0.0.1:{port}?bind=127.0.0.1:0"], landing_overlay(tmp_path)):
        m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
        try:
            assert m.wait_heartbeat(timeout=30), f"no HEARTBEAT from the vehicle on udpin:127.0.0.1:{port} in 30 s"
            st = recv(
                m, "SYS_STATUS", 15.0, lambda s: s.onboard_control_sensors_health & MAV.MAV_SYS_STATUS_PREARM_CHECK
            )
            assert st is not None, f"not armable within 15 s: last SYS_STATUS {m.messages.get('SYS_STATUS')}"
            hang = _arm_values(m)
            assert set(hang) == {
                "ARM_Q1",
                "ARM_Q2",
                "ARM_Q3",
                "EE_N",
                "EE_E",
                "EE_D",
                "F_CONTACT",
                "YAW_HR",
                "GUARD",
            }, hang
            # bad arguments: refused at once, never silence
            for bad in ((2, 0, 0, 0, 0.2, 0.0, 0.25), (0, 0, 0, 0, 0.2, 0.0, math.nan)):
                ack = command(m, TOOL, *bad)
                assert ack is not None and ack.result == MAV.MAV_RESULT_DENIED, (bad, ack)
            accepted(m, MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            accepted(m, MAV.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 488.0 + 1.5)
            up = recv(m, "LOCAL_POSITION_NED", 15.0, lambda p: p.z < -1.45)
            assert up is not None, f"take-off to 1.5 m stalled: {m.messages.get('LOCAL_POSITION_NED')}"
            # reach 0.2 m forward of the CoM (as mission 1's arm move), body frame, 0.15 m/s
            accepted(m, TOOL, 0, 0.15, 0, 0, 0.2, 0.0, 0.25)
            time.sleep(3.5)  # 1.875 d / v = 2.0 s of min-jerk move, then settling
            reach = _arm_values(m)
            pos = recv(m, "LOCAL_POSITION_NED", 2.0)  # read right after: the same moment within 0.1 s
            assert pos is not None and {"EE_N", "EE_D"} <= set(reach), (reach, pos)
            # the end effector is 0.2 m ahead of the vehicle (yaw 0: north) and 0.25 m below its CoM
            assert abs(reach["EE_N"] - pos.x - 0.2) < 0.02, (reach, pos)
            assert abs(reach["EE_D"] - pos.z - 0.25) < 0.02, (reach, pos)
            assert abs(reach["ARM_Q2"] - hang["ARM_Q2"]) > 0.3 or abs(reach["ARM_Q3"] - hang["ARM_Q3"]) > 0.3, (
                hang,
                reach,
            )
            assert abs(reach["F_CONTACT"]) < 0.5, reach  # nothing touched
            accepted(m, MAV.MAV_CMD_NAV_LAND)
            assert disarmed(m, 30.0), f"not landed and disarmed in 30 s: {m.messages.get('LOCAL_POSITION_NED')}"
        finally:
            m.close()
    s = fc_summary(tmp_path)
    assert s["exit_code"] == 0, s["reason"]
