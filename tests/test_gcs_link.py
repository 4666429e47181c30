"""The ground-station link (``uam_fc.gcs.link.GcsLink``) against a real MAVLink 2 peer.

The "ground station" is a loopback UDP socket with pymavlink's encoder and parser (the
``common`` dialect); the link runs its own thread as on board, and the test plays the
control loop: it publishes hand-made :class:`Snapshot` objects, takes the requests
(``take_requests``) and answers them (``reply``). No flight controller, no SITL.

Rates are checked as ranges and ratios (a shared 2-core machine); every wait is bounded.
"""

from __future__ import annotations

import math
import random
import select
import socket
import struct
import subprocess
import sys
import time
from collections import Counter

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from uam_fc.commander import (
    ArmRequest,
    CommanderEvent,
    Disarm,
    Land,
    LandedState,
    Mode,
    OffboardSetpoint,
    Reply,
    Result,
    ReturnToLaunch,
    SetMode,
    StartMission,
    Takeoff,
    ToolTarget,
)
from uam_fc.config import ConfigError
from uam_fc.control.params import load_controller
from uam_fc.gcs.config import gcs_config_from_dict, load_signing_key
from uam_fc.gcs.geo import EARTH_RADIUS_M, GeoHome, global_from_ned
from uam_fc.gcs.link import GcsLink
from uam_fc.gcs.mission_items import MissionItem, items_to_plan
from uam_fc.gcs.params import ParamStore, load_overlay
from uam_fc.gcs.station import GroundStation
from uam_fc.gcs.telemetry import STREAMED
from uam_fc.gcs.udp_peers import RxBudget

from helpers import snapshot, wait_for

CP = load_controller()
HOME = GeoHome(47.397742, 8.545594, 488.0)  # gcs_config_from_dict's default home
GCS_SYSID, GCS_COMPID = 245, 190  # not 255, so the ACK addressing is really checked
QUIET = {name: 0.0 for name in STREAMED}  # no streams: only what a test asks for arrives
SIGNING_EPOCH = 1420070400
TOOL_TARGET = mavlink.MAV_CMD_USER_1
# PX4 px4_custom_mode.h: (main, sub) of each of our modes, written out independently of gcs.px4
PX4_MODE = {
    Mode.POSCTL: (3, 0),
    Mode.LOITER: (4, 3),
    Mode.TAKEOFF: (4, 2),
    Mode.MISSION: (4, 4),
    Mode.RTL: (4, 5),
    Mode.LAND: (4, 6),
    Mode.OFFBOARD: (6, 0),
}
PX4_MODE_NAME = {
    Mode.POSCTL: "POSCTL",
    Mode.LOITER: "LOITER",
    Mode.TAKEOFF: "TAKEOFF",
    Mode.MISSION: "MISSION",
    Mode.RTL: "RTL",
    Mode.LAND: "LAND",
    Mode.OFFBOARD: "OFFBOARD",
}


class Gcs:
    """A ground station on 127.0.0.1: one UDP socket, a pymavlink encoder and parser."""

    def __init__(self, sysid: int = GCS_SYSID, compid: int = GCS_COMPID, key: bytes | None = None):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.enc = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        if key is not None:
            sign(self.enc, key, link_id=7)
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.link_addr: tuple | None = None
        self.raw: list[bytes] = []  # every datagram received, in order
        self.keep_raw = False

    def close(self) -> None:
        self.sock.close()

    # -- sending -------------------------------------------------------------------------
    def send(self, msg, enc=None) -> bytes:
        enc = self.enc if enc is None else enc
        buf = bytes(msg.pack(enc))
        enc.seq = (enc.seq + 1) % 256
        self.sock.sendto(buf, self.link_addr)
        return buf

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.link_addr)

    def command(self, cmd: int, *params: float, target=(1, 1), enc=None) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(mavlink.MAVLink_command_long_message(target[0], target[1], cmd, 0, *p), enc)

    # -- receiving -----------------------------------------------------------------------
    def recv(self, timeout: float) -> list:
        r, _, _ = select.select([self.sock], [], [], max(timeout, 0.0))
        if not r:
            return []
        data, _ = self.sock.recvfrom(65536)
        if self.keep_raw:
            self.raw.append(data)
        return [m for m in self.parser.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]

    def wait(self, kind: str, pred=lambda m: True, timeout: float = 3.0):
        """The next ``kind`` message satisfying ``pred``; fails after ``timeout`` s."""
        t_end = time.monotonic() + timeout
        seen = Counter()
        while time.monotonic() < t_end:
            for m in self.recv(t_end - time.monotonic()):
                seen[m.get_type()] += 1
                if m.get_type() == kind and pred(m):
                    return m
        raise AssertionError(f"no matching {kind} within {timeout} s; received {dict(seen)}")

    def collect(self, duration: float) -> list[tuple[float, object]]:
        out = []
        t_end = time.monotonic() + duration
        while time.monotonic() < t_end:
            for m in self.recv(t_end - time.monotonic()):
                out.append((time.monotonic(), m))
        return out

    def drain(self, duration: float = 0.05) -> list:
        return [m for _, m in self.collect(duration)]

    def ack(self, cmd: int, timeout: float = 3.0):
        return self.wait("COMMAND_ACK", lambda m: m.command == cmd, timeout)

    def no_ack(self, cmd: int, duration: float = 0.3) -> None:
        acks = [m for m in self.drain(duration) if m.get_type() == "COMMAND_ACK" and m.command == cmd]
        assert not acks, f"unexpected ACK {acks}"


def sign(enc, key: bytes, link_id: int) -> None:
    enc.signing.secret_key = key
    enc.signing.sign_outgoing = True
    enc.signing.link_id = link_id
    enc.signing.timestamp = int((time.time() - SIGNING_EPOCH) * 1e5)


@pytest.fixture
def make_link():
    """``make(cfg=None, n_gcs=1, snap=None, store=None, validate=None, key=None)`` ->
    ``(link, gcs)`` (``gcs`` a list when ``n_gcs > 1``): a started GcsLink whose endpoints
    send to the ground stations; closed at teardown."""
    made: list = []

    def make(cfg=None, *, n_gcs=1, snap=None, store=None, validate=None, key=None):
        gcss = [Gcs(key=key) for _ in range(n_gcs)]
        made.extend(gcss)
        data = {"endpoints": [f"udp://127.0.0.1:{g.port}?bind=127.0.0.1:0" for g in gcss]}
        data.update(cfg or {})
        link = GcsLink(
            gcs_config_from_dict(data), store if store is not None else ParamStore(CP), mission_validate=validate
        )
        made.append(link)
        for g, addr in zip(gcss, link.local_addresses()):
            g.link_addr = addr
        if snap is not None:
            link.publish(snap)
        link.start()
        return link, (gcss[0] if n_gcs == 1 else gcss)

    try:
        yield make
    finally:
        errors = []
        for obj in made:
            obj.close()
            if isinstance(obj, GcsLink):
                if obj.alive:
                    errors.append("link thread still running after close()")
                if obj.error is not None:
                    errors.append(f"link thread died: {obj.error!r}")
        assert not errors, errors


def take_one(link, timeout: float = 3.0):
    reqs = wait_for(lambda: link.take_requests(), timeout)
    assert reqs, "no request reached the control loop"
    assert len(reqs) == 1, reqs
    return reqs[0]


def no_requests(link, duration: float = 0.2) -> None:
    time.sleep(duration)
    assert link.take_requests() == []


