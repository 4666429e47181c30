"""uam_fc.gcs.mission_protocol and uam_fc.gcs.mission_items.

Every message crosses a real MAVLink 2 encoder/decoder pair (pymavlink, loopback in memory):
the ground station's messages are packed by a pymavlink ``MAVLink`` instance with the GCS's
system id and decoded as the vehicle would receive them; the server's answers are packed
with the vehicle's ids and decoded on the GCS side, so field types, float32 rounding and
extension fields are those of the wire.

Checked: upload (takeoff + 3 waypoints + RTL) and download round trip, legacy MISSION_ITEM /
MISSION_REQUEST, retries on a lost request, timeout cancel, out-of-order and duplicate items,
a lost final ACK, clear (CLEAR_ALL and count 0), fence/rally, a denied concurrent upload,
addressing, NO_SPACE, set current; every error kind of the conversion and its
MAV_MISSION_RESULT (directly and through an upload); a MAVSDK-style mission (DO_CHANGE_SPEED
+ 3 WAYPOINT, GLOBAL_RELATIVE_ALT_INT) converted to a plan whose steps and NED targets are
checked numerically against an independent spherical formula, that ``_read_plan`` accepts,
and that ``MissionSequencer`` flies to ``done`` with the right item progress; implicit
takeoff, takeoff in the air, land at a position and RTL legs.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from uam_fc.control.params import CommanderParams
from uam_fc.gcs.geo import EARTH_RADIUS_M, GeoHome
from uam_fc.gcs.mission_items import (
    SETTLE_TIMEOUT_S,
    MissionItem,
    MissionItemError,
    items_to_plan,
    result_name,
)
from uam_fc.gcs.mission_protocol import BROADCAST, MissionServer, OutMsg, mission_opaque_id
from uam_fc.mission import GotoStep, HoldStep, LandStep, TakeoffStep, mission_from_dict
from uam_fc.trajectory import MissionSequencer, StartState, minjerk_duration, nominal_duration

NAN = float("nan")
VEH = (1, 1)
GCS_A = (255, 190)
GCS_B = (254, 190)
HOME = GeoHome(47.3977420, 8.5455940, 488.0)
CP = CommanderParams()
R = mavlink  # MAV_MISSION_RESULT constants live in the dialect module
G_REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
DEG_PER_M_N = math.degrees(1.0 / EARTH_RADIUS_M)  # latitude degrees per metre north


# ----------------------------------------------------------------------------------------
# A ground station on a loopback wire
# ----------------------------------------------------------------------------------------
class Wire:
    """Packs messages with one side's MAVLink instance and decodes them with the other's."""

    def __init__(self, gcs_ids=GCS_A):
        self.gcs_ids = gcs_ids
        self.gcs_out = mavlink.MAVLink(None, srcSystem=gcs_ids[0], srcComponent=gcs_ids[1])
        self.gcs_in = mavlink.MAVLink(None, srcSystem=gcs_ids[0], srcComponent=gcs_ids[1])
        self.veh_out = mavlink.MAVLink(None, srcSystem=VEH[0], srcComponent=VEH[1])
        self.veh_in = mavlink.MAVLink(None, srcSystem=VEH[0], srcComponent=VEH[1])

    def to_vehicle(self, msg):
        got = self.veh_in.decode(bytearray(msg.pack(self.gcs_out)))
        assert (got.get_srcSystem(), got.get_srcComponent()) == self.gcs_ids
        return got

    def to_gcs(self, out: OutMsg):
        assert isinstance(out, OutMsg)
        return self.gcs_in.decode(bytearray(out.msg.pack(self.veh_out)))


def send(server, wire, msg, t=0.0):
    """Deliver a GCS message; returns the server's answers as the GCS decodes them, with dst."""
    got = wire.to_vehicle(msg)
    outs = server.handle(got, t, (got.get_srcSystem(), got.get_srcComponent()))
    return [(wire.to_gcs(o), o.dst) for o in outs]


def poll(server, wire, t):
    return [(wire.to_gcs(o), o.dst) for o in server.poll(t)]


def only(replies, kind):
    assert len(replies) == 1, replies
    msg, dst = replies[0]
    assert msg.get_type() == kind, msg
    return msg, dst


def item_msg(it: MissionItem, target=VEH):
    return mavlink.MAVLink_mission_item_int_message(target[0], target[1], **it.to_msg_fields())


def count_msg(n, mission_type=0, target=VEH):
    return mavlink.MAVLink_mission_count_message(target[0], target[1], n, mission_type)


def upload(server, wire, items, t=0.0):
    """The GCS side of a clean upload; returns the final MISSION_ACK."""
    replies = send(server, wire, count_msg(len(items)), t)
    for _ in range(len(items) + 1):
        msg, dst = replies[0]
        assert len(replies) == 1 and dst == wire.gcs_ids
        if msg.get_type() == "MISSION_ACK":
            return msg
        assert msg.get_type() == "MISSION_REQUEST_INT"
        assert (msg.target_system, msg.target_component) == wire.gcs_ids
        replies = send(server, wire, item_msg(items[msg.seq]), t)
    raise AssertionError("upload did not end")


def download(server, wire, t=0.0, legacy=False):
    """The GCS side of a download; returns the decoded items."""
    cnt, _ = only(
        send(server, wire, mavlink.MAVLink_mission_request_list_message(VEH[0], VEH[1], 0), t), "MISSION_COUNT"
    )
    got = []
    for seq in range(cnt.count):
        if legacy:
            req = mavlink.MAVLink_mission_request_message(VEH[0], VEH[1], seq, 0)
            msg, _ = only(send(server, wire, req, t), "MISSION_ITEM")
        else:
            req = mavlink.MAVLink_mission_request_int_message(VEH[0], VEH[1], seq, 0)
            msg, _ = only(send(server, wire, req, t), "MISSION_ITEM_INT")
        assert msg.seq == seq and (msg.target_system, msg.target_component) == wire.gcs_ids
        got.append(msg)
    assert send(server, wire, mavlink.MAVLink_mission_ack_message(VEH[0], VEH[1], 0, 0), t) == []
    return got


