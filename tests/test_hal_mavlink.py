"""MAVLink vehicle link over real TCP loopback, checked against pymavlink's own parser.

Only 127.0.0.1; ports chosen by the kernel (bind to port 0). Every socket and link is
closed by fixtures; every wait is bounded.
"""

from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from uam_fc.geometry import quat_from_euler
from uam_fc.hal.base import LinkEncodeError, LinkError, LinkStats, PlantVehicleLink, VehicleLink
from uam_fc.hal.inproc import InprocBus
from uam_fc.hal.mavlink_codec import HIL_SENSOR_IMU_FIELDS
from uam_fc.hal.mavlink_plant import MavlinkPlantVehicleLink
from uam_fc.hal.mavlink_vehicle import MavlinkVehicleLink
from uam_fc.hal.uri import open_plant_vehicle_link, open_vehicle_link, parse_link_uri
from uam_fc.messages import ActuatorCommand, ImuSample, VehicleState

import helpers

TIMEOUT = 3.0
F32 = 1e-6  # relative float32 tolerance for values of order 1..10


# ------------------------------------------------------------------ helpers


def rotmat_from_quat(q):
    """R_ned_frd written out independently of uam_fc.geometry."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def sample_state(t=1.234567):
    return VehicleState(
        t_s=t,
        p_ned=np.array([1.5, -2.25, -3.0]),
        v_ned=np.array([0.8, -0.3, 0.2]),
        q_wxyz=quat_from_euler(0.2, -0.1, 1.3),
        omega_frd=np.array([0.05, -0.02, 0.3]),
    )


def sample_imu(t=1.234567):
    return ImuSample(
        t_s=t,
        omega_frd=np.array([0.05, -0.02, 0.3]),
        specific_force_frd=np.array([0.4, -0.1, -9.7]),
    )


def until(cond, step, timeout=TIMEOUT, what="condition"):
    """:func:`helpers.until`, calling ``step`` (a poll of the link) between the tries."""
    helpers.until(cond, step, timeout, what)


def poll_count(fc, n, timeout=TIMEOUT):
    out = []
    deadline = time.monotonic() + timeout
    while len(out) < n and time.monotonic() < deadline:
        out += fc.poll(0.05)
    return out


class Encoder:
    """A pymavlink encoder that numbers frames like a real sender."""

    def __init__(self, sysid, compid):
        self.mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)

    def frame(self, msg, v1=False) -> bytes:
        buf = msg.pack(self.mav, force_mavlink1=v1)
        self.mav.seq = (self.mav.seq + 1) % 256
        return buf

    def imu(self, t_us, acc=(0.1, 0.2, -9.8), gyro=(0.01, 0.02, 0.03), fields=0x3F):
        return self.frame(self.mav.hil_sensor_encode(t_us, *acc, *gyro, 0, 0, 0, 0, 0, 0, 0, fields, 0))

    def odom(self, t_us, pos=(1.0, 2.0, 3.0), q=(1.0, 0, 0, 0), frame=1, child=12):
        return self.frame(
            self.mav.odometry_encode(
                t_us,
                frame,
                child,
                *pos,
                list(q),
                0.1,
                0.2,
                0.3,
                0.0,
                0.0,
                0.0,
                [math.nan] * 21,
                [math.nan] * 21,
                0,
                0,
            )  # fmt: skip
        )

    def actuators(
        self,
        t_us,
        motors=(0.1, 0.2, 0.3, 0.4),
        mode=mavlink2.MAV_MODE_FLAG_SAFETY_ARMED | mavlink2.MAV_MODE_FLAG_HIL_ENABLED,
        flags=mavlink2.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP,
    ):
        return self.frame(self.mav.hil_actuator_controls_encode(t_us, list(motors) + [0.0] * 12, mode, flags))

    def heartbeat(self, v1=False):
        return self.frame(self.mav.heartbeat_encode(2, 12, 0, 0, 4), v1=v1)


def read_frames(sock, n, timeout=TIMEOUT):
    """Parse ``n`` messages from a raw socket with pymavlink's own parser."""
    parser = mavlink2.MAVLink(None)
    out = []
    sock.settimeout(0.1)
    deadline = time.monotonic() + timeout
    while len(out) < n and time.monotonic() < deadline:
        try:
            data = sock.recv(4096)
        except TimeoutError:
            continue
        if not data:
            break
        out += parser.parse_buffer(data) or []
    return out