# ======================================================================================
# Telemetry
# ======================================================================================
@pytest.mark.wallclock
def test_heartbeat_at_1hz_and_streams_at_their_configured_rates(make_link):
    snap = snapshot(
        armed=True,
        mode=Mode.LOITER,
        landed_state=LandedState.IN_AIR,
        p_ned=(12.5, -7.25, -3.0),
        v_ned=(0.5, -0.25, 0.125),
        q_wxyz=(math.cos(0.25), 0.0, 0.0, math.sin(0.25)),  # yaw 0.5 rad
        home_ned=(0.5, 0.0, -0.25),
        q_arm=(0.1, -0.2, 0.3),
        ee_est_ned=(12.75, -7.0, -2.5),
        contact_force_meas_n=1.5,
    )
    link, gcs = make_link(snap=snap)  # config/gcs.yaml's default rates
    got = gcs.collect(2.3)
    counts = Counter(m.get_type() for _, m in got)
    t_hb = [t for t, m in got if m.get_type() == "HEARTBEAT"]
    assert 2 <= len(t_hb) <= 4, counts
    gaps = [b - a for a, b in zip(t_hb, t_hb[1:])]
    assert all(0.6 < g < 1.5 for g in gaps), gaps
    # count ranges over 2.3 s: [40 %, 130 %] of rate * T (+1 for the one sent at start)
    for name, hz in (
        ("ATTITUDE", 20),
        ("ATTITUDE_QUATERNION", 10),
        ("LOCAL_POSITION_NED", 10),
        ("GLOBAL_POSITION_INT", 5),
        ("VFR_HUD", 4),
        ("SYS_STATUS", 1),
        ("EXTENDED_SYS_STATE", 1),
        ("MISSION_CURRENT", 1),
    ):
        assert 0.4 * hz * 2.3 <= counts[name] <= 1.3 * hz * 2.3 + 1, (name, counts)
    for name in ("HOME_POSITION", "BATTERY_STATUS"):  # 0.5 Hz: the one at start, maybe one more
        assert 1 <= counts[name] <= 2, (name, counts)
    assert 1.4 <= counts["ATTITUDE"] / counts["LOCAL_POSITION_NED"] <= 2.8, counts
    assert 1.3 <= counts["LOCAL_POSITION_NED"] / counts["GLOBAL_POSITION_INT"] <= 3.2, counts
    # NAMED_VALUE_FLOAT: the 9 arm values per cycle (with yaw headroom and guard), 5 Hz
    nvf = [m for _, m in got if m.get_type() == "NAMED_VALUE_FLOAT"]
    names = Counter(m.name for m in nvf)
    assert set(names) == {"ARM_Q1", "ARM_Q2", "ARM_Q3", "EE_N", "EE_E", "EE_D", "F_CONTACT", "YAW_HR", "GUARD"}
    assert 0.4 * 5 * 2.3 <= names["ARM_Q1"] <= 1.3 * 5 * 2.3 + 1, names
    assert max(names.values()) - min(names.values()) <= 1, names

    last = {m.get_type(): m for _, m in got}
    hb = last["HEARTBEAT"]
    assert (hb.type, hb.autopilot) == (mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4)
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == mavlink.MAV_STATE_ACTIVE
    assert ((hb.custom_mode >> 16) & 0xFF, (hb.custom_mode >> 24) & 0xFF) == (4, 3)
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert hb.get_header().mlen > 0 and hb.get_header().incompat_flags == 0  # MAVLink 2 framing, unsigned

    lp = last["LOCAL_POSITION_NED"]
    # the state's values are dyadic: exact through the float32 fields
    assert (lp.x, lp.y, lp.z, lp.vx, lp.vy, lp.vz) == (12.5, -7.25, -3.0, 0.5, -0.25, 0.125)
    assert lp.time_boot_ms == 12500

    gp = last["GLOBAL_POSITION_INT"]
    lat, lon, alt = global_from_ned(HOME, 12.5, -7.25, -3.0)
    assert abs(gp.lat - lat * 1e7) <= 0.5 and abs(gp.lon - lon * 1e7) <= 0.5
    assert gp.alt == round(491.0 * 1000) and abs(alt - 491.0) < 1e-9
    # an independent flat-earth check of the projection (12.5 m north, 7.25 m west)
    m_per_deg = EARTH_RADIUS_M * math.pi / 180.0
    assert gp.lat * 1e-7 - HOME.lat_deg == pytest.approx(12.5 / m_per_deg, abs=1.5e-7)  # degE7 rounding
    assert gp.lon * 1e-7 - HOME.lon_deg == pytest.approx(
        -7.25 / (m_per_deg * math.cos(math.radians(HOME.lat_deg))), abs=1.5e-7
    )
    assert gp.relative_alt == 2750  # mm above home (home_ned z = -0.25)
    assert (gp.vx, gp.vy, gp.vz) == (50, -25, 12)  # cm/s (12.5 rounds half to even)
    assert gp.hdg == round(math.degrees(0.5) * 100)

    vals = {m.name: m.value for m in nvf[-9:]}
    assert vals == pytest.approx(
        {
            "ARM_Q1": 0.1,
            "ARM_Q2": -0.2,
            "ARM_Q3": 0.3,
            "EE_N": 12.75,
            "EE_E": -7.0,
            "EE_D": -2.5,
            "F_CONTACT": 1.5,
            "YAW_HR": 1.0,
            "GUARD": 0.0,
        },
        abs=1e-6,
    )
    assert last["EXTENDED_SYS_STATE"].landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
    hp = last["HOME_POSITION"]
    assert (hp.x, hp.y, hp.z) == (0.5, 0.0, -0.25)
    att = last["ATTITUDE"]
    assert att.yaw == pytest.approx(0.5, abs=1e-6) and att.roll == pytest.approx(0.0, abs=1e-7)


@pytest.mark.parametrize("armed", [False, True])
def test_heartbeat_carries_the_px4_custom_mode_of_every_mode(make_link, armed):
    link, gcs = make_link({"stream_rates_hz": QUIET})
    for mode in Mode:
        link.publish(snapshot(mode=mode, armed=armed))
        gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HEARTBEAT)
        assert gcs.ack(mavlink.MAV_CMD_REQUEST_MESSAGE).result == mavlink.MAV_RESULT_ACCEPTED
        hb = gcs.wait("HEARTBEAT")
        main, sub = (hb.custom_mode >> 16) & 0xFF, (hb.custom_mode >> 24) & 0xFF
        assert (main, sub) == PX4_MODE[mode], mode
        assert hb.custom_mode & 0xFFFF == 0
        assert mavutil.mode_string_v10(hb) == PX4_MODE_NAME[mode]  # pymavlink's own PX4 decoding
        assert (hb.type, hb.autopilot) == (mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4)
        assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED) is armed
        assert hb.system_status == (mavlink.MAV_STATE_ACTIVE if armed else mavlink.MAV_STATE_STANDBY)


def test_heartbeat_before_the_first_snapshot_says_boot(make_link):
    link, gcs = make_link({"stream_rates_hz": {**QUIET, "HEARTBEAT": 20.0}})
    hb = gcs.wait("HEARTBEAT", timeout=1.0)
    assert hb.system_status == mavlink.MAV_STATE_BOOT
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    msgs = gcs.drain(0.3)
    assert msgs and all(m.get_type() == "HEARTBEAT" for m in msgs)  # nothing else without data


def test_sys_status_prearm_bit_follows_armable_and_landed_state_follows_snapshot(make_link):
    prearm = mavlink.MAV_SYS_STATUS_PREARM_CHECK
    link, gcs = make_link(
        {"stream_rates_hz": {**QUIET, "SYS_STATUS": 50.0, "EXTENDED_SYS_STATE": 50.0}}, snap=snapshot(armable=True)
    )
    st = gcs.wait("SYS_STATUS")
    assert st.onboard_control_sensors_present & prearm
    assert st.onboard_control_sensors_enabled & prearm and st.onboard_control_sensors_health & prearm
    link.publish(snapshot(armable=False))
    st = gcs.wait("SYS_STATUS", lambda m: not m.onboard_control_sensors_health & prearm, timeout=1.0)
    assert st.onboard_control_sensors_present & prearm  # the check exists, it fails
    assert not st.onboard_control_sensors_enabled & prearm
    for _ in range(5):  # and it stays so
        assert not gcs.wait("SYS_STATUS").onboard_control_sensors_health & prearm
    link.publish(snapshot(armable=True))
    gcs.wait("SYS_STATUS", lambda m: m.onboard_control_sensors_health & prearm, timeout=1.0)
    for state, want in (
        (LandedState.TAKEOFF, mavlink.MAV_LANDED_STATE_TAKEOFF),
        (LandedState.IN_AIR, mavlink.MAV_LANDED_STATE_IN_AIR),
        (LandedState.LANDING, mavlink.MAV_LANDED_STATE_LANDING),
        (LandedState.ON_GROUND, mavlink.MAV_LANDED_STATE_ON_GROUND),
    ):
        link.publish(snapshot(landed_state=state))
        gcs.wait("EXTENDED_SYS_STATE", lambda m, want=want: m.landed_state == want, timeout=1.0)


# ======================================================================================
# Message intervals, REQUEST_MESSAGE
# ======================================================================================
def _rate(gcs_list, name: str, duration: float) -> list[float]:
    """Messages ``name`` per second at each ground station over ``duration`` s (read together)."""
    counts = [0] * len(gcs_list)
    t_end = time.monotonic() + duration
    while time.monotonic() < t_end:
        r, _, _ = select.select([g.sock for g in gcs_list], [], [], max(t_end - time.monotonic(), 0.0))
        for i, g in enumerate(gcs_list):
            if g.sock in r:
                data, _ = g.sock.recvfrom(65536)
                counts[i] += sum(m.get_type() == name for m in g.parser.parse_buffer(data) or [])
    return [c / duration for c in counts]


