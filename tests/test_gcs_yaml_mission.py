"""A YAML mission loaded at start-up (``uam-sitl MISSION --wait-for-gcs``) is started from a
ground station (raw pymavlink): it waits disarmed, then arm + MISSION_START fly it."""

from __future__ import annotations

import pytest
from pymavlink import mavutil

from helpers import REPO, accepted, disarmed, fc_summary, free_udp_port, idle_sitl, landing_overlay, recv

pytestmark = pytest.mark.wallclock  # a real-time SITL vehicle flown from a ground station over loopback UDP

MAV = mavutil.mavlink


def test_yaml_mission_waits_then_flies_when_started_from_the_ground_station(tmp_path):
    port = free_udp_port()
    mission = REPO / "config" / "missions" / "mission1.yaml"
    with idle_sitl(
        tmp_path, [f"udp://127.0.0.1:{port}?bind=127.0.0.1:0"], landing_overlay(tmp_path, rtl_alt=1.5), mission=mission
    ):  # RTL climbs to 1.5 m (3 m by default), then lands
        m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
        try:
            assert m.wait_heartbeat(timeout=30), f"no HEARTBEAT from the vehicle on udpin:127.0.0.1:{port} in 30 s"
            # loaded, not flying: MISSION_CURRENT reports its 5 steps, not started
            cur = recv(m, "MISSION_CURRENT", 10.0, lambda c: c.total == 5)
            assert cur is not None and cur.mission_state == MAV.MISSION_STATE_NOT_STARTED, (
                cur,
                m.messages.get("MISSION_CURRENT"),
            )
            st = recv(
                m, "SYS_STATUS", 10.0, lambda s: s.onboard_control_sensors_health & MAV.MAV_SYS_STATUS_PREARM_CHECK
            )
            assert st is not None, f"not armable within 10 s: last SYS_STATUS {m.messages.get('SYS_STATUS')}"
            hb = recv(m, "HEARTBEAT", 3.0, lambda h: h.get_srcSystem() == 1)
            assert hb is not None and not hb.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED, hb
            accepted(m, MAV.MAV_CMD_MISSION_START, 0, 0)
            accepted(m, MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            hb = recv(
                m, "HEARTBEAT", 5.0, lambda h: h.get_srcSystem() == 1 and h.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED
            )
            assert hb is not None and (hb.custom_mode >> 16) & 0xFF == 4 and hb.custom_mode >> 24 == 4, (
                hb
            )  # AUTO.MISSION
            # the take-off step (1.5 m in 6 s) is flown
            pos = recv(m, "LOCAL_POSITION_NED", 10.0, lambda p: p.z < -1.0)
            assert pos is not None, f"the mission's take-off did not happen: {m.messages.get('LOCAL_POSITION_NED')}"
            cur = recv(m, "MISSION_CURRENT", 5.0, lambda c: c.mission_state == MAV.MISSION_STATE_ACTIVE)
            assert cur is not None and cur.total == 5, (cur, m.messages.get("MISSION_CURRENT"))
            # take it back: return to launch lands and disarms
            accepted(m, MAV.MAV_CMD_NAV_RETURN_TO_LAUNCH)
            assert disarmed(m, 40.0), f"did not return, land and disarm: {m.messages.get('LOCAL_POSITION_NED')}"
        finally:
            m.close()
    s = fc_summary(tmp_path)
    assert s["exit_code"] == 0 and not s["completed"], s["reason"]  # interrupted by the ground station: not "completed"
    kinds = [e["event"] for e in s["events"]]
    assert "gcs_armed" in kinds and "gcs_landed" in kinds and "gcs_disarmed" in kinds, kinds