# ----------------------------------------------------------------------------------------
# Mission items
# ----------------------------------------------------------------------------------------
def lat_lon_e7(n_m: float, e_m: float) -> tuple[int, int]:
    """degE7 of a point n metres north / e metres east of HOME (independent small-offset
    spherical formula; only used to place points, the tests compare with haversine)."""
    lat = HOME.lat_deg + n_m * DEG_PER_M_N
    lon = HOME.lon_deg + e_m * DEG_PER_M_N / math.cos(math.radians(HOME.lat_deg))
    return round(lat * 1e7), round(lon * 1e7)


def wp(seq, n, e, alt, hold=0.0, radius=0.0, yaw=NAN, frame=G_REL, current=0):
    x, y = lat_lon_e7(n, e)
    return MissionItem(seq, frame, mavlink.MAV_CMD_NAV_WAYPOINT, current, 1, hold, radius, 0.0, yaw, x, y, alt)


def takeoff(seq, alt, x=0, y=0):
    return MissionItem(seq, G_REL, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 1, 0.0, 0.0, 0.0, NAN, x, y, alt)


def rtl(seq):
    return MissionItem(
        seq, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 1, NAN, NAN, NAN, NAN, 0, 0, 0.0
    )


def speed(seq, v):  # exactly MAVSDK's DO_CHANGE_SPEED
    return MissionItem(
        seq, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_DO_CHANGE_SPEED, 0, 1, 1.0, v, -1.0, 0.0, 0, 0, NAN
    )


def standard_mission():
    return [takeoff(0, 4.0), wp(1, 10.0, 0.0, 4.0), wp(2, 10.0, 10.0, 5.0, hold=1.0), wp(3, 0.0, 10.0, 5.0), rtl(4)]


def validator(start_on_ground=True):
    def validate(items):
        items_to_plan(items, HOME, commander=CP, start_on_ground=start_on_ground)

    return validate


def haversine_ne(x_e7, y_e7):
    """Independent NED reference of a degE7 point: great-circle range and bearing from HOME."""
    lat0, lon0 = math.radians(HOME.lat_deg), math.radians(HOME.lon_deg)
    lat1, lon1 = math.radians(x_e7 * 1e-7), math.radians(y_e7 * 1e-7)
    dl = lon1 - lon0
    a = math.sin((lat1 - lat0) / 2) ** 2 + math.cos(lat0) * math.cos(lat1) * math.sin(dl / 2) ** 2
    dist = 2 * EARTH_RADIUS_M * math.atan2(math.sqrt(a), math.sqrt(1 - a))
    b = math.atan2(
        math.sin(dl) * math.cos(lat1), math.cos(lat0) * math.sin(lat1) - math.sin(lat0) * math.cos(lat1) * math.cos(dl)
    )
    return dist * math.cos(b), dist * math.sin(b)


def plan_as_dict(plan):
    """The plan written as a mission-file document, to run it through ``_read_plan``."""
    steps = []
    for s in plan.steps:
        if isinstance(s, TakeoffStep):
            steps.append(
                dict(
                    type="takeoff",
                    altitude=s.altitude,
                    speed=s.speed,
                    accel=s.accel,
                    tolerance=s.tolerance,
                    timeout=s.timeout,
                )
            )
        elif isinstance(s, GotoStep):
            steps.append(
                dict(
                    type="goto",
                    position=[float(v) for v in s.position_ned],
                    yaw=s.yaw,
                    speed=s.speed,
                    accel=s.accel,
                    yaw_rate=s.yaw_rate,
                    tolerance=s.tolerance,
                    timeout=s.timeout,
                )
            )
        elif isinstance(s, HoldStep):
            steps.append(dict(type="hold", duration=s.duration))
        elif isinstance(s, LandStep):
            steps.append(
                dict(
                    type="land",
                    speed=s.speed,
                    accel=s.accel,
                    ground_z=s.ground_z,
                    tolerance=s.tolerance,
                    timeout=s.timeout,
                )
            )
        else:
            raise AssertionError(f"unexpected step {s!r}")
    return {"mission": {"name": plan.name, "start": plan.start, "steps": steps}}


def assert_read_plan_accepts(plan):
    loaded = mission_from_dict(plan_as_dict(plan)).mission
    assert loaded.start == plan.start and len(loaded.steps) == len(plan.steps)
    for a, b in zip(loaded.steps, plan.steps):
        assert type(a) is type(b)
        for f in a.__slots__:
            va, vb = getattr(a, f), getattr(b, f)
            if isinstance(va, np.ndarray):
                np.testing.assert_allclose(va, vb, rtol=0, atol=1e-12)
            else:
                assert va == vb, (f, va, vb)


def fly(conv, start_p=(0.0, 0.0, 0.0), dt=0.02, t_max=600.0):
    """Run the sequencer with the vehicle exactly on its reference; returns the item seqs in
    the order they were reported reached, the current-seq trace and the final reference."""
    seq_runner = MissionSequencer(conv.plan, StartState(np.array(start_p), 0.0, np.array([0.0, 0.0, 0.41])))
    reached, current = [], []
    t, prev_index, p = 0.0, 0, np.array(start_p)
    ref = seq_runner.reference(t, vehicle_p_ned=p)
    while not ref.done:
        assert t < t_max, "mission did not finish"
        t += dt
        ref = seq_runner.reference(t, vehicle_p_ned=p)
        p = ref.vehicle.p_ned
        idx = ref.step_index if not ref.done else len(conv.plan.steps)
        for finished in range(prev_index, idx):
            done_seq = conv.completed_item(finished)
            if done_seq is not None:
                reached.append(done_seq)
        if not ref.done and (not current or current[-1] != conv.step_seq[idx]):
            current.append(conv.step_seq[idx])
        prev_index = idx
    assert seq_runner.status().warnings == ()
    return reached, current, ref, t