@pytest.mark.wallclock
def test_set_message_interval_changes_the_rate_on_that_endpoint_only(make_link):
    link, (a, b) = make_link({"stream_rates_hz": {**QUIET, "ATTITUDE": 5.0}}, n_gcs=2, snap=snapshot())
    att = mavlink.MAVLINK_MSG_ID_ATTITUDE
    ra, rb = _rate([a, b], "ATTITUDE", 1.0)
    assert 2.0 <= ra <= 7.0 and 2.0 <= rb <= 7.0, (ra, rb)
    a.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, att, 20000)  # 50 Hz
    assert a.ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL).result == mavlink.MAV_RESULT_ACCEPTED
    ra, rb = _rate([a, b], "ATTITUDE", 1.0)
    assert 25.0 <= ra <= 60.0, ra
    assert 2.0 <= rb <= 7.0, rb  # the other endpoint keeps its rate
    a.command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, att)
    assert a.ack(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL).result == mavlink.MAV_RESULT_ACCEPTED
    mi = a.wait("MESSAGE_INTERVAL")
    assert (mi.message_id, mi.interval_us) == (att, 20000)
    # -1: stop
    a.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, att, -1)
    assert a.ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL).result == mavlink.MAV_RESULT_ACCEPTED
    a.drain(0.05)
    ra, rb = _rate([a, b], "ATTITUDE", 0.6)
    assert ra == 0.0 and rb > 0.0, (ra, rb)
    a.command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, att)
    assert a.wait("MESSAGE_INTERVAL").interval_us == -1
    # 0: back to the configured rate
    a.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, att, 0)
    assert a.ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL).result == mavlink.MAV_RESULT_ACCEPTED
    a.command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, att)
    assert a.wait("MESSAGE_INTERVAL").interval_us == 200000
    # a stream that is off in the configuration can be turned on
    a.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_VFR_HUD, 50000)
    assert a.ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL).result == mavlink.MAV_RESULT_ACCEPTED
    a.wait("VFR_HUD", timeout=1.0)
    # refusals
    a.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, att, -2)
    assert a.ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL).result == mavlink.MAV_RESULT_DENIED
    a.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, att, float("nan"))
    assert a.ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL).result == mavlink.MAV_RESULT_DENIED
    a.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET, 100000)  # not streamed
    assert a.ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL).result == mavlink.MAV_RESULT_UNSUPPORTED
    a.command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, 9999)
    assert a.ack(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL).result == mavlink.MAV_RESULT_UNSUPPORTED


def test_request_message_autopilot_version_streamed_message_and_unknown(make_link):
    link, gcs = make_link({"stream_rates_hz": QUIET})
    gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    ack = gcs.ack(mavlink.MAV_CMD_REQUEST_MESSAGE)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert (ack.target_system, ack.target_component) == (GCS_SYSID, GCS_COMPID)
    av = gcs.wait("AUTOPILOT_VERSION")
    for cap in ("MAVLINK2", "MISSION_INT", "PARAM_ENCODE_BYTEWISE", "COMMAND_INT", "SET_POSITION_TARGET_LOCAL_NED"):
        assert av.capabilities & getattr(mavlink, f"MAV_PROTOCOL_CAPABILITY_{cap}"), cap
    assert not av.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_FTP  # no MAVLink FTP here
    assert av.flight_sw_version & 0xFF == mavlink.FIRMWARE_VERSION_TYPE_OFFICIAL  # the low byte
    # the legacy request gives the same
    gcs.command(mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)
    assert gcs.ack(mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES).result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.wait("AUTOPILOT_VERSION").capabilities == av.capabilities

    # a streamed message: nothing to say before the first snapshot, then the snapshot's values
    gpi = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
    gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, gpi)
    assert gcs.ack(mavlink.MAV_CMD_REQUEST_MESSAGE).result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    link.publish(snapshot(p_ned=(0.0, 0.0, -4.0)))
    gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, gpi)
    assert gcs.ack(mavlink.MAV_CMD_REQUEST_MESSAGE).result == mavlink.MAV_RESULT_ACCEPTED
    m = gcs.wait("GLOBAL_POSITION_INT")
    assert (m.lat, m.lon, m.alt, m.relative_alt) == (473977420, 85455940, 492000, 4000)
    gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT)
    assert gcs.ack(mavlink.MAV_CMD_REQUEST_MESSAGE).result == mavlink.MAV_RESULT_ACCEPTED
    assert [gcs.wait("NAMED_VALUE_FLOAT").name for _ in range(9)] == [
        "ARM_Q1",
        "ARM_Q2",
        "ARM_Q3",
        "EE_N",
        "EE_E",
        "EE_D",
        "F_CONTACT",
        "YAW_HR",
        "GUARD",
    ]
    # unknown or unavailable ids
    for msg_id in (9999, mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET):
        gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, msg_id)
        assert gcs.ack(mavlink.MAV_CMD_REQUEST_MESSAGE).result == mavlink.MAV_RESULT_UNSUPPORTED
        st = gcs.wait("STATUSTEXT")
        assert str(msg_id) in st.text
    gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, float("nan"))
    assert gcs.ack(mavlink.MAV_CMD_REQUEST_MESSAGE).result == mavlink.MAV_RESULT_DENIED
    assert link.take_requests() == []  # all answered by the link itself


# ======================================================================================
# Commands
# ======================================================================================
NAN = float("nan")
CUSTOM = float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
COMMAND_CASES = [
    ("arm", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1,), ArmRequest(False), Result.ACCEPTED),
    ("arm-force", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1, 21196), ArmRequest(True), Result.DENIED),
    ("disarm", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0,), Disarm(False), Result.ACCEPTED),
    ("disarm-force", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0, 21196), Disarm(True), Result.FAILED),
    (
        "takeoff",
        mavlink.MAV_CMD_NAV_TAKEOFF,
        (0, 0, 0, NAN, NAN, NAN, 490.0),
        Takeoff(altitude=2.0),
        Result.TEMPORARILY_REJECTED,
    ),
    (
        "takeoff-yaw",
        mavlink.MAV_CMD_NAV_TAKEOFF,
        (0, 0, 0, 90.0, NAN, NAN, 493.5),
        Takeoff(altitude=5.5, yaw=math.pi / 2),
        Result.ACCEPTED,
    ),
    ("takeoff-default-alt", mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, NAN, NAN, NAN, NAN), Takeoff(), Result.ACCEPTED),
    ("land", mavlink.MAV_CMD_NAV_LAND, (), Land(), Result.ACCEPTED),
    ("rtl", mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, (), ReturnToLaunch(), Result.DENIED),
    ("mode-mission", mavlink.MAV_CMD_DO_SET_MODE, (CUSTOM, 4, 4), SetMode(Mode.MISSION), Result.ACCEPTED),
    ("mode-hold", mavlink.MAV_CMD_DO_SET_MODE, (CUSTOM + 128, 4, 3), SetMode(Mode.LOITER), Result.ACCEPTED),
    ("mode-position", mavlink.MAV_CMD_DO_SET_MODE, (CUSTOM, 3, 0), SetMode(Mode.POSCTL), Result.ACCEPTED),
    ("mode-offboard", mavlink.MAV_CMD_DO_SET_MODE, (CUSTOM, 6, 0), SetMode(Mode.OFFBOARD), Result.DENIED),
    ("mode-rtl", mavlink.MAV_CMD_DO_SET_MODE, (CUSTOM, 4, 5), SetMode(Mode.RTL), Result.ACCEPTED),
    ("mode-land", mavlink.MAV_CMD_DO_SET_MODE, (CUSTOM, 4, 6), SetMode(Mode.LAND), Result.ACCEPTED),
    ("mode-takeoff", mavlink.MAV_CMD_DO_SET_MODE, (CUSTOM, 4, 2), SetMode(Mode.TAKEOFF), Result.ACCEPTED),
    ("loiter-unlim", mavlink.MAV_CMD_NAV_LOITER_UNLIM, (), SetMode(Mode.LOITER), Result.ACCEPTED),
    ("mission-start", mavlink.MAV_CMD_MISSION_START, (0, 0), StartMission(0), Result.ACCEPTED),
    ("mission-start-2", mavlink.MAV_CMD_MISSION_START, (2, 0), StartMission(2), Result.FAILED),
    (
        "tool-ned",
        TOOL_TARGET,
        (1, 0.25, 0, 0, 0.5, -0.125, 0.75),
        ToolTarget("ned", (0.5, -0.125, 0.75), 0.25),
        Result.ACCEPTED,
    ),
    (
        "tool-frd",
        TOOL_TARGET,
        (0, 0, 0, 0, 0.25, 0.0, 0.375),
        ToolTarget("frd", (0.25, 0.0, 0.375), None),
        Result.TEMPORARILY_REJECTED,
    ),
]
MAV_RESULT = {
    Result.ACCEPTED: mavlink.MAV_RESULT_ACCEPTED,
    Result.DENIED: mavlink.MAV_RESULT_DENIED,
    Result.FAILED: mavlink.MAV_RESULT_FAILED,
    Result.TEMPORARILY_REJECTED: mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
}


