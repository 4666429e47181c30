"""Fault injection (uam_fc.hal.faults) and lockstep SITL runs under drops, delays and garbage.

Plant (PlantProcess, in a thread) and controller (Onboard) in one process, over the in-process
bus or real MAVLink/TCP + Zenoh on 127.0.0.1 (Zenoh peer mode, explicit endpoints, scouting
off: the HAL's zenoh_config). Every run is bounded (mission time limit, thread joins).
"""

from __future__ import annotations

import dataclasses
import json
import threading
import time

import numpy as np
import pytest

from uam_fc.hal import faults
from uam_fc.hal.base import ArmLink, VehicleLink
from uam_fc.hal.faults import FaultLinkStats, FaultSpec, FaultyArmLink, FaultyVehicleLink, wrap_faults
from uam_fc.hal.inproc import InprocBus
from uam_fc.hal.uri import open_plant_arm_link, open_plant_vehicle_link
from uam_fc.messages import ActuatorCommand, ImuSample
from uam_fc.mission import load_mission
from uam_fc.onboard import EXIT_OK, Onboard, OnboardOptions
from uam_sitl.plant_process import PlantProcess
from uam_sitl.world import load_world

from helpers import free_port, hop

# Take-off and a 1 s hold: a 4 s mission ending at 1 m.
HOP = hop(1.0)

TARGET = np.array([0.0, 0.0, -1.0])


# ----------------------------------------------------------------------------------
# URI parsing and wrapper semantics
# ----------------------------------------------------------------------------------
def test_wrap_faults_splits_the_uri():
    inner, spec = wrap_faults(
        "faults+mavlink+tcp://127.0.0.1:4560?lockstep=0&fault_drop=0.05&fault_delay_ms=3&fault_seed=1"
    )
    assert inner == "mavlink+tcp://127.0.0.1:4560?lockstep=0"
    assert spec == FaultSpec(drop=0.05, delay_s=0.003, seed=1)
    inner, spec = wrap_faults("faults+zenoh:?listen=tcp/127.0.0.1:7448&fault_garbage_hz=1000&fault_delay_share=0.2")
    assert inner == "zenoh:?listen=tcp/127.0.0.1:7448" and spec.garbage_hz == 1000.0 and spec.delay_share == 0.2
    assert wrap_faults("faults+inproc://uam") == ("inproc://uam", FaultSpec())
    assert wrap_faults("inproc://uam") == ("inproc://uam", None)
    assert faults.parse_link_uri("faults+inproc://uam?fault_drop=0.1").name == "uam"
    for bad in (
        "faults+inproc://uam?fault_drop=2",
        "faults+inproc://uam?fault_bogus=1",
        "faults+inproc://uam?fault_delay_ms=-1",
        "faults+inproc://uam?fault_seed=x",
        "inproc://uam?fault_drop=0.1",
        "faults+inproc://uam?fault_drop=0.1&fault_drop=0.2",
    ):
        with pytest.raises(ValueError):
            wrap_faults(bad)


def _imu(t):
    return ImuSample(t, np.zeros(3), np.array([0.0, 0.0, -9.81]))


def test_delay_is_fifo_on_the_receive_clock_and_idle_releases():
    bus = InprocBus()
    fc_v, pl_v = bus.vehicle_links("v")
    link = faults.open_vehicle_link("faults+inproc://v?fault_delay_ms=3", bus=bus)
    assert isinstance(link, FaultyVehicleLink) and isinstance(link, VehicleLink)
    arm = faults.open_arm_link("faults+inproc://v?fault_drop=0.1", "x", bus=bus)
    assert isinstance(arm, FaultyArmLink) and isinstance(arm, ArmLink)
    assert not isinstance(faults.open_vehicle_link("inproc://w", bus=bus), FaultyVehicleLink)
    pl_v.send_imu(_imu(0.001))
    assert link.poll(0.0) == []  # held: receive clock 1 ms < 1 ms + 3 ms
    pl_v.send_imu(_imu(0.002))
    pl_v.send_imu(_imu(0.004))
    got = link.poll(0.0)  # receive clock 4 ms: the first is due, the others wait (FIFO)
    assert [round(m.t_s * 1e6) for m in got] == [1000]
    st = link.stats()
    assert st.fault_delayed == 3 and st.fault_held_back == 1 and st.last_rx_t_s == pytest.approx(0.001)
    # The plant goes quiet (lockstep: it waits for our answer): a blocking poll releases all.
    t0 = time.monotonic()
    got = link.poll(0.5)
    assert [round(m.t_s * 1e6) for m in got] == [2000, 4000]
    assert time.monotonic() - t0 < 0.1
    assert link.stats().fault_idle_releases == 1
    link.close()