@pytest.fixture
def closer():
    """Closes everything registered with it, whatever the test outcome."""
    items = []
    yield items.append
    for it in reversed(items):
        try:
            it.close()
        except Exception:
            pass


def connect_pair(closer, **fc_kwargs):
    plant = MavlinkPlantVehicleLink(port=0)
    closer(plant)
    fc = MavlinkVehicleLink(port=plant.port, backoff_initial_s=0.01, backoff_max_s=0.1, **fc_kwargs)
    closer(fc)
    until(lambda: fc.connected, lambda: fc.poll(0.01), what="controller connect")
    assert plant.wait_connected(TIMEOUT)
    return plant, fc


def raw_plant(closer):
    """A bare listening socket standing in for the plant."""
    srv = socket.create_server(("127.0.0.1", 0))
    srv.settimeout(TIMEOUT)
    closer(srv)
    return srv


def accept_fc(closer, srv, fc):
    until(lambda: fc.connected, lambda: fc.poll(0.01), what="controller connect")
    conn, _ = srv.accept()
    closer(conn)
    return conn


# ------------------------------------------------------ wire format, both ways


def test_plant_frames_follow_the_mavlink_definitions(closer):
    plant = MavlinkPlantVehicleLink(port=0)
    closer(plant)
    client = socket.create_connection(("127.0.0.1", plant.port), timeout=TIMEOUT)
    closer(client)
    assert plant.wait_connected(TIMEOUT)
    s, imu = sample_state(), sample_imu()
    assert plant.send_state(s) and plant.send_imu(imu)
    plant.notify_reset()
    assert plant.send_state(s)
    odom, sens, odom2 = read_frames(client, 3)

    assert odom.get_type() == "ODOMETRY" and sens.get_type() == "HIL_SENSOR"
    for m in (odom, sens):
        assert m.get_msgbuf()[0] == 0xFD  # MAVLink 2
        assert (m.get_srcSystem(), m.get_srcComponent()) == (1, 200)
    assert odom.time_usec == sens.time_usec == 1_234_567
    assert odom.frame_id == mavlink2.MAV_FRAME_LOCAL_NED
    assert odom.child_frame_id == mavlink2.MAV_FRAME_BODY_FRD
    assert [odom.x, odom.y, odom.z] == pytest.approx(s.p_ned, rel=F32)
    assert odom.q == pytest.approx(s.q_wxyz, abs=1e-7)
    # twist in the child frame (body FRD): v_frd = R_ned_frd^T v_ned
    v_frd = rotmat_from_quat(s.q_wxyz).T @ s.v_ned
    assert [odom.vx, odom.vy, odom.vz] == pytest.approx(v_frd, abs=1e-6)
    assert not np.allclose(v_frd, s.v_ned, atol=0.05)  # the rotation is not trivial
    assert [odom.rollspeed, odom.pitchspeed, odom.yawspeed] == pytest.approx(s.omega_frd)
    assert math.isnan(odom.pose_covariance[0]) and math.isnan(odom.velocity_covariance[0])
    assert odom.estimator_type == mavlink2.MAV_ESTIMATOR_TYPE_MOCAP
    assert (odom.reset_counter, odom2.reset_counter) == (0, 1)

    assert [sens.xacc, sens.yacc, sens.zacc] == pytest.approx(imu.specific_force_frd, rel=F32)
    assert [sens.xgyro, sens.ygyro, sens.zgyro] == pytest.approx(imu.omega_frd, rel=F32)
    assert sens.fields_updated == HIL_SENSOR_IMU_FIELDS == 0x3F
    assert [sens.xmag, sens.abs_pressure, sens.temperature] == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("lockstep", [True, False])