@pytest.mark.parametrize("name, cmd, params, want, result", COMMAND_CASES, ids=[c[0] for c in COMMAND_CASES])
def test_command_long_reaches_the_control_loop_and_the_ack_carries_its_reply(
    make_link, name, cmd, params, want, result
):
    link, gcs = make_link({"stream_rates_hz": QUIET})
    gcs.command(cmd, *params)
    req = take_one(link)
    assert req.kind == "command"
    assert req.payload == want
    gcs.no_ack(cmd, 0.05)  # nothing before the control loop has answered
    text = "" if result is Result.ACCEPTED else f"refused by the test ({name})"
    link.reply(req.token, Reply(result, text))
    ack = gcs.ack(cmd)
    assert ack.result == MAV_RESULT[result]
    assert (ack.target_system, ack.target_component) == (GCS_SYSID, GCS_COMPID)
    if text:
        assert gcs.wait("STATUSTEXT").text == text
    # counted just after the send
    assert wait_for(lambda: link.stats().get(f"ack_{MAV_RESULT[result]}") == 1, 1.0), link.stats()


def test_command_int_works_too(make_link):
    link, gcs = make_link({"stream_rates_hz": QUIET})
    # NAV_TAKEOFF in a global frame: z AMSL, x/y degE7
    gcs.send(
        mavlink.MAVLink_command_int_message(
            1, 1, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 45.0, 473977420, 85455940, 491.5
        )
    )
    req = take_one(link)
    assert req.payload == Takeoff(altitude=3.5, yaw=math.radians(45.0))
    link.reply(req.token, Reply(Result.ACCEPTED))
    assert gcs.ack(mavlink.MAV_CMD_NAV_TAKEOFF).result == mavlink.MAV_RESULT_ACCEPTED
    gcs.send(
        mavlink.MAVLink_command_int_message(
            1, 1, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_DO_SET_MODE, 0, 0, CUSTOM, 4, 6, 0, 0, 0, 0.0
        )
    )
    req = take_one(link)
    assert req.payload == SetMode(Mode.LAND)
    link.reply(req.token, Reply(Result.DENIED, "not now"))
    ack = gcs.ack(mavlink.MAV_CMD_DO_SET_MODE)
    assert ack.result == mavlink.MAV_RESULT_DENIED and ack.target_system == GCS_SYSID
    gcs.send(
        mavlink.MAVLink_command_int_message(
            1, 1, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, NAN, 0, 0, 480.0
        )
    )  # below home
    assert gcs.ack(mavlink.MAV_CMD_NAV_TAKEOFF).result == mavlink.MAV_RESULT_DENIED
    assert link.take_requests() == []


def test_unknown_command_is_unsupported_at_once(make_link):
    link, gcs = make_link({"stream_rates_hz": QUIET})
    gcs.command(mavlink.MAV_CMD_DO_SET_SERVO, 1, 1500)
    ack = gcs.ack(mavlink.MAV_CMD_DO_SET_SERVO, timeout=1.0)
    assert ack.result == mavlink.MAV_RESULT_UNSUPPORTED
    assert (ack.target_system, ack.target_component) == (GCS_SYSID, GCS_COMPID)
    assert "183" in gcs.wait("STATUSTEXT").text
    no_requests(link, 0.1)


@pytest.mark.parametrize(
    "cmd, params, words",
    [
        (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (3,), "param1 must be 0 or 1"),
        (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (NAN,), "param1 must be 0 or 1"),
        (mavlink.MAV_CMD_DO_SET_MODE, (0, 4, 4), "custom"),
        (mavlink.MAV_CMD_DO_SET_MODE, (CUSTOM, 4, 8), "main 4 sub 8"),  # AUTO_FOLLOW_TARGET: not ours
        (mavlink.MAV_CMD_DO_SET_MODE, (CUSTOM, 1, 0), "main 1 sub 0"),  # MANUAL
        (mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, NAN, NAN, NAN, 487.0), "above home"),  # 1 m below home
        (mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, NAN, NAN, NAN, 600.0), "above home"),  # 112 m: too high
        (mavlink.MAV_CMD_MISSION_START, (-1,), "first item"),
        (TOOL_TARGET, (2, 0, 0, 0, 0.1, 0.1, 0.1), "frame"),
        (TOOL_TARGET, (1, 0, 0, 0, NAN, 0.1, 0.1), "finite"),
    ],
    ids=[
        "arm-3",
        "arm-nan",
        "mode-no-custom",
        "mode-follow",
        "mode-manual",
        "takeoff-below-home",
        "takeoff-too-high",
        "mission-start-negative",
        "tool-frame",
        "tool-nan",
    ],
)
def test_invalid_arguments_are_denied_with_a_statustext(make_link, cmd, params, words):
    link, gcs = make_link({"stream_rates_hz": QUIET})
    gcs.command(cmd, *params)
    ack = gcs.ack(cmd, timeout=1.0)
    assert ack.result == mavlink.MAV_RESULT_DENIED
    st = gcs.wait("STATUSTEXT", timeout=1.0)
    assert words in st.text and st.severity == mavlink.MAV_SEVERITY_CRITICAL
    no_requests(link, 0.1)


def test_commands_for_another_system_or_component_are_ignored_and_counted(make_link):
    link, gcs = make_link({"stream_rates_hz": QUIET})
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=(2, 1))
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=(1, 50))
    gcs.command(mavlink.MAV_CMD_DO_SET_SERVO, 1, 1500, target=(7, 0))  # not even an UNSUPPORTED answer
    gcs.send(mavlink.MAVLink_param_request_list_message(3, 0))
    assert wait_for(lambda: link.stats().get("rx_other_target", 0) == 4, 2.0), link.stats()
    assert [m for m in gcs.drain(0.2) if m.get_type() in ("COMMAND_ACK", "PARAM_VALUE")] == []
    assert link.take_requests() == []
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=(0, 0))  # broadcast: ours
    assert take_one(link).payload == ArmRequest()
    assert link.stats()["rx_other_target"] == 4


def test_a_full_request_queue_answers_temporarily_rejected(make_link):
    link, gcs = make_link({"stream_rates_hz": QUIET, "request_queue": 2})
    for _ in range(2):
        gcs.command(mavlink.MAV_CMD_NAV_LAND)
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    ack = gcs.ack(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, timeout=1.0)
    assert ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert ack.target_system == GCS_SYSID
    assert "queue" in gcs.wait("STATUSTEXT").text
    assert link.stats()["requests_dropped"] == 1
    reqs = link.take_requests()
    assert [r.payload for r in reqs] == [Land(), Land()]
    for r in reqs:
        link.reply(r.token, Reply(Result.ACCEPTED))
    assert [gcs.ack(mavlink.MAV_CMD_NAV_LAND).result for _ in reqs] == [mavlink.MAV_RESULT_ACCEPTED] * 2
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)  # room again
    assert take_one(link).payload == ArmRequest()


def test_a_parameter_set_while_the_request_queue_is_full_is_not_lost(make_link):
    link, gcs = make_link({"stream_rates_hz": QUIET, "request_queue": 1})
    gcs.command(mavlink.MAV_CMD_NAV_LAND)
    assert wait_for(lambda: link.queued_requests == 1, 2.0), link.queued_requests
    gcs.send(mavlink.MAVLink_param_set_message(1, 1, b"MPC_LAND_SPEED", 0.6, mavlink.MAV_PARAM_TYPE_REAL32))
    echoed = gcs.wait("PARAM_VALUE").param_value
    reqs = link.take_requests()
    reqs += wait_for(lambda: link.take_requests(), 0.5) or []
    params = [r.payload for r in reqs if r.kind == "params"]
    # either refused (the old value echoed) or delivered to the control loop
    assert (echoed == pytest.approx(CP.commander.land_speed)) or (params and params[-1].commander.land_speed == 0.6)


def test_commander_events_become_statustext_and_item_reached(make_link):
    link, gcs = make_link({"stream_rates_hz": QUIET})
    gcs.send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
    link.post_events(
        [
            CommanderEvent(1.0, "statustext", "Takeoff detected", "info"),
            CommanderEvent(1.0, "item_reached", seq=3),
            CommanderEvent(1.0, "mode", "hold"),
        ]
    )
    st = gcs.wait("STATUSTEXT")
    assert (st.text, st.severity) == ("Takeoff detected", mavlink.MAV_SEVERITY_INFO)
    assert gcs.wait("MISSION_ITEM_REACHED").seq == 3