def test_drops_are_seeded_and_counted_both_ways():
    def run(seed):
        bus = InprocBus()
        _, pl_v = bus.vehicle_links("v")
        link = FaultyVehicleLink(bus.vehicle_links("v")[0], drop=0.2, seed=seed)
        got, n_cmd = [], []
        for k in range(1, 501):
            pl_v.send_imu(_imu(k * 1e-3))
            got += [round(m.t_s * 1e6) for m in link.poll(0.0)]
            assert link.send_actuators(ActuatorCommand(k * 1e-3, np.zeros(4), False))
            n_cmd.extend(round(c.t_s * 1e6) for c in pl_v.poll_actuators())
        return got, n_cmd, link.stats()

    a, n_a, st = run(1)
    b, n_b, _ = run(1)
    c, _, _ = run(2)
    assert a == b and n_a == n_b and a != c
    assert isinstance(st, FaultLinkStats)
    assert 60 < st.fault_dropped_rx < 140 and len(a) == 500 - st.fault_dropped_rx
    assert 60 < st.fault_dropped_tx < 140 and len(n_a) == st.sent == 500 - st.fault_dropped_tx
    assert st.received == 500  # the inner link accepted them all
    assert "fault_dropped_rx" in dataclasses.asdict(st)


def test_garbage_needs_a_wire_link():
    bus = InprocBus()
    with pytest.raises(ValueError, match="garbage"):
        FaultyArmLink(bus.arm_links("a")[0], garbage_hz=100.0)


# ----------------------------------------------------------------------------------
# Lockstep missions under faults
# ----------------------------------------------------------------------------------
def fly(
    vp, cp, tmp_path, *, transport, fc_vehicle_uri_q, fc_arm_uri_q, plant_timeout=0.02, fc_timeout=0.02, max_time=20.0
):
    """One lockstep mission, PlantProcess in a thread and Onboard here; returns (result, plant result, proc)."""
    mpath = tmp_path / "hop.yaml"
    mpath.write_text(HOP)
    mf = load_mission(mpath)
    world = load_world(mpath)
    seed = world.seed
    name = "faulttest"
    bus = InprocBus()
    if transport == "inproc":
        pl_v = open_plant_vehicle_link("inproc://uam", bus=bus)
        pl_a = open_plant_arm_link("inproc://uam", name, bus=bus)
        v_uri, a_uri = "inproc://uam", "inproc://uam"
    else:
        zport = free_port()
        pl_v = open_plant_vehicle_link("mavlink+tcp://127.0.0.1:0")
        pl_a = open_plant_arm_link(f"zenoh://127.0.0.1:{zport}", name)
        v_uri, a_uri = f"mavlink+tcp://127.0.0.1:{pl_v.port}", f"zenoh://127.0.0.1:{zport}"
    sep = lambda u: "&" if "?" in u else "?"  # noqa: E731
    fc_v = fc_a = None
    try:
        proc = PlantProcess(
            vp,
            world,
            seed,
            "mujoco",
            pl_v,
            pl_a,
            lockstep=True,
            arm_cmd_rate_hz=cp.rates.arm_hz,
            lockstep_timeout_s=plant_timeout,
            connect_timeout_s=15.0,
            max_time_s=max_time,
        )
        box = {}
        th = threading.Thread(target=lambda: box.setdefault("r", proc.run()), daemon=True)
        th.start()
        fc_v = faults.open_vehicle_link("faults+" + v_uri + sep(v_uri) + fc_vehicle_uri_q, bus=bus)
        fc_a = faults.open_arm_link("faults+" + a_uri + sep(a_uri) + fc_arm_uri_q, name, bus=bus)
        onboard = Onboard(
            vp,
            cp,
            mf.mission,
            fc_v,
            fc_a,
            OnboardOptions(
                lockstep=True,
                arm_state_rate_hz=world.sensors.arm_state_rate_hz,
                lockstep_timeout_s=fc_timeout,
                max_mission_time_s=8.0,
                connect_timeout_s=15.0,
                summary_path=tmp_path / "fc_summary.json",
            ),
        )
        t0 = time.perf_counter()
        result = onboard.run()
        wall = time.perf_counter() - t0
        th.join(20.0)
        assert not th.is_alive(), "the plant did not finish"
        pres = box["r"]
    finally:
        for link in (fc_v, fc_a, pl_a, pl_v):
            if link is not None:
                link.close()
    print(
        f"\n{transport}: {result.ticks} ticks in {wall:.2f} s wall; plant lockstep timeouts "
        f"{pres.lockstep_timeouts}; fc vehicle {fault_summary(result.vehicle_link)}, arm "
        f"{fault_summary(result.arm_link)}"
    )
    return result, pres, proc