# ----------------------------------------------------------------------------------------
# Upload / download
# ----------------------------------------------------------------------------------------
def test_upload_and_download_round_trip():
    server = MissionServer(*VEH, validate=validator())
    wire = Wire()
    items = standard_mission()
    ack = upload(server, wire, items)
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and ack.mission_type == 0
    assert (ack.target_system, ack.target_component) == GCS_A
    new = server.take_new_mission()
    assert new == [it.wire_rounded() for it in items]  # floats went through float32 on the wire
    assert server.take_new_mission() is None
    assert server.mission == tuple(new)
    assert server.opaque_id == mission_opaque_id(new) != 0
    st = server.stats()
    assert st["uploads"] == 1 and st["rejected"] == 0 and st["retries"] == 0

    got = download(server, Wire(GCS_B))
    assert [replace(MissionItem.from_msg(m), current=0) for m in got] == [it.wire_rounded() for it in items]
    assert [m.current for m in got] == [1, 0, 0, 0, 0]  # current seq 0
    assert server.stats()["downloads"] == 1

    legacy = download(server, Wire(GCS_B), legacy=True)
    for m, it in zip(legacy, items):
        assert m.frame == it.frame and m.command == it.command
        if it.frame == G_REL:
            assert m.x == pytest.approx(it.x * 1e-7, abs=1e-5) and m.y == pytest.approx(it.y * 1e-7, abs=1e-5)
    assert server.stats()["downloads"] == 2