# ======================================================================================
# Parameters
# ======================================================================================
def test_param_request_list_sends_every_parameter_once(make_link):
    store = ParamStore(CP)
    link, gcs = make_link({"stream_rates_hz": QUIET}, store=store)
    gcs.send(mavlink.MAVLink_param_request_list_message(1, 1))
    got = {}
    t_end = time.monotonic() + 4.0
    while len(got) < store.count and time.monotonic() < t_end:
        for m in gcs.recv(0.2):
            if m.get_type() == "PARAM_VALUE":
                assert m.param_index not in got, f"index {m.param_index} sent twice"
                got[m.param_index] = m
    extra = [m for m in gcs.drain(0.2) if m.get_type() == "PARAM_VALUE"]
    assert extra == []
    assert sorted(got) == list(range(store.count)), f"{len(got)} of {store.count}"
    assert {m.param_count for m in got.values()} == {store.count}
    names = store.names()
    assert [got[i].param_id for i in range(store.count)] == names
    for i, m in got.items():
        ptype = store.ptype(names[i])
        assert m.param_type == (mavlink.MAV_PARAM_TYPE_INT32 if ptype == "INT32" else mavlink.MAV_PARAM_TYPE_REAL32)
        v = store.get(names[i])
        if ptype == "FLOAT":
            assert m.param_value == pytest.approx(v, rel=1e-6, abs=1e-30), names[i]
        else:
            assert struct.unpack("<i", struct.pack("<f", m.param_value))[0] == v, names[i]
    assert store.count >= 70 and "MIS_TAKEOFF_ALT" in names and "FEAT_TORQUE_EST" in names


def test_param_request_read_by_name_and_by_index(make_link):
    store = ParamStore(CP)
    link, gcs = make_link({"stream_rates_hz": QUIET}, store=store)
    gcs.send(mavlink.MAVLink_param_request_read_message(1, 1, b"MIS_TAKEOFF_ALT", -1))
    m = gcs.wait("PARAM_VALUE")
    assert (m.param_id, m.param_value, m.param_type) == ("MIS_TAKEOFF_ALT", 2.5, mavlink.MAV_PARAM_TYPE_REAL32)
    assert m.param_index == store.index("MIS_TAKEOFF_ALT") and m.param_count == store.count
    # a 16-character name fills param_id with no NUL
    long_name = next(n for n in store.names() if len(n) == 16)
    gcs.send(mavlink.MAVLink_param_request_read_message(1, 1, long_name.encode(), -1))
    assert gcs.wait("PARAM_VALUE").param_id == long_name
    for i in (0, store.count - 1, store.index("MPC_LAND_SPEED")):
        gcs.send(mavlink.MAVLink_param_request_read_message(1, 1, b"IGNORED_NAME", i))  # the index wins
        m = gcs.wait("PARAM_VALUE")
        assert (m.param_index, m.param_id) == (i, store.names()[i])
    # unknown name, index past the end: no answer, counted
    gcs.send(mavlink.MAVLink_param_request_read_message(1, 1, b"NO_SUCH_PARAM", -1))
    gcs.send(mavlink.MAVLink_param_request_read_message(1, 1, b"", store.count))
    assert wait_for(lambda: link.stats().get("param_unknown", 0) == 2, 2.0), link.stats()
    assert [m for m in gcs.drain(0.1) if m.get_type() == "PARAM_VALUE"] == []


def test_param_set_valid_value_is_echoed_and_handed_to_the_control_loop(make_link):
    store = ParamStore(CP)
    link, a_gcs = make_link({"stream_rates_hz": QUIET}, store=store, n_gcs=2)
    gcs, other = a_gcs
    other.send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
    gcs.send(mavlink.MAVLink_param_set_message(1, 1, b"MPC_LAND_SPEED", 0.6, mavlink.MAV_PARAM_TYPE_REAL32))
    m = gcs.wait("PARAM_VALUE")
    assert m.param_id == "MPC_LAND_SPEED" and m.param_value == pytest.approx(0.6, rel=1e-7)
    assert m.param_index == store.index("MPC_LAND_SPEED")
    assert other.wait("PARAM_VALUE").param_value == m.param_value  # every ground station hears it
    req = take_one(link)
    assert req.kind == "params" and req.token == "MPC_LAND_SPEED"
    assert req.payload.commander.land_speed == 0.6  # the float32's shortest decimal, not 0.60000002
    assert req.payload.commander.climb_speed == CP.commander.climb_speed
    assert store.get("MPC_LAND_SPEED") == 0.6
    assert link.stats()["param_set"] == 1
    # a vector element
    gcs.send(mavlink.MAVLink_param_set_message(1, 1, b"ATT_LAM_Y", 0.25, mavlink.MAV_PARAM_TYPE_REAL32))
    assert gcs.wait("PARAM_VALUE").param_value == 0.25
    cp = take_one(link).payload
    assert cp.attitude.lam[2] == 0.25 and cp.attitude.lam[0] == CP.attitude.lam[0]
    assert cp.commander.land_speed == 0.6  # the earlier change is kept


@pytest.mark.parametrize(
    "name, value, ptype, words",
    [
        ("MPC_LAND_SPEED", 50.0, mavlink.MAV_PARAM_TYPE_REAL32, "<= 3"),
        ("MPC_LAND_SPEED", 0.0, mavlink.MAV_PARAM_TYPE_REAL32, "> 0"),
        ("MPC_LAND_SPEED", float("nan"), mavlink.MAV_PARAM_TYPE_REAL32, "finite"),
        ("MPC_LAND_SPEED", 0.6, mavlink.MAV_PARAM_TYPE_INT32, None),
        ("FEAT_TORQUE_EST", 1.0, mavlink.MAV_PARAM_TYPE_REAL32, None),
        ("RATE_OUTER_HZ", 333.0, mavlink.MAV_PARAM_TYPE_REAL32, "divide"),
    ],
    ids=["above-max", "zero", "nan", "int-for-float", "float-for-int", "cross-rule"],
)
def test_param_set_invalid_value_echoes_the_old_one_and_is_refused(make_link, name, value, ptype, words):
    store = ParamStore(CP)
    old = store.get(name)
    link, gcs = make_link({"stream_rates_hz": QUIET}, store=store)
    gcs.send(mavlink.MAVLink_param_set_message(1, 1, name.encode(), value, ptype))
    m = gcs.wait("PARAM_VALUE")  # the value in force is echoed first, then the reason
    st = gcs.wait("STATUSTEXT")
    assert st.text.startswith(f"Parameter refused: {name}") and st.severity == mavlink.MAV_SEVERITY_WARNING
    if words is not None:  # the store's reason (the whole text arrives in chunks: test below)
        assert words in store.check(name, value)
    want_type = mavlink.MAV_PARAM_TYPE_INT32 if store.ptype(name) == "INT32" else mavlink.MAV_PARAM_TYPE_REAL32
    assert (m.param_id, m.param_type) == (name, want_type)
    if want_type == mavlink.MAV_PARAM_TYPE_REAL32:
        assert m.param_value == pytest.approx(old, rel=1e-7)
    else:
        assert struct.unpack("<i", struct.pack("<f", m.param_value))[0] == old
    assert store.get(name) == old
    assert link.stats()["param_refused"] == 1 and "param_set" not in link.stats()
    no_requests(link, 0.05)


def test_the_reason_of_a_refused_parameter_reaches_the_ground_station(make_link):
    link, gcs = make_link({"stream_rates_hz": QUIET})
    gcs.send(mavlink.MAVLink_param_set_message(1, 1, b"MPC_LAND_SPEED", 50.0, mavlink.MAV_PARAM_TYPE_REAL32))
    gcs.wait("PARAM_VALUE")
    text = "".join(m.text for m in gcs.drain(0.1) if m.get_type() == "STATUSTEXT") or gcs.wait("STATUSTEXT").text
    assert "must be <= 3" in text, text


def test_param_set_unknown_name_is_counted_with_a_statustext(make_link):
    link, gcs = make_link({"stream_rates_hz": QUIET})
    gcs.send(mavlink.MAVLink_param_set_message(1, 1, b"NO_SUCH_PARAM", 1.0, mavlink.MAV_PARAM_TYPE_REAL32))
    assert "unknown parameter" in gcs.wait("STATUSTEXT").text
    assert link.stats()["param_unknown"] == 1
    no_requests(link, 0.05)


