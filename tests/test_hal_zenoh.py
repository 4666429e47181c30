"""Arm link over real Zenoh sessions on loopback (peer mode, explicit endpoints, no scouting).

Three sessions are opened once per module: the plant's (listening), the controller's
(listening and connecting to the plant) and a raw injector connected to both, which
publishes hand-made payloads. Each test declares fresh links on those sessions under its
own vehicle name, so counters and sequence numbers start clean.
"""

from __future__ import annotations

import itertools
import json
import math
import struct
import time

import numpy as np
import pytest
import zenoh

from uam_fc.hal.arm_codec import encode_arm_command, encode_arm_state
from uam_fc.hal.base import ArmLink, LinkEncodeError, LinkError, PlantArmLink
from uam_fc.hal.inproc import InprocBus
from uam_fc.hal.uri import open_arm_link, open_plant_arm_link
from uam_fc.hal.zenoh_arm import (
    ZenohArmLink,
    ZenohPlantArmLink,
    arm_cmd_key,
    arm_state_key,
    zenoh_config,
)
from uam_fc.messages import ArmCommand, ArmState

from helpers import free_port, until

TIMEOUT = 5.0
F32 = 2.0**-24


def close32(a, b):
    return all(abs(x - y) <= abs(y) * F32 + 1e-45 for x, y in zip(a, b, strict=True))


def arm_cmd(t, k=0.0):
    return ArmCommand(t_s=t, q_sp=np.array([0.1 + k, -0.7, 0.3]), qdot_sp=np.array([0.0, 0.2, -0.1]))


def arm_state(t, k=0.0):
    return ArmState(
        t_s=t,
        q=np.array([0.1 + k, -0.7, 0.3]),
        qdot=np.array([0.01, 0.02, -0.03]),
        f_tip_frd=np.array([0.0, 0.5, -2.0]),
    )


@pytest.fixture(scope="module")
def sessions():
    ep_plant = f"tcp/127.0.0.1:{free_port()}"
    ep_fc = f"tcp/127.0.0.1:{free_port()}"
    opened = []
    try:
        plant = zenoh.open(zenoh_config(listen=[ep_plant]))
        opened.append(plant)
        fc = zenoh.open(zenoh_config(listen=[ep_fc], connect=[ep_plant]))
        opened.append(fc)
        raw = zenoh.open(zenoh_config(connect=[ep_plant, ep_fc]))
        opened.append(raw)
        until(lambda: len(raw.info.peers_zid()) == 2 and fc.info.peers_zid(), what="peers")
        yield {"plant": plant, "fc": fc, "raw": raw, "ep_plant": ep_plant}
    finally:
        for s in reversed(opened):
            s.close()


_names = itertools.count()


def _links(sessions, congestion_control="drop"):
    name = f"t{next(_names)}"
    plant = ZenohPlantArmLink(name, session=sessions["plant"], congestion_control=congestion_control)
    fc = ZenohArmLink(name, session=sessions["fc"], congestion_control=congestion_control)
    try:
        assert fc.wait_connected(TIMEOUT) and plant.wait_connected(TIMEOUT)
        yield fc, plant, name
    finally:
        fc.close()
        plant.close()


@pytest.fixture
def links(sessions):
    """Fresh (controller, plant) links on the shared sessions, under a unique vehicle name."""
    yield from _links(sessions)


@pytest.fixture
def delivering_links(sessions):
    """The same with congestion control BLOCK: the default DROP lets Zenoh drop a burst's tail
    when the machine is starved (seen: 2 of 5 setpoints sent back to back arrived, 2 of 40
    tries with both cores busy), which a test of what arrives must not depend on."""
    yield from _links(sessions, "block")


@pytest.fixture
def raw_pub(sessions):
    """Declare a raw BLOCK-congestion publisher on a key, waiting until it is matched."""
    pubs = []

    def make(key):
        pub = sessions["raw"].declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
        pubs.append(pub)
        until(lambda: pub.matching_status.matching, what=f"subscriber on {key}")
        return pub

    yield make
    for p in pubs:
        p.undeclare()


# ---------------------------------------------------------------- config


def test_config_is_peer_mode_with_exact_endpoints_and_no_scouting():
    cfg = zenoh_config(listen=["tcp/127.0.0.1:17447"], connect=["tcp/127.0.0.1:17448"])
    assert json.loads(cfg.get_json("mode")) == "peer"
    assert json.loads(cfg.get_json("listen/endpoints")) == ["tcp/127.0.0.1:17447"]
    assert json.loads(cfg.get_json("connect/endpoints")) == ["tcp/127.0.0.1:17448"]
    assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False
    assert json.loads(cfg.get_json("scouting/gossip/enabled")) is False
    # no listener at all rather than zenoh's default of every interface
    assert json.loads(zenoh_config().get_json("listen/endpoints")) == []
    with pytest.raises(ValueError, match="endpoint"):
        zenoh_config(listen=["127.0.0.1:7447"])