def test_controller_frames_follow_the_mavlink_definitions(closer, lockstep):
    srv = raw_plant(closer)
    fc = MavlinkVehicleLink(port=srv.getsockname()[1], lockstep=lockstep)
    closer(fc)
    conn = accept_fc(closer, srv, fc)
    assert fc.send_actuators(ActuatorCommand(0.5, np.array([0.0, 0.25, 0.5, 1.0]), armed=True))
    assert fc.send_actuators(ActuatorCommand(0.502, np.array([0.1, 0.1, 0.1, 0.1]), armed=False))
    armed, disarmed = read_frames(conn, 2)
    for m in (armed, disarmed):
        assert m.get_type() == "HIL_ACTUATOR_CONTROLS"
        assert m.get_msgbuf()[0] == 0xFD
        assert (m.get_srcSystem(), m.get_srcComponent()) == (1, 1)
        assert m.controls[4:] == [0.0] * 12
        assert m.mode & mavlink2.MAV_MODE_FLAG_HIL_ENABLED
        assert m.flags == (mavlink2.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP if lockstep else 0)
    assert (armed.time_usec, disarmed.time_usec) == (500_000, 502_000)
    assert armed.controls[:4] == pytest.approx([0.0, 0.25, 0.5, 1.0])
    assert armed.mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    assert not disarmed.mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    assert disarmed.controls[:4] == pytest.approx([0.1] * 4, rel=F32)


def test_round_trip_through_both_links(closer):
    plant, fc = connect_pair(closer)
    assert isinstance(fc, VehicleLink) and isinstance(plant, PlantVehicleLink)
    s, imu = sample_state(t=12.000125), sample_imu(t=12.000125)
    plant.send_imu(imu)
    plant.send_state(s)
    got = poll_count(fc, 2)
    assert [type(m) for m in got] == [ImuSample, VehicleState]
    gi, gs = got
    assert gi.t_s == gs.t_s and round(gs.t_s * 1e6) == 12_000_125
    assert gi.specific_force_frd == pytest.approx(imu.specific_force_frd, rel=F32)
    assert gi.omega_frd == pytest.approx(imu.omega_frd, rel=F32)
    assert gs.p_ned == pytest.approx(s.p_ned, rel=F32)
    assert gs.v_ned == pytest.approx(s.v_ned, abs=2e-6)  # NED -> FRD -> NED
    assert gs.q_wxyz == pytest.approx(s.q_wxyz, abs=1e-7)
    assert np.linalg.norm(gs.q_wxyz) == pytest.approx(1.0, abs=1e-12)
    assert gs.omega_frd == pytest.approx(s.omega_frd, rel=F32)
    assert fc.reset_counter == 0

    for k, armed in enumerate([True, False, True]):
        assert fc.send_actuators(ActuatorCommand(0.002 * k, np.array([0.1, 0.2, 0.3, 0.4]), armed))
    cmds = [plant.wait_actuators(TIMEOUT) for _ in range(3)]
    assert [c.armed for c in cmds] == [True, False, True]
    assert [round(c.t_s * 1e6) for c in cmds] == [0, 2000, 4000]
    assert cmds[0].motors == pytest.approx([0.1, 0.2, 0.3, 0.4], rel=F32)
    assert plant.peer_lockstep is True
    assert plant.wait_actuators(0.02) is None

    fs, ps = fc.stats(), plant.stats()
    assert (fs.received, fs.sent, ps.received, ps.sent) == (2, 3, 3, 2)
    assert fs.last_rx_t_s == pytest.approx(12.000125)
    assert fs.lost == ps.lost == 0 and fs.dropped_malformed == ps.dropped_malformed == 0


def test_lockstep_exchange_keeps_order(closer):
    plant, fc = connect_pair(closer)
    for k in range(200):
        plant.send_imu(ImuSample(k * 0.002, np.zeros(3), np.array([0.0, 0.0, -9.81])))
        (imu,) = poll_count(fc, 1)
        assert round(imu.t_s * 1e6) == k * 2000
        fc.send_actuators(ActuatorCommand(imu.t_s, np.full(4, 0.5), True))
        cmd = plant.wait_actuators(TIMEOUT)
        assert cmd is not None and round(cmd.t_s * 1e6) == k * 2000
    assert fc.stats().received == plant.stats().received == 200


# ------------------------------------------------------------ hostile input