def test_int32_parameters_travel_bytewise_encoded(make_link):
    store = ParamStore(CP)
    assert store.get("FEAT_TORQUE_EST") == 1 and CP.features.torque_estimator is True
    link, gcs = make_link({"stream_rates_hz": QUIET}, store=store)
    gcs.keep_raw = True
    gcs.send(mavlink.MAVLink_param_request_read_message(1, 1, b"FEAT_TORQUE_EST", -1))
    m = gcs.wait("PARAM_VALUE")
    assert m.param_type == mavlink.MAV_PARAM_TYPE_INT32
    assert struct.pack("<f", m.param_value) == struct.pack("<i", 1)  # not 1.0f
    raw = next(d for d in gcs.raw if d[0] == 0xFD and d[7] | d[8] << 8 | d[9] << 16 == 22)
    assert raw[10:14] == b"\x01\x00\x00\x00"  # param_value, the first payload field, on the wire
    # set to 0 (bytes 00 00 00 00) and to 2 (out of 0..1), bytewise
    enc = lambda i: struct.unpack("<f", struct.pack("<i", i))[0]  # noqa: E731
    gcs.send(mavlink.MAVLink_param_set_message(1, 1, b"FEAT_TORQUE_EST", enc(0), mavlink.MAV_PARAM_TYPE_INT32))
    m = gcs.wait("PARAM_VALUE")
    assert struct.unpack("<i", struct.pack("<f", m.param_value))[0] == 0
    req = take_one(link)
    assert req.payload.features.torque_estimator is False
    gcs.send(mavlink.MAVLink_param_set_message(1, 1, b"FEAT_TORQUE_EST", enc(2), mavlink.MAV_PARAM_TYPE_INT32))
    m = gcs.wait("PARAM_VALUE")
    assert struct.unpack("<i", struct.pack("<f", m.param_value))[0] == 0  # the value in force
    assert link.stats()["param_refused"] == 1
    # an enum: TKF_BACKEND 1 = filterpy
    gcs.send(mavlink.MAVLink_param_set_message(1, 1, b"TKF_BACKEND", enc(1), mavlink.MAV_PARAM_TYPE_INT32))
    gcs.wait("PARAM_VALUE", lambda m: m.param_id == "TKF_BACKEND")
    assert take_one(link).payload.torque_kf.backend == "filterpy"


def test_preflight_storage_writes_the_overlay_that_load_overlay_reads(make_link, tmp_path):
    overlay = tmp_path / "params_overlay.yaml"
    store = ParamStore(CP)
    link, gcs = make_link({"stream_rates_hz": QUIET, "params_overlay": str(overlay)}, store=store)
    for name, value in ((b"MPC_LAND_SPEED", 0.6), (b"MIS_TAKEOFF_ALT", 3.0)):
        gcs.send(mavlink.MAVLink_param_set_message(1, 1, name, value, mavlink.MAV_PARAM_TYPE_REAL32))
        gcs.wait("PARAM_VALUE")
    gcs.command(mavlink.MAV_CMD_PREFLIGHT_STORAGE, 1)
    assert gcs.ack(mavlink.MAV_CMD_PREFLIGHT_STORAGE).result == mavlink.MAV_RESULT_ACCEPTED
    assert "saved" in gcs.wait("STATUSTEXT").text
    assert overlay.exists()
    cp = load_overlay(CP, overlay)
    assert cp.commander.land_speed == 0.6 and cp.commander.takeoff_alt == 3.0
    assert cp.commander.climb_speed == CP.commander.climb_speed
    gcs.command(mavlink.MAV_CMD_PREFLIGHT_STORAGE, 0)  # read: nothing to do, accepted
    assert gcs.ack(mavlink.MAV_CMD_PREFLIGHT_STORAGE).result == mavlink.MAV_RESULT_ACCEPTED
    gcs.command(mavlink.MAV_CMD_PREFLIGHT_STORAGE, 2)
    assert gcs.ack(mavlink.MAV_CMD_PREFLIGHT_STORAGE).result == mavlink.MAV_RESULT_DENIED
    # parameter sets reach the loop as the newest whole set (one slot, never dropped)
    reqs = link.take_requests()
    assert [r.kind for r in reqs] == ["params"]
    assert reqs[0].payload.commander.land_speed == 0.6 and reqs[0].payload.commander.takeoff_alt == 3.0


def test_preflight_storage_without_an_overlay_file_is_denied(make_link):
    link, gcs = make_link({"stream_rates_hz": QUIET})
    gcs.command(mavlink.MAV_CMD_PREFLIGHT_STORAGE, 1)
    assert gcs.ack(mavlink.MAV_CMD_PREFLIGHT_STORAGE).result == mavlink.MAV_RESULT_DENIED
    assert "params_overlay" in gcs.wait("STATUSTEXT").text


# ======================================================================================
# Mission upload
# ======================================================================================
def _validator(store):
    def validate(items):  # as uam_fc.onboard.build_gcs does
        items_to_plan(items, HOME, commander=store.controller_params().commander, start_on_ground=True)

    return validate


def _upload(gcs, items: list[dict], timeout: float = 3.0):
    """Run the upload handshake; the final MISSION_ACK."""
    gcs.send(mavlink.MAVLink_mission_count_message(1, 1, len(items), mavlink.MAV_MISSION_TYPE_MISSION))
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        for m in gcs.recv(t_end - time.monotonic()):
            if m.get_type() == "MISSION_REQUEST_INT":
                it = items[m.seq]
                gcs.send(
                    mavlink.MAVLink_mission_item_int_message(
                        1,
                        1,
                        m.seq,
                        it["frame"],
                        it["command"],
                        0,
                        1,
                        *it.get("params", (0.0, 0.0, 0.0, NAN)),
                        it.get("x", 0),
                        it.get("y", 0),
                        it.get("z", 0.0),
                        mavlink.MAV_MISSION_TYPE_MISSION,
                    )
                )
            elif m.get_type() == "MISSION_ACK":
                return m
    raise AssertionError("no MISSION_ACK")


def test_mission_upload_produces_a_mission_request(make_link):
    store = ParamStore(CP)
    link, gcs = make_link({"stream_rates_hz": QUIET}, store=store, validate=_validator(store))
    rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    lat, lon = 473977420, 85455940
    items = [
        dict(frame=rel, command=mavlink.MAV_CMD_NAV_TAKEOFF, x=lat, y=lon, z=2.0),
        dict(frame=rel, command=mavlink.MAV_CMD_NAV_WAYPOINT, params=(1.0, 0.2, 0.0, NAN), x=lat + 180, y=lon, z=2.5),
        dict(frame=rel, command=mavlink.MAV_CMD_NAV_LAND, x=lat + 180, y=lon, z=0.0),
    ]
    ack = _upload(gcs, items)
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    assert (ack.target_system, ack.target_component) == (GCS_SYSID, GCS_COMPID)
    req = take_one(link)
    assert req.kind == "mission"
    got = req.payload
    assert [(it.seq, it.command, it.frame, it.x, it.y, it.z) for it in got] == [
        (i, d["command"], rel, d["x"], d["y"], d["z"]) for i, d in enumerate(items)
    ]
    assert all(isinstance(it, MissionItem) for it in got)
    assert got[1].param1 == 1.0 and got[1].param2 == pytest.approx(0.2, rel=1e-7)
    assert link.stats()["mission"]["uploads"] == 1
    # count 0 clears: an empty mission request
    ack = _upload(gcs, [])
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    assert take_one(link).payload == []


def test_mission_with_a_bad_item_gets_the_error_ack_and_no_request(make_link):
    store = ParamStore(CP)
    link, gcs = make_link({"stream_rates_hz": QUIET}, store=store, validate=_validator(store))
    rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    items = [
        dict(frame=rel, command=mavlink.MAV_CMD_NAV_TAKEOFF, x=473977420, y=85455940, z=2.0),
        dict(frame=mavlink.MAV_FRAME_MISSION, command=mavlink.MAV_CMD_DO_SET_SERVO, params=(1.0, 1500.0, 0, 0)),
    ]
    ack = _upload(gcs, items)
    assert ack.type == mavlink.MAV_MISSION_UNSUPPORTED
    # a land on the ground first is refused as invalid
    ack = _upload(gcs, [dict(frame=rel, command=mavlink.MAV_CMD_NAV_LAND, x=0, y=0, z=0.0)])
    assert ack.type == mavlink.MAV_MISSION_INVALID
    no_requests(link, 0.1)
    assert link.stats()["mission"]["uploads"] == 0


# ======================================================================================
# Offboard
# ======================================================================================
IGNORE_POS = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
)
IGNORE_VEL = (
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE
)
IGNORE_ACC = (
    mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
)
IGNORE_YAW, IGNORE_YAW_RATE = (
    mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE,
    mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE,
)


def _setpoint(
    mask: int,
    frame: int = mavlink.MAV_FRAME_LOCAL_NED,
    p=(1.0, -2.0, -3.0),
    v=(0.5, 0.25, -0.125),
    a=(0.0, 0.0, 0.0),
    yaw=0.75,
    yaw_rate=0.125,
):
    return mavlink.MAVLink_set_position_target_local_ned_message(1000, 1, 1, frame, mask, *p, *v, *a, yaw, yaw_rate)