def test_key_expressions_and_vehicle_names():
    assert arm_cmd_key("uam1") == "uam/uam1/arm/cmd"
    assert arm_state_key("uam1") == "uam/uam1/arm/state"
    for bad in ["", "a/b", "a*", "x y", "**"]:
        with pytest.raises(ValueError, match="vehicle name"):
            arm_cmd_key(bad)


# ---------------------------------------------------------------- round trips


def test_command_round_trip(delivering_links):
    fc, plant, _ = delivering_links
    assert isinstance(fc, ArmLink) and isinstance(plant, PlantArmLink)
    sent = [arm_cmd(1.0 + 0.01 * k, k * 0.01) for k in range(5)]
    for c in sent:
        assert fc.send_command(c)
    got = [plant.wait_command(TIMEOUT) for _ in sent]
    for g, s in zip(got, sent, strict=True):
        assert round(g.t_s * 1e6) == round(s.t_s * 1e6)
        assert close32(g.q_sp, s.q_sp) and close32(g.qdot_sp, s.qdot_sp)
    st = plant.stats()
    assert (st.received, st.lost, st.dropped_overflow) == (5, 0, 0)
    assert fc.stats().sent == 5
    t0 = time.monotonic()
    assert plant.wait_command(0.05) is None
    assert time.monotonic() - t0 >= 0.05


def test_state_round_trip(links):
    fc, plant, _ = links
    s = arm_state(2.5)
    assert plant.send_state(s)
    got = fc.poll(TIMEOUT)
    assert len(got) == 1
    g = got[0]
    assert round(g.t_s * 1e6) == 2_500_000
    assert close32(g.q, s.q) and close32(g.qdot, s.qdot) and close32(g.f_tip_frd, s.f_tip_frd)
    assert fc.poll(0.0) == []
    assert fc.stats().received == 1 and fc.stats().last_rx_t_s == pytest.approx(2.5)


def test_lockstep_exchange(links):
    fc, plant, _ = links
    for k in range(100):
        plant.send_state(arm_state(k * 0.01))
        (st,) = fc.poll(TIMEOUT)
        assert round(st.t_s * 1e6) == k * 10_000
        fc.send_command(arm_cmd(st.t_s))
        cmd = plant.wait_command(TIMEOUT)
        assert cmd is not None and round(cmd.t_s * 1e6) == k * 10_000
    assert fc.stats().received == plant.stats().received == 100
    assert fc.stats().lost == plant.stats().lost == 0


# ---------------------------------------------------------------- hostile input


def test_bad_state_payloads_are_dropped_and_counted(links, raw_pub, sessions):
    fc, _, name = links
    pub = raw_pub(arm_state_key(name))
    good = encode_arm_state(arm_state(3.0), seq=0)
    nan = bytearray(good)
    struct.pack_into("<f", nan, 16 + 4 * 7, math.nan)  # f_tip_frd[1]
    for payload in [
        good[:-4],  # wrong size
        good + b"\x00",  # wrong size
        good[:2] + b"\x02" + good[3:],  # wrong version
        b"XY" + good[2:],  # wrong magic
        b"",  # wrong magic (nothing at all)
        encode_arm_command(arm_cmd(3.0), seq=0),  # a command on the state key
        bytes(nan),  # non-finite
    ]:
        pub.put(payload)
    sessions["raw"].delete(arm_state_key(name))  # a DELETE sample
    pub.put(encode_arm_state(arm_state(4.0), seq=1))
    got = fc.poll(TIMEOUT)
    assert [round(m.t_s * 1e6) for m in got] == [4_000_000]
    st = fc.stats()
    assert st.received == 1
    assert st.dropped_wrong_size == 2
    assert st.dropped_wrong_version == 1
    assert st.dropped_malformed == 3
    assert st.dropped_nonfinite == 1
    assert st.ignored == 1


def test_bad_command_payloads_are_dropped_and_counted(links, raw_pub):
    _, plant, name = links
    pub = raw_pub(arm_cmd_key(name))
    good = encode_arm_command(arm_cmd(1.0), seq=0)
    inf = bytearray(good)
    struct.pack_into("<f", inf, 16, math.inf)
    for payload in [good[:20], good[:2] + b"\x09" + good[3:], bytes(inf), b"\x00" * 40]:
        pub.put(payload)
    pub.put(encode_arm_command(arm_cmd(2.0), seq=1))
    cmd = plant.wait_command(TIMEOUT)
    assert cmd is not None and round(cmd.t_s * 1e6) == 2_000_000
    assert plant.wait_command(0.02) is None
    st = plant.stats()
    assert (st.received, st.dropped_wrong_size, st.dropped_wrong_version) == (1, 1, 1)
    assert (st.dropped_nonfinite, st.dropped_malformed) == (1, 1)