def test_legacy_upload_switches_to_mission_request():
    server = MissionServer(*VEH)
    wire = Wire()
    items = [takeoff(0, 3.0), wp(1, 5.0, -5.0, 3.0)]
    req, _ = only(send(server, wire, count_msg(2)), "MISSION_REQUEST_INT")
    replies = []
    for it in items:
        f = it.to_legacy_fields()
        replies = send(server, wire, mavlink.MAVLink_mission_item_message(VEH[0], VEH[1], **f))
        if it.seq == 0:
            req, _ = only(replies, "MISSION_REQUEST")
            assert req.seq == 1
    ack, _ = only(replies, "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    stored = server.take_new_mission()
    # float32 latitude carries ~0.5 m; the stored degE7 are within that of the original
    assert abs(stored[1].x - items[1].x) < 60 and abs(stored[1].y - items[1].y) < 60
    assert stored[0].z == 3.0


def test_retry_after_a_lost_request():
    server = MissionServer(*VEH, timeout_s=0.5, retries=5)
    wire = Wire()
    items = standard_mission()
    only(send(server, wire, count_msg(len(items)), t=10.0), "MISSION_REQUEST_INT")  # lost on the way
    assert poll(server, wire, 10.49) == []
    req, dst = only(poll(server, wire, 10.5), "MISSION_REQUEST_INT")
    assert req.seq == 0 and dst == GCS_A
    replies = send(server, wire, item_msg(items[0]), t=10.6)
    req, _ = only(replies, "MISSION_REQUEST_INT")
    assert req.seq == 1
    # item 1 lost: the request is repeated after the timeout, counting from the last request
    assert poll(server, wire, 11.0) == []
    req, _ = only(poll(server, wire, 11.1), "MISSION_REQUEST_INT")
    assert req.seq == 1
    for it in items[1:]:
        replies = send(server, wire, item_msg(it), t=11.2)
    ack, _ = only(replies, "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    assert server.stats()["retries"] == 2 and server.stats()["timeouts"] == 0
    assert len(server.mission) == len(items)


def test_timeout_cancels_the_upload_and_keeps_the_old_mission():
    server = MissionServer(*VEH, timeout_s=0.5, retries=3)
    wire = Wire()
    upload(server, wire, standard_mission())
    old = server.mission
    only(send(server, wire, count_msg(7), t=0.0), "MISSION_REQUEST_INT")
    assert server.busy
    resent = []
    t = 0.0
    while t < 5.0:
        t = round(t + 0.1, 6)
        for msg, _dst in poll(server, wire, t):
            resent.append((t, msg.get_type(), getattr(msg, "type", None)))
    assert resent == [
        (0.5, "MISSION_REQUEST_INT", None),
        (1.0, "MISSION_REQUEST_INT", None),
        (1.5, "MISSION_REQUEST_INT", None),
        (2.0, "MISSION_ACK", mavlink.MAV_MISSION_OPERATION_CANCELLED),
    ]
    assert not server.busy and server.mission == old
    st = server.stats()
    assert st["timeouts"] == 1 and st["retries"] == 3 and st["rejected"] == 0
    # idle now: a late item is answered with an error, another upload starts normally
    late, _ = only(send(server, wire, item_msg(wp(0, 1, 1, 3))), "MISSION_ACK")
    assert late.type == mavlink.MAV_MISSION_ERROR
    assert upload(server, wire, standard_mission()).type == mavlink.MAV_MISSION_ACCEPTED


def test_gcs_cancels_its_upload():
    server = MissionServer(*VEH)
    wire = Wire()
    items = standard_mission()
    only(send(server, wire, count_msg(len(items))), "MISSION_REQUEST_INT")
    send(server, wire, item_msg(items[0]))
    cancel = mavlink.MAVLink_mission_ack_message(VEH[0], VEH[1], mavlink.MAV_MISSION_OPERATION_CANCELLED, 0)
    assert send(server, wire, cancel) == []
    assert not server.busy and server.mission == () and server.take_new_mission() is None
    assert poll(server, wire, 10.0) == []  # nothing left to retry


def test_out_of_order_and_duplicate_items_are_re_requested():
    server = MissionServer(*VEH, validate=validator())
    wire = Wire()
    items = standard_mission()
    only(send(server, wire, count_msg(len(items))), "MISSION_REQUEST_INT")
    req, _ = only(send(server, wire, item_msg(items[2])), "MISSION_REQUEST_INT")  # ahead of order
    assert req.seq == 0
    req, _ = only(send(server, wire, item_msg(items[0])), "MISSION_REQUEST_INT")
    assert req.seq == 1
    req, _ = only(send(server, wire, item_msg(items[0])), "MISSION_REQUEST_INT")  # duplicate
    assert req.seq == 1
    for it in items[1:]:
        replies = send(server, wire, item_msg(it))
    ack, _ = only(replies, "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    assert [it.seq for it in server.mission] == [0, 1, 2, 3, 4]
    assert server.mission == tuple(it.wire_rounded() for it in items)


def test_lost_final_ack_is_repeated():
    server = MissionServer(*VEH)
    wire = Wire()
    items = standard_mission()
    upload(server, wire, items)
    ack, dst = only(send(server, wire, item_msg(items[-1])), "MISSION_ACK")  # GCS never saw the ACK
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and dst == GCS_A
    assert server.stats()["uploads"] == 1


def test_clear_all_and_count_zero():
    server = MissionServer(*VEH)
    wire = Wire()
    upload(server, wire, standard_mission())
    server.take_new_mission()
    ack, _ = only(send(server, wire, mavlink.MAVLink_mission_clear_all_message(VEH[0], VEH[1], 0)), "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    assert server.mission == () and server.opaque_id == 0 and server.take_new_mission() == []
    cnt, _ = only(send(server, wire, mavlink.MAVLink_mission_request_list_message(VEH[0], VEH[1], 0)), "MISSION_COUNT")
    assert cnt.count == 0
    upload(server, wire, standard_mission())
    server.take_new_mission()
    ack, _ = only(send(server, wire, count_msg(0)), "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and server.mission == () and server.take_new_mission() == []
    upload(server, wire, standard_mission())
    ack, _ = only(send(server, wire, mavlink.MAVLink_mission_clear_all_message(VEH[0], VEH[1], 255)), "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and ack.mission_type == 255 and server.mission == ()
    assert server.stats()["clears"] == 2


@pytest.mark.parametrize("mtype", [mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY])
def test_fence_and_rally(mtype):
    server = MissionServer(*VEH)
    wire = Wire()
    upload(server, wire, standard_mission())
    server.take_new_mission()
    cnt, _ = only(
        send(server, wire, mavlink.MAVLink_mission_request_list_message(VEH[0], VEH[1], mtype)), "MISSION_COUNT"
    )
    assert cnt.count == 0 and cnt.mission_type == mtype
    ack, _ = only(send(server, wire, mavlink.MAVLink_mission_clear_all_message(VEH[0], VEH[1], mtype)), "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and ack.mission_type == mtype
    ack, _ = only(send(server, wire, count_msg(3, mtype)), "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_UNSUPPORTED and ack.mission_type == mtype
    ack, _ = only(send(server, wire, count_msg(0, mtype)), "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    assert len(server.mission) == 5 and server.take_new_mission() is None and not server.busy


def test_concurrent_upload_from_another_gcs_is_denied():
    server = MissionServer(*VEH)
    a, b = Wire(GCS_A), Wire(GCS_B)
    items = standard_mission()
    only(send(server, a, count_msg(len(items))), "MISSION_REQUEST_INT")
    send(server, a, item_msg(items[0]))
    ack, dst = only(send(server, b, count_msg(2)), "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_DENIED and dst == GCS_B
    assert (ack.target_system, ack.target_component) == GCS_B
    ack, _ = only(send(server, b, mavlink.MAVLink_mission_clear_all_message(VEH[0], VEH[1], 0)), "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_DENIED
    ack, _ = only(send(server, b, mavlink.MAVLink_mission_request_list_message(VEH[0], VEH[1], 0)), "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_DENIED
    assert send(server, b, item_msg(items[1])) == []  # B's items do not enter A's upload
    for it in items[1:]:
        replies = send(server, a, item_msg(it))
    ack, dst = only(replies, "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and dst == GCS_A
    st = server.stats()
    assert st["rejected"] == 3 and st["ignored"] == 1 and st["uploads"] == 1


def test_addressing():
    server = MissionServer(*VEH)
    wire = Wire()
    for target in [(2, 1), (1, 5), (0, 0)]:
        assert send(server, wire, mavlink.MAVLink_mission_request_list_message(target[0], target[1], 0)) == []
    assert server.stats()["ignored"] == 3
    for comp in (VEH[1], mavlink.MAV_COMP_ID_MISSIONPLANNER, 0):
        only(send(server, wire, mavlink.MAVLink_mission_request_list_message(VEH[0], comp, 0)), "MISSION_COUNT")
    hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
    assert send(server, wire, hb) == [] and server.stats()["ignored"] == 3


def test_no_space_and_counts():
    server = MissionServer(*VEH, max_items=4)
    wire = Wire()
    ack, _ = only(send(server, wire, count_msg(5)), "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_NO_SPACE and not server.busy
    with pytest.raises(ValueError, match="timeout_s"):
        MissionServer(*VEH, timeout_s=0.0)
    with pytest.raises(ValueError, match="sysid"):
        MissionServer(0, 1)


def test_download_errors_and_idle_timeout():
    server = MissionServer(*VEH, timeout_s=0.5, retries=1)
    wire = Wire()
    upload(server, wire, standard_mission())
    # a request without MISSION_REQUEST_LIST is ignored (PX4)
    assert send(server, wire, mavlink.MAVLink_mission_request_int_message(VEH[0], VEH[1], 0, 0)) == []
    only(send(server, wire, mavlink.MAVLink_mission_request_list_message(VEH[0], VEH[1], 0), t=1.0), "MISSION_COUNT")
    ack, _ = only(
        send(server, wire, mavlink.MAVLink_mission_request_int_message(VEH[0], VEH[1], 9, 0), t=1.1), "MISSION_ACK"
    )
    assert ack.type == mavlink.MAV_MISSION_INVALID_SEQUENCE
    only(send(server, wire, mavlink.MAVLink_mission_request_list_message(VEH[0], VEH[1], 0), t=2.0), "MISSION_COUNT")
    only(
        send(server, wire, mavlink.MAVLink_mission_request_int_message(VEH[0], VEH[1], 0, 0), t=2.1), "MISSION_ITEM_INT"
    )
    assert poll(server, wire, 3.05) == [] and server.stats()["timeouts"] == 0
    assert poll(server, wire, 3.1) == []
    assert server.stats()["timeouts"] == 1  # dropped 2 x 0.5 s after its last request
    assert send(server, wire, mavlink.MAVLink_mission_request_int_message(VEH[0], VEH[1], 1, 0), t=3.2) == []
    assert server.stats()["downloads"] == 0


def test_set_current_and_progress_messages():
    server = MissionServer(*VEH)
    wire = Wire()
    upload(server, wire, standard_mission())
    cur, dst = only(
        send(server, wire, mavlink.MAVLink_mission_set_current_message(VEH[0], VEH[1], 3)), "MISSION_CURRENT"
    )
    assert cur.seq == 3 and cur.total == 5 and dst == BROADCAST
    assert server.take_set_current() == 3 and server.take_set_current() is None
    txt, dst = only(send(server, wire, mavlink.MAVLink_mission_set_current_message(VEH[0], VEH[1], 5)), "STATUSTEXT")
    assert "5" in txt.text and dst == BROADCAST and server.take_set_current() is None
    got = download(server, wire)
    assert [m.current for m in got] == [0, 0, 0, 1, 0]
    reached = wire.to_gcs(server.item_reached_msg(2))
    assert reached.get_type() == "MISSION_ITEM_REACHED" and reached.seq == 2
    server.set_current(4)
    assert wire.to_gcs(server.mission_current_msg()).seq == 4


# ----------------------------------------------------------------------------------------
# Bad items
# ----------------------------------------------------------------------------------------
def item(seq, command, frame=G_REL, p=(0.0, 0.0, 0.0, NAN), x=None, y=None, z=5.0):
    x0, y0 = lat_lon_e7(5.0, 5.0)
    return MissionItem(seq, frame, command, 0, 1, *p, x0 if x is None else x, y0 if y is None else y, z)


WP = mavlink.MAV_CMD_NAV_WAYPOINT
BAD = [
    # (items after a takeoff at seq 0, result, words the message must contain)
    ([item(1, mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT)], R.MAV_MISSION_UNSUPPORTED, "MAV_CMD_NAV_SPLINE_WAYPOINT"),
    ([item(1, WP, frame=mavlink.MAV_FRAME_BODY_FRD)], R.MAV_MISSION_UNSUPPORTED_FRAME, "MAV_FRAME_BODY_FRD"),
    ([item(1, WP, frame=mavlink.MAV_FRAME_MISSION)], R.MAV_MISSION_UNSUPPORTED_FRAME, "frame"),
    ([item(1, WP, x=950_000_000)], R.MAV_MISSION_INVALID_PARAM5_X, "latitude"),
    ([item(1, WP, y=-1_850_000_000)], R.MAV_MISSION_INVALID_PARAM6_Y, "longitude"),
    ([item(1, WP, x=lat_lon_e7(12_000.0, 0.0)[0])], R.MAV_MISSION_INVALID_PARAM5_X, "from home"),
    ([item(1, WP, y=lat_lon_e7(0.0, -15_000.0)[1])], R.MAV_MISSION_INVALID_PARAM6_Y, "from home"),
    ([item(1, WP, z=NAN)], R.MAV_MISSION_INVALID_PARAM7, "z (altitude)"),
    ([item(1, WP, z=-1.5)], R.MAV_MISSION_INVALID_PARAM7, "below home"),
    ([item(1, WP, frame=mavlink.MAV_FRAME_GLOBAL_INT, z=HOME.alt_m - 3.0)], R.MAV_MISSION_INVALID_PARAM7, "below home"),
    (
        [item(1, WP, frame=mavlink.MAV_FRAME_LOCAL_NED, x=10_000, y=0, z=2.0)],
        R.MAV_MISSION_INVALID_PARAM7,
        "below home",
    ),
    ([item(1, WP, p=(-1.0, 0.0, 0.0, NAN))], R.MAV_MISSION_INVALID_PARAM1, "param1"),
    ([item(1, mavlink.MAV_CMD_NAV_LOITER_TIME, p=(NAN, 0.0, 0.0, 0.0))], R.MAV_MISSION_INVALID_PARAM1, "param1"),
    (
        [item(1, mavlink.MAV_CMD_NAV_DELAY, frame=mavlink.MAV_FRAME_MISSION, p=(-1.0, 10.0, 0.0, 0.0))],
        R.MAV_MISSION_INVALID_PARAM1,
        "time-of-day",
    ),
    ([speed(1, 0.0)], R.MAV_MISSION_INVALID_PARAM2, "param2 (speed)"),
    ([speed(1, 25.0)], R.MAV_MISSION_INVALID_PARAM2, "param2 (speed)"),
    (
        [
            MissionItem(
                1, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_DO_CHANGE_SPEED, 0, 1, 7.0, 2.0, -1.0, 0.0, 0, 0, NAN
            )
        ],
        R.MAV_MISSION_INVALID_PARAM1,
        "speed type",
    ),
    (
        [
            MissionItem(
                1, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_DO_SET_SERVO, 0, 1, 9.0, 1500.0, NAN, NAN, 0, 0, NAN
            )
        ],
        R.MAV_MISSION_UNSUPPORTED,
        "MAV_CMD_DO_SET_SERVO",
    ),
    (
        [
            MissionItem(
                1, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_DO_MOUNT_CONTROL, 0, 1, -45.0, 0.0, NAN, NAN, 0, 0, 2.0
            )
        ],
        R.MAV_MISSION_UNSUPPORTED,
        "MAV_CMD_DO_MOUNT_CONTROL",
    ),
    (
        [
            MissionItem(
                1, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_IMAGE_START_CAPTURE, 0, 1, 0.0, 0.0, 1.0, NAN, 0, 0, NAN
            )
        ],
        R.MAV_MISSION_UNSUPPORTED,
        "MAV_CMD_IMAGE_START_CAPTURE",
    ),
    (
        [MissionItem(1, G_REL, WP, 0, 1, 0, 0, 0, NAN, 0, 0, 5.0, mavlink.MAV_MISSION_TYPE_FENCE)],
        R.MAV_MISSION_INVALID,
        "mission_type",
    ),
    ([item(2, WP)], R.MAV_MISSION_INVALID_SEQUENCE, "seq 2"),
]


@pytest.mark.parametrize("tail, result, words", BAD, ids=[f"{result_name(b[1])}-{i}" for i, b in enumerate(BAD)])
def test_bad_items_give_the_right_result(tail, result, words):
    items = [takeoff(0, 3.0)] + tail
    with pytest.raises(MissionItemError) as info:
        items_to_plan(items, HOME, commander=CP, start_on_ground=True)
    err = info.value
    assert err.result == result, (result_name(err.result), err.message)
    assert err.seq == tail[0].seq
    assert words in err.message and f"mission item {tail[0].seq}" in err.message


@pytest.mark.parametrize(
    "items, words",
    [
        ([MissionItem(0, G_REL, mavlink.MAV_CMD_NAV_LAND, 0, 1, 0, 0, 0, NAN, 0, 0, 0.0)], "on the ground"),
        ([rtl(0)], "on the ground"),
        (
            [MissionItem(0, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_NAV_DELAY, 0, 1, 3.0, -1, -1, -1, 0, 0, 0.0)],
            "on the ground",
        ),
        ([speed(0, 3.0)], "no navigation item"),
        ([], "no navigation item"),
    ],
)
def test_missions_that_cannot_fly_are_invalid(items, words):
    with pytest.raises(MissionItemError) as info:
        items_to_plan(items, HOME, commander=CP, start_on_ground=True)
    assert info.value.result == R.MAV_MISSION_INVALID and words in info.value.message


def test_air_start_without_a_position_refuses_what_needs_it():
    with pytest.raises(MissionItemError, match="start_p_ned") as info:
        items_to_plan([rtl(0)], HOME, commander=CP, start_on_ground=False)
    assert info.value.result == R.MAV_MISSION_INVALID
    conv = items_to_plan([rtl(0)], HOME, commander=CP, start_on_ground=False, start_p_ned=(5.0, 5.0, -4.0))
    assert [type(s) for s in conv.plan.steps] == [GotoStep, LandStep]


def test_bad_upload_is_acked_with_the_error_and_keeps_the_mission():
    server = MissionServer(*VEH, validate=validator())
    wire = Wire()
    upload(server, wire, standard_mission())
    good = server.take_new_mission()
    bad = [takeoff(0, 3.0), item(1, WP, z=-4.0), rtl(2)]
    ack = upload(server, wire, bad)
    assert ack.type == mavlink.MAV_MISSION_INVALID_PARAM7
    assert isinstance(server.last_error, MissionItemError) and server.last_error.seq == 1
    assert server.mission == tuple(good) and server.take_new_mission() is None
    assert server.stats()["rejected"] == 1 and not server.busy
    # a legacy item whose latitude is NaN cannot even be stored: refused at once
    only(send(server, wire, count_msg(2)), "MISSION_REQUEST_INT")
    f = takeoff(0, 3.0).to_legacy_fields()
    f.update(frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, x=NAN)
    ack, _ = only(send(server, wire, mavlink.MAVLink_mission_item_message(VEH[0], VEH[1], **f)), "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_INVALID_PARAM5_X and not server.busy


def test_a_validator_bug_is_an_error_ack_not_a_crash():
    def broken(items):
        raise RuntimeError("boom")

    server = MissionServer(*VEH, validate=broken)
    ack = upload(server, Wire(), standard_mission())
    assert ack.type == mavlink.MAV_MISSION_ERROR and isinstance(server.last_error, RuntimeError)
    assert server.mission == ()


def test_mission_item_fields():
    f = dict(
        target_system=1,
        target_component=1,
        seq=3,
        frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        command=WP,
        current=0,
        autocontinue=1,
        param1=0.0,
        param2=2.0,
        param3=0.0,
        param4=90.0,
        x=47.3977419,
        y=8.5455938,
        z=12.0,
        mission_type=0,
    )
    it = MissionItem.from_msg(mavlink.MAVLink_mission_item_message(**f))
    assert (it.x, it.y) == (473977419, 85455938)
    f.update(frame=mavlink.MAV_FRAME_LOCAL_NED, x=12.3456, y=-0.5)
    it = MissionItem.from_msg(mavlink.MAVLink_mission_item_message(**f))
    assert (it.x, it.y) == (123456, -5000)
    assert it.to_legacy_fields()["x"] == pytest.approx(12.3456)
    f.update(frame=mavlink.MAV_FRAME_MISSION, x=NAN, y=7.0)
    it = MissionItem.from_msg(mavlink.MAVLink_mission_item_message(**f))
    assert (it.x, it.y) == (0, 7)  # unset param5 of an item without a position
    again = MissionItem.from_msg(mavlink.MAVLink_mission_item_int_message(1, 1, **it.to_msg_fields()))
    assert again == it
    with pytest.raises(MissionItemError) as info:
        MissionItem(0, G_REL, WP, x=2**31)
    assert info.value.result == R.MAV_MISSION_INVALID_PARAM5_X
    with pytest.raises(MissionItemError, match="frame"):
        MissionItem(0, 300, WP)
    with pytest.raises(TypeError):
        MissionItem.from_msg(mavlink.MAVLink_mission_count_message(1, 1, 3, 0))


# ----------------------------------------------------------------------------------------
# Conversion and flight
# ----------------------------------------------------------------------------------------
def mavsdk_mission():
    """What MAVSDK's convert_to_int_items emits for 3 plain waypoints (hold 0.5 s, radius
    1 m, yaw NaN) where the first MissionItem sets speed_m_s = 2: WAYPOINT, DO_CHANGE_SPEED,
    WAYPOINT, WAYPOINT; the gimbal / camera items are absent because those fields are unset."""
    pts = [(lat_lon_e7(0.0, 0.0), 5.0), (lat_lon_e7(30.0, 0.0), 5.0), (lat_lon_e7(30.0, 20.0), 8.0)]
    items, seq = [], 0
    for i, ((x, y), alt) in enumerate(pts):
        items.append(MissionItem(seq, G_REL, WP, 1 if seq == 0 else 0, 1, 0.5, 1.0, 0.0, NAN, x, y, alt))
        seq += 1
        if i == 0:
            items.append(speed(seq, 2.0))
            seq += 1
    return items


def test_mavsdk_mission_converts_to_the_expected_plan():
    items = mavsdk_mission()
    conv = items_to_plan(items, HOME, commander=CP, start_on_ground=True, name="mavsdk")
    steps = conv.plan.steps
    assert conv.item_count == 4 and conv.plan.start == "ground" and conv.plan.name == "mavsdk"
    assert [type(s) for s in steps] == [TakeoffStep, GotoStep, HoldStep, GotoStep, HoldStep, GotoStep, HoldStep]
    assert conv.step_seq == (0, 0, 0, 2, 2, 3, 3)
    # implicit takeoff to the first waypoint's altitude (5 m > takeoff_alt 2.5 m)
    assert steps[0].altitude == 5.0 and steps[0].speed == CP.climb_speed and steps[0].accel == CP.accel
    # NED targets against the independent great-circle reference (x, y are exact degE7)
    for step, it in ((steps[1], items[0]), (steps[3], items[2]), (steps[5], items[3])):
        n_ref, e_ref = haversine_ne(it.x, it.y)
        np.testing.assert_allclose(step.position_ned, [n_ref, e_ref, -it.z], rtol=0, atol=1e-6)
        assert step.tolerance == 1.0 and step.yaw is None and step.accel == CP.accel and step.duration is None
    assert steps[3].position_ned[0] == pytest.approx(30.0, abs=0.02) and steps[5].position_ned[1] == pytest.approx(
        20.0, abs=0.02
    )
    assert steps[1].speed == CP.cruise_speed  # before the DO_CHANGE_SPEED
    assert steps[3].speed == 2.0
    # the last leg climbs 3 m over 20 m: 2 m/s keeps its vertical part below climb_speed
    assert steps[5].speed == 2.0
    assert all(s.duration == 0.5 for s in steps if isinstance(s, HoldStep))
    assert [conv.completed_item(i) for i in range(len(steps))] == [None, None, 0, None, 2, None, 3]
    assert_read_plan_accepts(conv.plan)


def test_mavsdk_mission_flies_to_done():
    conv = items_to_plan(mavsdk_mission(), HOME, commander=CP, start_on_ground=True)
    reached, current, ref, t_end = fly(conv)
    assert reached == [0, 2, 3]
    assert current == [0, 2, 3]
    np.testing.assert_allclose(ref.vehicle.p_ned, conv.plan.steps[5].position_ned, atol=1e-9)
    # with the vehicle on its reference no leg waits: the profiles' durations add up
    expected, p = 0.0, np.zeros(3)
    for s in conv.plan.steps:
        if isinstance(s, TakeoffStep):
            expected += minjerk_duration(s.altitude, s.speed, s.accel)
            p = p + [0.0, 0.0, -s.altitude]
        elif isinstance(s, GotoStep):
            expected += minjerk_duration(math.dist(p, s.position_ned), s.speed, s.accel)
            p = s.position_ned
        else:
            expected += s.duration
    # (a tolerance wait ends at the call that sees the vehicle there: up to one 0.02 s tick each)
    n_wait = sum(1 for s in conv.plan.steps if getattr(s, "tolerance", None) is not None)
    assert expected - 1e-6 <= t_end <= expected + 0.02 * (n_wait + 1)
    # nominal_duration (no vehicle position) waits out each leg's tolerance timeout instead
    nominal = nominal_duration(conv.plan, StartState(np.zeros(3), 0.0, np.array([0, 0, 0.41])))
    assert nominal == pytest.approx(expected + 4 * SETTLE_TIMEOUT_S, abs=0.06)


def test_standard_mission_plan_and_flight():
    conv = items_to_plan(standard_mission(), HOME, commander=CP, start_on_ground=True)
    s = conv.plan.steps
    assert [type(x) for x in s] == [TakeoffStep, GotoStep, GotoStep, HoldStep, GotoStep, GotoStep, LandStep]
    assert conv.step_seq == (0, 1, 2, 2, 3, 4, 4)
    assert s[0].altitude == 4.0
    # RTL from 5 m (above rtl_alt 3 m): no climb, home at the current altitude, land at home on
    # the ground the takeoff started from (it started at home)
    np.testing.assert_allclose(s[5].position_ned, [0.0, 0.0, -5.0])
    assert s[6].ground_z is None and s[6].speed == CP.land_speed
    assert_read_plan_accepts(conv.plan)
    reached, current, ref, _ = fly(conv)
    assert reached == [0, 1, 2, 3, 4] and current == [0, 1, 2, 3, 4]
    np.testing.assert_allclose(ref.vehicle.p_ned, [0.0, 0.0, 0.0], atol=1e-9)


def test_rtl_climbs_first_when_low():
    items = [takeoff(0, 1.5), wp(1, 20.0, 0.0, 1.5), rtl(2)]
    conv = items_to_plan(items, HOME, commander=CP, start_on_ground=True)
    s = conv.plan.steps
    assert [type(x) for x in s] == [TakeoffStep, GotoStep, GotoStep, GotoStep, LandStep]
    assert s[4].ground_z is None
    climb, home_leg = s[2].position_ned, s[3].position_ned
    np.testing.assert_allclose(climb[:2], s[1].position_ned[:2], atol=1e-12)  # vertical
    assert climb[2] == -CP.rtl_alt and s[2].speed == CP.climb_speed
    np.testing.assert_allclose(home_leg, [0.0, 0.0, -CP.rtl_alt])
    assert conv.step_seq[2:] == (2, 2, 2)
    reached, _, ref, _ = fly(conv)
    assert reached == [0, 1, 2]


def test_implicit_takeoff_goes_at_least_to_takeoff_alt():
    conv = items_to_plan([wp(0, 8.0, 0.0, 1.0)], HOME, commander=CP, start_on_ground=True)
    s = conv.plan.steps
    assert isinstance(s[0], TakeoffStep) and s[0].altitude == CP.takeoff_alt
    assert s[1].position_ned[2] == pytest.approx(-1.0)
    # the leg descends 1.5 m over ~8.1 m: capped so its vertical speed stays <= land_speed
    length = math.dist((0.0, 0.0, -CP.takeoff_alt), s[1].position_ned)
    assert s[1].speed == pytest.approx(min(CP.cruise_speed, CP.land_speed * length / 1.5))
    assert conv.step_seq == (0, 0)


def test_takeoff_item_details():
    # NaN altitude: takeoff_alt above home; a yaw adds an in-place turn
    it = MissionItem(0, G_REL, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 1, 0, 0, 0, 90.0, 0, 0, NAN)
    s = items_to_plan([it], HOME, commander=CP, start_on_ground=True).plan.steps
    assert s[0].altitude == CP.takeoff_alt
    assert isinstance(s[1], GotoStep) and s[1].yaw == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(s[1].position_ned, [0, 0, -CP.takeoff_alt])
    # a takeoff position away from home: vertical climb, then fly there
    x, y = lat_lon_e7(15.0, 0.0)
    s = items_to_plan([takeoff(0, 6.0, x, y)], HOME, commander=CP, start_on_ground=True).plan.steps
    assert s[0].altitude == 6.0 and s[1].position_ned[0] == pytest.approx(15.0, abs=0.02)
    # flown in the air it is a waypoint (PX4), here to 6 m above the start position
    conv = items_to_plan(
        [takeoff(0, 6.0), wp(1, 5, 5, 6)], HOME, commander=CP, start_on_ground=False, start_p_ned=(2.0, 3.0, -4.0)
    )
    assert conv.plan.start == "air"
    assert [type(x) for x in conv.plan.steps] == [GotoStep, GotoStep]
    np.testing.assert_allclose(conv.plan.steps[0].position_ned, [2.0, 3.0, -6.0])
    assert_read_plan_accepts(conv.plan)
    # below the ground
    with pytest.raises(MissionItemError) as info:
        items_to_plan([takeoff(0, -0.5)], HOME, commander=CP, start_on_ground=True)
    assert info.value.result == R.MAV_MISSION_INVALID_PARAM7


def test_land_at_a_position_loiter_delay_and_noop_items():
    x, y = lat_lon_e7(-6.0, 4.0)
    items = [
        takeoff(0, 3.0),
        MissionItem(
            1, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_DO_MOUNT_CONTROL, 0, 1, NAN, 0.0, NAN, NAN, 0, 0, 2.0
        ),
        MissionItem(
            2, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0, 1, NAN, NAN, NAN, NAN, 12, 0, 0
        ),
        MissionItem(3, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_NAV_DELAY, 0, 1, 2.0, -1, -1, -1, 0, 0, 0),
        MissionItem(4, G_REL, mavlink.MAV_CMD_NAV_LOITER_TIME, 0, 1, 4.0, 0, 0, 0, x, y, 3.5),
        speed(5, -1.0),  # no change
        MissionItem(6, G_REL, mavlink.MAV_CMD_NAV_LAND, 0, 1, 0, 0, 0, NAN, x, y, 0.0),
        takeoff(7, 2.0),
        MissionItem(8, G_REL, mavlink.MAV_CMD_NAV_LAND, 0, 1, 0, 0, 0, NAN, 0, 0, 0.0),
        wp(9, -6.0, 4.0, 2.0),  # on the ground again: implicit takeoff (to takeoff_alt)
        rtl(10),
    ]
    conv = items_to_plan(items, HOME, commander=CP, start_on_ground=True)
    s = conv.plan.steps
    assert [type(v) for v in s] == [
        TakeoffStep,
        HoldStep,
        GotoStep,
        HoldStep,
        GotoStep,
        LandStep,
        TakeoffStep,
        LandStep,
        TakeoffStep,
        GotoStep,
        GotoStep,
        GotoStep,
        LandStep,
    ]
    assert conv.step_seq == (0, 3, 4, 4, 6, 6, 7, 8, 9, 9, 10, 10, 10)
    assert s[1].duration == 2.0 and s[3].duration == 4.0
    np.testing.assert_allclose(s[4].position_ned, s[2].position_ned, atol=1e-12)  # land there at the loiter height
    assert s[5].ground_z is None and s[7].ground_z is None  # the ground the takeoffs started from
    assert s[8].altitude == CP.takeoff_alt
    # RTL after a takeoff away from home: climb to rtl_alt, home, land at home's z = 0
    np.testing.assert_allclose(s[10].position_ned, [s[9].position_ned[0], s[9].position_ned[1], -CP.rtl_alt])
    np.testing.assert_allclose(s[11].position_ned, [0.0, 0.0, -CP.rtl_alt])
    assert s[12].ground_z == 0.0
    assert_read_plan_accepts(conv.plan)
    reached, _, ref, _ = fly(conv)
    assert reached == [0, 3, 4, 6, 7, 8, 9, 10]
    np.testing.assert_allclose(ref.vehicle.p_ned, [0.0, 0.0, 0.0], atol=1e-9)


def test_local_ned_frame_and_amsl_frame():
    items = [
        takeoff(0, 2.0),
        MissionItem(1, mavlink.MAV_FRAME_LOCAL_NED, WP, 0, 1, 0, 0, 0, NAN, 52_500, -10_000, -4.0),
        MissionItem(2, mavlink.MAV_FRAME_GLOBAL_INT, WP, 0, 1, 0, 0, 0, 180.0, *lat_lon_e7(0.0, 0.0), HOME.alt_m + 6.0),
    ]
    conv = items_to_plan(items, HOME, commander=CP, start_on_ground=True)
    np.testing.assert_allclose(conv.plan.steps[1].position_ned, [5.25, -1.0, -4.0])
    np.testing.assert_allclose(conv.plan.steps[2].position_ned, [0.0, 0.0, -6.0], atol=0.01)
    assert conv.plan.steps[2].yaw == pytest.approx(math.pi)


def test_upload_with_conversion_end_to_end():
    """A GCS uploads the MAVSDK mission; the flight mode converts what it takes and flies it."""
    server = MissionServer(*VEH, validate=validator())
    wire = Wire()
    assert upload(server, wire, mavsdk_mission()).type == mavlink.MAV_MISSION_ACCEPTED
    conv = items_to_plan(server.take_new_mission(), HOME, commander=CP, start_on_ground=True)
    reached, current, _, _ = fly(conv)
    assert reached == [0, 2, 3]
    for seq in reached:
        assert wire.to_gcs(server.item_reached_msg(seq)).seq == seq