@pytest.mark.parametrize(
    "mask, want",
    [
        (IGNORE_VEL | IGNORE_ACC | IGNORE_YAW_RATE, OffboardSetpoint(p_ned=(1.0, -2.0, -3.0), yaw=0.75)),
        (IGNORE_VEL | IGNORE_ACC | IGNORE_YAW | IGNORE_YAW_RATE, OffboardSetpoint(p_ned=(1.0, -2.0, -3.0))),
        (IGNORE_POS | IGNORE_ACC | IGNORE_YAW, OffboardSetpoint(v_ned=(0.5, 0.25, -0.125), yaw_rate=0.125)),
        (IGNORE_POS | IGNORE_ACC | IGNORE_YAW_RATE, OffboardSetpoint(v_ned=(0.5, 0.25, -0.125), yaw=0.75)),
        (IGNORE_ACC, OffboardSetpoint((1.0, -2.0, -3.0), (0.5, 0.25, -0.125), None, 0.75, 0.125)),
        (0, OffboardSetpoint((1.0, -2.0, -3.0), (0.5, 0.25, -0.125), (0.0, 0.0, 0.0), 0.75, 0.125)),
    ],
    ids=["position-yaw", "position", "velocity-yawrate", "velocity-yaw", "position-velocity", "all"],
)
def test_offboard_setpoint_masks(make_link, mask, want):
    link, gcs = make_link({"stream_rates_hz": QUIET})
    t0 = time.monotonic()
    gcs.send(_setpoint(mask))
    got = wait_for(lambda: link.offboard, 2.0)
    assert got is not None, link.stats()
    sp, stamp = got
    assert sp == want
    assert t0 <= stamp <= time.monotonic()
    assert link.stats()["offboard_setpoints"] == 1
    no_requests(link, 0.0)


def test_offboard_setpoints_with_a_wrong_frame_nan_or_absurd_values_are_rejected(make_link):
    link, gcs = make_link({"stream_rates_hz": QUIET})
    pos_only = IGNORE_VEL | IGNORE_ACC | IGNORE_YAW_RATE
    vel_only = IGNORE_POS | IGNORE_ACC | IGNORE_YAW
    bad = [
        _setpoint(pos_only, frame=mavlink.MAV_FRAME_BODY_NED),
        _setpoint(pos_only, frame=mavlink.MAV_FRAME_LOCAL_OFFSET_NED),
        _setpoint(pos_only, p=(NAN, 0.0, -1.0)),
        _setpoint(pos_only, yaw=float("inf")),
        _setpoint(vel_only, v=(0.0, NAN, 0.0)),
        _setpoint(pos_only, p=(2e4, 0.0, -1.0)),  # 20 km
        _setpoint(vel_only, v=(0.0, 0.0, 50.0)),  # 50 m/s
        _setpoint(IGNORE_POS | IGNORE_VEL | IGNORE_ACC),  # neither position nor velocity
    ]
    for m in bad:
        gcs.send(m)
    assert wait_for(lambda: link.stats().get("offboard_rejected", 0) == len(bad), 2.0), link.stats()
    assert link.offboard is None
    gcs.send(_setpoint(pos_only))  # a good one after them still goes through
    assert wait_for(lambda: link.offboard, 2.0)[0] == OffboardSetpoint(p_ned=(1.0, -2.0, -3.0), yaw=0.75)
    assert link.stats()["offboard_rejected"] == len(bad)


# ======================================================================================
# Signing
# ======================================================================================
@pytest.fixture
def key_file(tmp_path):
    key = random.Random(7).randbytes(32)
    path = tmp_path / "signing.key"
    path.write_bytes(key)
    return key, path


def test_signing_accepts_signed_frames_and_rejects_unsigned_and_badly_signed(make_link, key_file):
    key, path = key_file
    link, gcs = make_link({"stream_rates_hz": QUIET, "signing_key": str(path)}, key=key)
    arm = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
    gcs.command(arm, 1)
    req = take_one(link)
    assert req.payload == ArmRequest()
    link.reply(req.token, Reply(Result.ACCEPTED))
    assert gcs.ack(arm).result == mavlink.MAV_RESULT_ACCEPTED
    # unsigned, and signed with another key, from the same ground station (another link id)
    unsigned = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
    wrong = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
    sign(wrong, bytes(32), link_id=9)
    gcs.command(arm, 1, enc=unsigned)
    gcs.command(mavlink.MAV_CMD_NAV_LAND, enc=wrong)
    # a replayed signed frame (same timestamp) is refused as well
    replay = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
    sign(replay, key, link_id=7)
    replay.signing.timestamp = 1  # far in the past: an old frame
    gcs.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, enc=replay)
    assert wait_for(
        lambda: link.stats().get("rx_bad_signature", 0) == 2 and link.stats().get("rx_unsigned", 0) == 1, 2.0
    ), link.stats()
    gcs.no_ack(arm, 0.1)
    assert link.take_requests() == []
    gcs.command(mavlink.MAV_CMD_NAV_LAND)  # signed again: accepted
    assert take_one(link).payload == Land()


def test_a_forged_frame_does_not_lock_the_real_ground_station_out(make_link, key_file):
    key, path = key_file
    link, gcs = make_link({"stream_rates_hz": QUIET, "signing_key": str(path)}, key=key)
    gcs.command(mavlink.MAV_CMD_NAV_LAND)
    assert take_one(link).payload == Land()
    forged = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
    sign(forged, bytes(32), link_id=7)  # the ground station's stream, a wrong key ...
    forged.signing.timestamp += 100_000_000  # ... and a timestamp 1000 s ahead
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, enc=forged)
    assert wait_for(lambda: link.stats().get("rx_bad_signature", 0) == 1, 2.0), link.stats()
    gcs.command(mavlink.MAV_CMD_NAV_LAND)  # genuine, correctly signed
    assert take_one(link, 1.0).payload == Land()


def test_outgoing_frames_are_signed_with_the_key(make_link, key_file):
    key, path = key_file
    link, gcs = make_link({"stream_rates_hz": {**QUIET, "HEARTBEAT": 20.0}, "signing_key": str(path)}, key=key)
    gcs.keep_raw = True
    gcs.wait("HEARTBEAT")
    frames = list(gcs.raw)
    assert frames and all(f[0] == 0xFD and f[2] & mavlink.MAVLINK_IFLAG_SIGNED for f in frames)
    assert all(len(f) == 10 + f[1] + 2 + 13 for f in frames)  # header, payload, CRC, signature
    strict = mavlink.MAVLink(None)
    strict.signing.secret_key = key
    strict.signing.allow_unsigned_callback = lambda mav, msg_id: False
    other = mavlink.MAVLink(None)
    other.signing.secret_key = bytes(32)
    other.signing.allow_unsigned_callback = lambda mav, msg_id: False
    other.robust_parsing = True
    for f in frames:
        ok = strict.parse_buffer(f)
        assert ok and ok[0].get_type() == "HEARTBEAT"  # raises on a bad signature (not robust)
        assert [m.get_type() for m in other.parse_buffer(f)] == ["BAD_DATA"]
    assert strict.signing.goodsig_count == len(frames) and strict.signing.badsig_count == 0


def test_load_signing_key_reads_raw_or_hex_and_names_a_bad_file(tmp_path):
    raw = bytes(range(32))
    (tmp_path / "raw.key").write_bytes(raw)
    (tmp_path / "hex.key").write_text(raw.hex().upper() + "\n")
    assert load_signing_key(tmp_path / "raw.key") == raw
    assert load_signing_key(tmp_path / "hex.key") == raw
    missing = tmp_path / "missing.key"
    with pytest.raises(ConfigError, match="missing.key.*cannot be read"):
        load_signing_key(missing)
    (tmp_path / "short.key").write_bytes(b"0123456789")
    with pytest.raises(ConfigError, match=r"short\.key.*32 bytes.*got 10 bytes"):
        load_signing_key(tmp_path / "short.key")
    (tmp_path / "badhex.key").write_text("zz" * 32)  # 64 characters, not hex, not 32 bytes
    with pytest.raises(ConfigError, match="badhex.key"):
        load_signing_key(tmp_path / "badhex.key")
    with pytest.raises(ConfigError, match="missing.key"):  # the link refuses to start without its key
        GcsLink(gcs_config_from_dict({"endpoints": [], "signing_key": str(missing)}), ParamStore(CP))