def test_garbage_crc_sysid_nan_and_version_errors_are_dropped_and_counted(closer):
    srv = raw_plant(closer)
    fc = MavlinkVehicleLink(port=srv.getsockname()[1])
    closer(fc)
    conn = accept_fc(closer, srv, fc)
    plant_enc, stranger = Encoder(1, 200), Encoder(42, 200)

    def corrupt(frame: bytes) -> bytes:
        return frame[:-1] + bytes([frame[-1] ^ 0xFF])  # last CRC byte

    frames = [
        b"\x00garbage\x01\x02",  # run 1: no start byte at all
        plant_enc.imu(1_000_000),  # valid
        corrupt(plant_enc.odom(1_500_000)),  # run 2: bad CRC (its seq number is lost too)
        plant_enc.odom(2_000_000),  # valid
        stranger.imu(2_100_000),  # wrong system id
        plant_enc.imu(2_200_000, acc=(math.nan, 0.0, -9.8)),  # non-finite
        plant_enc.odom(2_300_000, pos=(1.0, math.inf, 0.0)),  # non-finite
        plant_enc.heartbeat(v1=True),  # MAVLink 1 (its seq is skipped as well)
        plant_enc.heartbeat(),  # well-formed but not for us: ignored
        plant_enc.odom(2_400_000, q=(2.0, 0.0, 0.0, 0.0)),  # not a unit quaternion
        plant_enc.odom(2_500_000, frame=mavlink2.MAV_FRAME_BODY_FRD),  # pose frame
        plant_enc.imu(2_600_000, fields=0),  # accel/gyro not marked updated
        # run 3: a start byte declaring a 255-byte payload, then a valid frame and
        # nothing else: pymavlink's parser would wait for 267 bytes and lose it
        b"\xfd\xff\x00" + bytes(7),
        plant_enc.imu(3_000_000),
    ]
    conn.sendall(b"".join(frames))
    got = poll_count(fc, 3)
    assert [(type(m).__name__, round(m.t_s * 1e6)) for m in got] == [
        ("ImuSample", 1_000_000),
        ("VehicleState", 2_000_000),
        ("ImuSample", 3_000_000),
    ]
    assert fc.poll(0.05) == []
    st = fc.stats()
    assert st.received == 3
    assert st.dropped_malformed == 3
    assert st.dropped_wrong_sysid == 1
    assert st.dropped_nonfinite == 2
    assert st.dropped_wrong_version == 1
    assert st.dropped_invalid == 3
    assert st.ignored == 1
    assert st.lost == 2  # the corrupted frame and the MAVLink 1 frame
    assert st.bytes_discarded == len(frames[0]) + len(frames[2]) + 10
    assert fc.connected


def test_partial_frames_across_polls_and_byte_by_byte(closer):
    srv = raw_plant(closer)
    fc = MavlinkVehicleLink(port=srv.getsockname()[1])
    closer(fc)
    conn = accept_fc(closer, srv, fc)
    enc = Encoder(1, 200)
    frame = enc.odom(7_000_000)
    conn.sendall(frame[:5])
    assert fc.poll(0.05) == []
    conn.sendall(frame[5:30])
    assert fc.poll(0.05) == []
    conn.sendall(frame[30:])
    (m,) = poll_count(fc, 1)
    assert round(m.t_s * 1e6) == 7_000_000
    got = []
    frame = enc.imu(8_000_000)
    for i in range(len(frame)):
        conn.sendall(frame[i : i + 1])
        got += fc.poll(0.001)
        if i < len(frame) - 1:
            assert got == []  # nothing before the last byte is in
    got += poll_count(fc, 1 - len(got))
    (m,) = got
    assert isinstance(m, ImuSample) and round(m.t_s * 1e6) == 8_000_000
    assert fc.stats().dropped_malformed == 0


def test_plant_drops_bad_actuator_frames(closer):
    plant = MavlinkPlantVehicleLink(port=0)
    closer(plant)
    client = socket.create_connection(("127.0.0.1", plant.port), timeout=TIMEOUT)
    closer(client)
    assert plant.wait_connected(TIMEOUT)
    fc_enc, stranger = Encoder(1, 1), Encoder(9, 1)
    client.sendall(
        stranger.actuators(1)
        + fc_enc.actuators(2, motors=(0.1, math.nan, 0.1, 0.1))
        + fc_enc.actuators(3, motors=(0.1, 1.5, 0.1, 0.1))
        + b"\xfe\x01\x02junk"
        + fc_enc.actuators(4, mode=32, flags=0)
    )
    cmd = plant.wait_actuators(TIMEOUT)
    assert cmd is not None and round(cmd.t_s * 1e6) == 4 and cmd.armed is False
    assert plant.peer_lockstep is False
    assert plant.wait_actuators(0.05) is None
    st = plant.stats()
    assert (st.received, st.dropped_wrong_sysid, st.dropped_nonfinite, st.dropped_invalid) == (
        1, 1, 1, 1,
    )  # fmt: skip
    assert st.dropped_malformed == 1