def fault_summary(st) -> str:
    keys = (
        "fault_dropped_rx",
        "fault_dropped_tx",
        "fault_delayed",
        "fault_held_back",
        "fault_idle_releases",
        "fault_garbage",
        "dropped_malformed",
        "dropped_nonfinite",
        "dropped_invalid",
    )
    return ", ".join(f"{k}={getattr(st, k)}" for k in keys if getattr(st, k))


def assert_mission_ok(result, pres, proc):
    assert result.exit_code == EXIT_OK and result.completed, result.reason
    assert result.reason == "mission complete"
    assert not result.odometry_failsafe and not result.arm_link_lost
    x = proc.plant.state
    err = np.linalg.norm(np.asarray(x[:3]) - TARGET)
    assert err < 0.05, (x[:3], err)
    assert pres.exit_code == 0 and pres.reason == "controller disconnected", pres.reason


FAULTS = "fault_drop=0.05&fault_delay_ms=3&fault_delay_share=0.1"


@pytest.mark.wallclock
@pytest.mark.parametrize("transport", ["inproc", "mavlink"])
def test_mission_completes_with_drops_and_delays_on_both_links(vp, cp, tmp_path, transport):
    result, pres, proc = fly(
        vp,
        cp,
        tmp_path,
        transport=transport,
        fc_vehicle_uri_q=FAULTS + "&fault_seed=1",
        fc_arm_uri_q=FAULTS + "&fault_seed=2",
    )
    assert_mission_ok(result, pres, proc)
    for st in (result.vehicle_link, result.arm_link):
        assert st.fault_dropped_rx > 0 and st.fault_dropped_tx > 0 and st.fault_delayed > 0
        assert st.fault_held_back > 0
    # Dropped HIL_SENSORs and dropped commands cost the plant one (short) lockstep wait each.
    assert pres.lockstep_timeouts > 0 and pres.actuator_timeouts > 0 and pres.arm_timeouts > 0
    assert pres.actuator_timeouts >= result.vehicle_link.fault_dropped_tx
    # The summary carries the injected-fault counters.
    s = json.loads((tmp_path / "fc_summary.json").read_text())
    assert s["links"]["vehicle"]["fault_dropped_rx"] == result.vehicle_link.fault_dropped_rx
    assert s["links"]["arm"]["fault_dropped_tx"] == result.arm_link.fault_dropped_tx


@pytest.mark.wallclock
def test_mission_completes_with_garbage_at_1khz_on_both_links(vp, cp, tmp_path):
    g = "fault_garbage_hz=1000&fault_drop=0.02"
    result, pres, proc = fly(
        vp, cp, tmp_path, transport="mavlink", fc_vehicle_uri_q=g + "&fault_seed=3", fc_arm_uri_q=g + "&fault_seed=4"
    )
    assert_mission_ok(result, pres, proc)
    lv, la = result.vehicle_link, result.arm_link
    sim_s = pres.sim_time_s
    # about 1000 injections per second of (receive-clock) time on each link
    assert lv.fault_garbage >= 900 * (sim_s - 0.1) and la.fault_garbage >= 900 * (sim_s - 0.1)
    assert lv.dropped_malformed > 0 and lv.dropped_nonfinite > 0 and lv.dropped_invalid > 0
    assert lv.dropped_wrong_sysid > 0 and lv.bytes_discarded > 0
    assert la.dropped_malformed > 0 and la.dropped_nonfinite > 0 and la.dropped_wrong_version > 0
    assert la.dropped_wrong_size > 0
    # Garbage never reached the controller: it rejected nothing, the sequence counters are clean.
    assert result.rejected_samples == 0 and lv.lost == 0 and la.lost == 0