def test_onboard_cli_with_a_missing_signing_key_exits_2_with_one_line(tmp_path):
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "uam_fc.onboard",
            "--signing-key",
            "/nonexistent/uam-fc-signing.key",
            "--gcs",
            "udp://127.0.0.1:9?bind=127.0.0.1:0",
            "--realtime",
            "--connect-timeout",
            "1",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2, (p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("uam-fc: ") and "/nonexistent/uam-fc-signing.key" in lines[0]
    assert "Traceback" not in p.stderr and p.stdout == ""


# ======================================================================================
# Configuration
# ======================================================================================
@pytest.mark.parametrize(
    "url, words",
    [
        ("tcp://127.0.0.1:14550", "scheme"),
        ("udp://127.0.0.1", "HOST:PORT"),
        ("udp://127.0.0.1:port", "not a number"),
        ("udp://127.0.0.1:70000", "outside 0..65535"),
        ("udp://127.0.0.1:14550?baud=57600", "unknown option"),
        ("udp://127.0.0.1:14550?bind=127.0.0.1", "bind"),
        ("udpin://127.0.0.1:14550?bind=127.0.0.1:0", "bind= is for udp://"),
    ],
    ids=["scheme", "no-port", "port-text", "port-range", "option", "bind-no-port", "udpin-bind"],
)
def test_bad_endpoint_urls_fail_naming_the_key(url, words):
    with pytest.raises(ConfigError) as exc:
        gcs_config_from_dict({"endpoints": ["udp://127.0.0.1:14550", url]}, "gcs.yaml")
    msg = str(exc.value)
    assert msg.startswith("gcs.yaml: endpoints[1]:"), msg
    assert words in msg and url in msg, msg


def test_other_config_errors_name_the_key():
    for data, key in (
        ({"endpoints": "udp://127.0.0.1:1"}, "endpoints"),
        ({"system_id": 0}, "system_id"),
        ({"stream_rates_hz": {"ATTITUDE": -1}}, "stream_rates_hz.ATTITUDE"),
        ({"stream_rates_hz": {"RAW_IMU": 10}}, "RAW_IMU"),
        ({"bogus": 1}, "bogus"),
        ({"request_queue": 0}, "request_queue"),
    ):
        with pytest.raises(ConfigError, match=key.replace(".", r".")):
            gcs_config_from_dict(data, "gcs.yaml")


def test_a_taken_fixed_bind_port_falls_back_to_an_ephemeral_one():
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        gcs = Gcs()
        try:
            cfg = gcs_config_from_dict(
                {
                    "endpoints": [f"udp://127.0.0.1:{gcs.port}?bind=127.0.0.1:{port}"],
                    "stream_rates_hz": {**QUIET, "HEARTBEAT": 20.0},
                }
            )
            link = GcsLink(cfg, ParamStore(CP))
            try:
                ((host, got),) = link.local_addresses()
                assert host == "127.0.0.1" and got not in (0, port)
                assert link.stats()["bind_fallback"] == 1
                link.start()
                gcs.wait("HEARTBEAT", timeout=1.0)  # and it works
            finally:
                link.close()
            # a udpin endpoint has no fallback: it must listen where it is told
            with pytest.raises(OSError, match=f"udpin://127.0.0.1:{port}.*cannot bind"):
                GcsLink(gcs_config_from_dict({"endpoints": [f"udpin://127.0.0.1:{port}"]}), ParamStore(CP))
        finally:
            gcs.close()
    finally:
        busy.close()


def test_udpin_endpoint_answers_whoever_talks():
    port = Gcs()  # only to reserve a free port number
    free = port.port
    port.close()
    cfg = gcs_config_from_dict(
        {"endpoints": [f"udpin://127.0.0.1:{free}"], "stream_rates_hz": {**QUIET, "HEARTBEAT": 20.0}}
    )
    link = GcsLink(cfg, ParamStore(CP))
    gcs = Gcs()
    try:
        link.start()
        gcs.link_addr = ("127.0.0.1", free)
        assert gcs.drain(0.1) == []  # nobody to talk to yet
        gcs.send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
        gcs.wait("HEARTBEAT", timeout=1.0)
        assert link.stats()["peers"] == 1 and link.stats()["rx_heartbeats"] == 1
    finally:
        link.close()
        gcs.close()


# ======================================================================================
# Robustness
# ======================================================================================
@pytest.mark.wallclock
def test_garbage_never_kills_the_link_thread(make_link):
    link, gcs = make_link({"stream_rates_hz": {**QUIET, "HEARTBEAT": 20.0}})
    rng = random.Random(1234)
    valid = bytes(
        mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0).pack(
            mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        )
    )
    bad_crc = bytearray(valid)
    bad_crc[-1] ^= 0x55
    bad_flags = bytearray(valid)
    bad_flags[2] = 0x80  # an incompat flag nobody knows
    bad_len = bytearray(valid)
    bad_len[1] = 3  # claims a 3-byte payload: the CRC no longer matches
    unknown_id = bytearray(valid)
    unknown_id[7:10] = (0xFF, 0xFF, 0x00)  # message 65535: not in the dialect, CRC extra unknown
    v1 = bytes(
        mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(
            mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        )
    )
    garbage = [bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))) for _ in range(60)]
    garbage += [
        bytes(bad_crc),
        bytes(bad_flags),
        bytes(bad_len),
        bytes(unknown_id),
        b"\xfd",
        b"\xfe\x09",
        b"\x00" * 4000,
        b"\xfd" * 280,
        bytes(valid[:12]),
        bytes(valid[:-1]),
        v1[:5],
    ]
    for g in garbage:
        gcs.send_raw(g)
    gcs.send_raw(valid)  # a good frame at the end is still understood
    req = take_one(link, 3.0)
    assert req.payload == Land()
    st = link.stats()
    assert st["rx_bad"] >= 60 + 3, st  # every random datagram, the bad CRC / flags / length at least
    assert link.error is None and link.alive
    # heartbeats keep coming at their rate
    gcs.drain(0.05)
    n = sum(m.get_type() == "HEARTBEAT" for _, m in gcs.collect(0.5))
    assert n >= 4, n
    # a frame cut short does not take the next datagram with it (each datagram parses alone)
    gcs.send_raw(valid[:20])
    gcs.send_raw(valid)
    assert take_one(link, 2.0).payload == Land()
    assert link.error is None and "thread_errors" not in link.stats()


@pytest.mark.wallclock
def test_a_flood_is_bounded_by_the_frame_budget(make_link):
    link, gcs = make_link({"stream_rates_hz": {**QUIET, "HEARTBEAT": 20.0}, "max_rx_frames_per_s": 100})
    hb = bytes(
        mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(
            mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        )
    )
    t0 = time.monotonic()
    for _ in range(400):
        gcs.send_raw(hb)
    assert wait_for(lambda: link.stats().get("rx_dropped_rate", 0) >= 200, 3.0), link.stats()
    st, elapsed = link.stats(), time.monotonic() - t0
    assert st["rx_datagrams"] <= 100 + 100 * elapsed + 5, (st, elapsed)  # the initial budget + the refill
    assert st["rx_heartbeats"] == st["rx_datagrams"]  # what was let in was parsed
    gcs.wait("HEARTBEAT", timeout=1.0)


def test_the_receive_budget_is_a_token_bucket_in_scripted_time():
    b = RxBudget(4.0, now_s=10.0)
    assert [b.take(10.0) for _ in range(5)] == [True] * 4 + [False]  # starts full: a burst of 4
    assert b.take(10.125) is False  # half a token refilled
    assert b.take(10.25) is True  # one whole token
    assert [b.take(20.0) for _ in range(5)] == [True] * 4 + [False]  # a long silence refills no more than 4


def test_the_link_is_the_ground_station_the_onboard_loop_talks_to(make_link):
    link, _ = make_link({"stream_rates_hz": QUIET})
    assert isinstance(link, GroundStation)


def test_unsigned_commands_from_beyond_loopback_are_warned_of(tmp_path):
    from uam_fc.gcs.config import exposure_warning, load_gcs_config

    w = exposure_warning(load_gcs_config(None))  # the shipped file: PX4's 0.0.0.0 binds, no signing
    assert w is not None and "0.0.0.0:18570" in w and "0.0.0.0:14580" in w and "docs/deploy.md" in w
    local = gcs_config_from_dict(
        {"endpoints": ["udp://127.0.0.1:14550?bind=127.0.0.1:18570", "udpin://127.0.0.1:14551"]}
    )
    assert exposure_warning(local) is None
    key = tmp_path / "key"
    key.write_bytes(bytes(range(32)))
    assert exposure_warning(gcs_config_from_dict({"signing_key": str(key)})) is None
    # a udp:// endpoint without bind= binds every interface
    assert "0.0.0.0:0" in exposure_warning(gcs_config_from_dict({"endpoints": ["udp://192.0.2.10:14550"]}))