# ------------------------------------------------------ connection handling


def test_controller_started_first_then_plant_restarts(closer):
    probe = socket.create_server(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # nobody listens on `port` now
    fc = MavlinkVehicleLink(port=port, backoff_initial_s=0.01, backoff_max_s=0.1)
    closer(fc)
    t0 = time.monotonic()
    assert fc.poll(0.2) == []
    assert 0.19 <= time.monotonic() - t0 < TIMEOUT
    assert not fc.connected
    assert fc.send_actuators(ActuatorCommand(0.0, np.zeros(4), False)) is False
    assert fc.stats().send_failed == 1

    plant1 = MavlinkPlantVehicleLink(port=port)
    closer(plant1)
    until(lambda: fc.connected, lambda: fc.poll(0.01), what="first connect")
    assert plant1.wait_connected(TIMEOUT)
    plant1.send_imu(sample_imu(1.0))
    assert len(poll_count(fc, 1)) == 1

    plant1.close()  # plant process dies
    until(lambda: not fc.connected, lambda: fc.poll(0.01), what="disconnect noticed")
    plant2 = MavlinkPlantVehicleLink(port=port)  # and comes back on the same port
    closer(plant2)
    until(lambda: fc.connected, lambda: fc.poll(0.01), what="reconnect")
    assert plant2.wait_connected(TIMEOUT)
    plant2.send_imu(sample_imu(2.0))
    (m,) = poll_count(fc, 1)
    assert m.t_s == pytest.approx(2.0)
    fc.send_actuators(ActuatorCommand(2.0, np.full(4, 0.3), True))
    assert plant2.wait_actuators(TIMEOUT) is not None
    assert fc.stats().connects == 2


def test_restarted_controller_replaces_the_old_connection(closer):
    plant, fc1 = connect_pair(closer)
    fc2 = MavlinkVehicleLink(port=plant.port)
    closer(fc2)
    until(lambda: fc2.connected, lambda: fc2.poll(0.01), what="second controller")
    until(lambda: plant.stats().connects == 2, lambda: plant.poll_actuators(), what="accept")
    plant.send_imu(sample_imu(5.0))
    assert len(poll_count(fc2, 1)) == 1
    until(lambda: not fc1.connected, lambda: fc1.poll(0.01), what="old connection closed")


def test_plant_send_without_controller_and_listen_errors(closer):
    plant = MavlinkPlantVehicleLink(port=0)
    closer(plant)
    assert not plant.connected
    assert plant.send_imu(sample_imu()) is False
    assert plant.stats().send_failed == 1
    assert plant.wait_connected(0.02) is False
    with pytest.raises(LinkError, match="cannot listen"):
        MavlinkPlantVehicleLink(port=plant.port)  # already in use by a listener


def test_outgoing_messages_are_validated(closer):
    plant, fc = connect_pair(closer)
    with pytest.raises(LinkEncodeError):
        fc.send_actuators(ActuatorCommand(0.0, np.array([0.1, math.nan, 0.1, 0.1])))
    with pytest.raises(LinkEncodeError):
        fc.send_actuators(ActuatorCommand(0.0, np.array([0.1, 1.2, 0.1, 0.1])))
    with pytest.raises(LinkEncodeError):
        fc.send_actuators(ActuatorCommand(-1.0, np.zeros(4)))
    with pytest.raises(LinkEncodeError):
        fc.send_actuators(ActuatorCommand(0.0, np.zeros(3)))
    bad_q = VehicleState(0.0, np.zeros(3), np.zeros(3), np.array([0.5, 0, 0, 0]), np.zeros(3))
    with pytest.raises(LinkEncodeError):
        plant.send_state(bad_q)
    with pytest.raises(LinkEncodeError):
        plant.send_imu(ImuSample(0.0, np.array([0.0, math.inf, 0.0]), np.zeros(3)))
    assert fc.stats().sent == 0 and plant.stats().sent == 0
    fc.close()
    with pytest.raises(LinkError):
        fc.send_actuators(ActuatorCommand(0.0, np.zeros(4)))
    assert fc.poll(0.0) == []


# ---------------------------------------------------------------------- tlog

_READ_TLOG = r"""
import json, sys
from pymavlink import mavutil
out = []
for path in sys.argv[1:]:
    m = mavutil.mavlink_connection(path, dialect="common")
    rows = []
    while True:
        msg = m.recv_match(blocking=False)
        if msg is None:
            break
        rows.append([msg.get_type(), getattr(msg, "time_usec", None), msg._timestamp])
    out.append(rows)
print(json.dumps(out))
"""


def test_tlog_of_both_sides_is_readable_by_pymavlink(closer, tmp_path):
    fc_log, plant_log = tmp_path / "fc.tlog", tmp_path / "plant.tlog"
    plant = MavlinkPlantVehicleLink(port=0, tlog_path=plant_log)
    closer(plant)
    fc = MavlinkVehicleLink(port=plant.port, tlog_path=fc_log)
    closer(fc)
    until(lambda: fc.connected, lambda: fc.poll(0.01))
    assert plant.wait_connected(TIMEOUT)
    wall0 = time.time_ns() * 1e-9
    for k in range(5):
        plant.send_imu(sample_imu(k * 0.01))
        plant.send_state(sample_state(k * 0.01))
        assert len(poll_count(fc, 2)) == 2
        fc.send_actuators(ActuatorCommand(k * 0.01, np.full(4, 0.5), True))
        assert plant.wait_actuators(TIMEOUT) is not None
    fc.close()
    plant.close()
    wall1 = time.time_ns() * 1e-9

    # a fresh interpreter: mavutil switches process-global dialect state when reading
    env = dict(os.environ, MAVLINK20="1")
    res = subprocess.run(
        [sys.executable, "-c", _READ_TLOG, str(fc_log), str(plant_log)],
        capture_output=True, text=True, timeout=60, env=env, check=True,
    )  # fmt: skip
    fc_rows, plant_rows = json.loads(res.stdout)
    per_step = ("HIL_SENSOR", "ODOMETRY", "HIL_ACTUATOR_CONTROLS")
    expected = [(name, k) for k in range(5) for name in per_step]
    for rows in (fc_rows, plant_rows):
        assert [(r[0], round(r[1] / 10_000)) for r in rows] == expected
        stamps = [r[2] for r in rows]
        assert stamps == sorted(stamps)
        assert wall0 - 1.0 <= stamps[0] and stamps[-1] <= wall1 + 1.0


# ------------------------------------------------------- URIs and inproc


def test_uri_selects_mavlink_backend_and_rejects_bad_uris(closer, tmp_path):
    plant = open_plant_vehicle_link("mavlink+tcp://127.0.0.1:0?fc_sysid=3")
    closer(plant)
    assert isinstance(plant, MavlinkPlantVehicleLink)
    fc = open_vehicle_link(f"mavlink+tcp://127.0.0.1:{plant.port}?sysid=3&lockstep=false&tlog={tmp_path / 'a.tlog'}")
    closer(fc)
    until(lambda: fc.connected, lambda: fc.poll(0.01))
    assert plant.wait_connected(TIMEOUT)
    fc.send_actuators(ActuatorCommand(0.0, np.zeros(4), True))
    assert plant.wait_actuators(TIMEOUT) is not None  # sysid 3 accepted by fc_sysid=3
    assert plant.peer_lockstep is False
    assert (tmp_path / "a.tlog").stat().st_size > 0

    for bad, match in [
        ("serial:///dev/ttyS0", "unknown link scheme"),
        ("mavlink+tcp://127.0.0.1:4560?sysidd=1", "unknown parameter"),
        ("mavlink+tcp://127.0.0.1:4560?sysid=x", "must be an integer"),
        ("mavlink+tcp://127.0.0.1:99999", "out of range"),
        ("zenoh://127.0.0.1:7447", "does not carry vehicle links"),
        ("inproc://", "needs a channel name"),
        ("inproc://uam", "InprocBus"),
        ("127.0.0.1:4560", "unknown link scheme"),
        ("", "not a link URI"),
    ]:
        with pytest.raises(ValueError, match=match):
            open_vehicle_link(bad)
    u = parse_link_uri("mavlink+tcp://10.0.0.2:4561?tlog=x.tlog")
    assert (u.scheme, u.host, u.port) == ("mavlink+tcp", "10.0.0.2", 4561)
    assert u.params == {"tlog": ["x.tlog"]}


@pytest.fixture(params=["inproc", "mavlink"])
def vehicle_pair(request, closer):
    """(controller, plant) vehicle links of each backend, for interface conformance."""
    if request.param == "inproc":
        bus = InprocBus(queue_len=8)
        fc = open_vehicle_link("inproc://uam", bus=bus)
        plant = open_plant_vehicle_link("inproc://uam", bus=bus)
        closer(fc)
        closer(plant)
        return fc, plant
    plant, fc = connect_pair(closer)
    return fc, plant


def test_backends_behave_alike(vehicle_pair):
    fc, plant = vehicle_pair
    assert isinstance(fc, VehicleLink) and isinstance(plant, PlantVehicleLink)
    assert fc.connected and plant.connected
    s = sample_state(0.5)
    assert plant.send_state(s) and plant.send_imu(sample_imu(0.5))
    got = poll_count(fc, 2)
    assert [type(m) for m in got] == [VehicleState, ImuSample]
    assert got[0].v_ned == pytest.approx(s.v_ned, abs=2e-6)
    assert fc.send_actuators(ActuatorCommand(0.5, np.array([0.2, 0.3, 0.4, 0.5]), True))
    cmd = plant.wait_actuators(TIMEOUT)
    assert cmd.armed and cmd.motors == pytest.approx([0.2, 0.3, 0.4, 0.5], rel=F32)
    assert plant.poll_actuators() == [] and plant.wait_actuators(0.01) is None
    with pytest.raises(LinkEncodeError):
        fc.send_actuators(ActuatorCommand(0.5, np.array([0.2, 0.3, 0.4, 1.5])))
    assert fc.stats().received == 2 and plant.stats().received == 1


def test_last_rx_monotonic_s_is_the_stats_value_without_a_snapshot(vehicle_pair):
    """Part of the VehicleLink protocol: None before any message, then the local
    monotonic time of the last accepted one, equal to what stats() reports."""
    fc, plant = vehicle_pair
    members = dict(
        connected=True, poll=lambda t=0.0: [], send_actuators=lambda c: True, stats=LinkStats, close=lambda: None
    )
    assert not isinstance(type("NoRxTime", (), members)(), VehicleLink)
    assert isinstance(type("WithRxTime", (), {**members, "last_rx_monotonic_s": None})(), VehicleLink)
    assert fc.last_rx_monotonic_s is None and fc.stats().last_rx_monotonic_s is None
    before = time.monotonic()
    assert plant.send_imu(sample_imu(0.5))
    assert len(poll_count(fc, 1)) == 1
    got = fc.last_rx_monotonic_s
    assert got is not None and before <= got <= time.monotonic()
    assert got == fc.stats().last_rx_monotonic_s


def test_inproc_queue_is_bounded_and_copies_messages(closer):
    bus = InprocBus(queue_len=8)
    fc, plant = bus.vehicle_links("v")
    assert bus.vehicle_links("v") == (fc, plant)  # same channel by name
    imu = sample_imu(0.0)
    for k in range(20):
        plant.send_imu(ImuSample(k * 0.01, imu.omega_frd, imu.specific_force_frd))
    imu.omega_frd[0] = 99.0  # mutating the sender's array after sending changes nothing
    got = fc.poll()
    assert [round(m.t_s * 100) for m in got] == list(range(12, 20))
    assert got[0].omega_frd[0] == pytest.approx(0.05)
    st = fc.stats()
    assert (st.received, st.dropped_overflow) == (20, 12)
    plant.close()
    assert fc.send_actuators(ActuatorCommand(0.0, np.zeros(4))) is False
    assert not fc.connected