def test_flood_keeps_the_queue_bounded(links, raw_pub):
    fc, _, name = links
    pub = raw_pub(arm_state_key(name))
    n = 5000
    for k in range(n):
        pub.put(encode_arm_state(arm_state(k * 1e-3), seq=k))
    until(lambda: fc.stats().received == n, timeout=20.0, what="all flood samples")
    got = fc.poll()
    assert len(got) == 64  # the queue bound
    assert [round(m.t_s * 1e3) for m in got] == list(range(n - 64, n))  # the newest
    st = fc.stats()
    assert st.dropped_overflow == n - 64
    assert st.lost == 0
    assert fc.poll() == []


# ---------------------------------------------------------------- lifecycle


def test_owned_sessions_via_uri_and_close(sessions):
    port = free_port()
    plant = open_plant_arm_link(f"zenoh://127.0.0.1:{port}?queue=4", "owned")
    # BLOCK on the sender: what this checks is the receiver's queue, not a burst DROP may thin
    fc = open_arm_link(f"zenoh:?connect=tcp/127.0.0.1:{port}&congestion=block", "owned")
    try:
        assert isinstance(plant, ZenohPlantArmLink) and isinstance(fc, ZenohArmLink)
        assert fc.wait_connected(TIMEOUT) and plant.wait_connected(TIMEOUT)
        for k in range(10):
            fc.send_command(arm_cmd(k * 0.1))
        until(lambda: plant.stats().received == 10, what="commands")
        assert [round(c.t_s * 10) for c in plant.poll_commands()] == [6, 7, 8, 9]
        assert plant.stats().dropped_overflow == 6
        with pytest.raises(LinkError, match="cannot open zenoh session"):
            ZenohPlantArmLink("owned", listen=[f"tcp/127.0.0.1:{port}"])  # port taken
    finally:
        fc.close()
        plant.close()
    assert plant.session.is_closed() and fc.session.is_closed()
    assert not fc.connected
    fc.close()  # idempotent
    with pytest.raises(LinkError, match="closed"):
        fc.send_command(arm_cmd(0.0))
    assert fc.poll(0.01) == [] and plant.wait_command(0.01) is None
    assert not sessions["fc"].is_closed()  # shared sessions untouched


def test_uri_errors():
    for bad, match in [
        ("zenoh:", "needs host:port"),
        ("zenoh://127.0.0.1:7447?lissten=tcp/x:1", "unknown parameter"),
        ("zenoh://127.0.0.1:7447?congestion=maybe", "congestion_control"),
        ("mavlink+tcp://127.0.0.1:4560", "does not carry arm links"),
        ("zenoh:?listen=127.0.0.1:7447", "endpoint"),
    ]:
        with pytest.raises(ValueError, match=match):
            open_arm_link(bad, "uam")


def test_send_validation(links):
    fc, plant, _ = links
    with pytest.raises(LinkEncodeError):
        fc.send_command(ArmCommand(0.0, np.array([0.0, math.nan, 0.0])))
    with pytest.raises(LinkEncodeError):
        plant.send_state(ArmState(-1.0, np.zeros(3), np.zeros(3)))
    assert fc.stats().sent == 0 and plant.stats().sent == 0


@pytest.fixture(params=["inproc", "zenoh"])
def arm_pair(request, sessions):
    if request.param == "inproc":
        bus = InprocBus()
        fc = open_arm_link("inproc://uam", "uam", bus=bus)
        plant = open_plant_arm_link("inproc://uam", "uam", bus=bus)
    else:
        name = f"t{next(_names)}"
        plant = ZenohPlantArmLink(name, session=sessions["plant"])
        fc = ZenohArmLink(name, session=sessions["fc"])
        assert fc.wait_connected(TIMEOUT) and plant.wait_connected(TIMEOUT)
    yield fc, plant
    fc.close()
    plant.close()


def test_backends_behave_alike(arm_pair):
    fc, plant = arm_pair
    assert isinstance(fc, ArmLink) and isinstance(plant, PlantArmLink)
    assert fc.connected and plant.connected
    assert fc.send_command(arm_cmd(0.25))
    cmd = plant.wait_command(TIMEOUT)
    assert cmd.t_s == pytest.approx(0.25) and close32(cmd.q_sp, arm_cmd(0.25).q_sp)
    assert plant.send_state(arm_state(0.5))
    (st,) = fc.poll(TIMEOUT)
    assert close32(st.f_tip_frd, arm_state(0.5).f_tip_frd)
    assert plant.poll_commands() == [] and fc.poll() == []
    with pytest.raises(LinkEncodeError):
        fc.send_command(ArmCommand(0.0, np.zeros(2)))
