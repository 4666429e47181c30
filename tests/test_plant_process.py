"""The plant process (``uam-plant``) against fake controllers that follow
``docs/sitl_protocol.md``: lockstep timing, determinism, timeouts, stale commands,
disconnects, garbage on the wire, real time pacing, the CLI and SIGTERM.

Most tests use the in-process HAL; one runs over real MAVLink/TCP + Zenoh, one writes
raw bytes into the TCP stream, one drives a ``uam-plant`` subprocess. Only 127.0.0.1;
Zenoh in peer mode with explicit endpoints and scouting off (the HAL's zenoh_config).
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from uam_fc.hal import InprocBus, open_arm_link, open_plant_arm_link, open_plant_vehicle_link, open_vehicle_link
from uam_fc.hal.base import DEFAULT_LOCKSTEP_SPIN_S
from uam_fc.messages import ActuatorCommand, ArmCommand, ArmState, ImuSample, VehicleState
from uam_fc.model.mixer import Mixer
from uam_sitl.plant_process import (
    EXIT_NO_CONTROLLER,
    EXIT_OK,
    EXIT_USAGE,
    PlantProcess,
    PlantProcessError,
    build_parser,
    main,
    resolve_config,
)
from uam_sitl.world import World

from helpers import REPO, free_port, us

MISSION1 = REPO / "config" / "missions" / "mission1.yaml"
ARM_Q_SP = (0.0, -0.2, 0.1)


def hover_motors(vp) -> np.ndarray:
    """Motor commands whose thrust carries the vehicle's total weight, level."""
    mixer = Mixer(vp)
    return np.array(mixer.thrusts_to_commands(mixer.allocate(vp.total_mass * vp.gravity, np.zeros(3))))


class FakeController:
    """The controller side of the lockstep protocol, without a flight controller.

    On each ImuSample at t (after the odometry of t, same stream): wait for the arm state
    of t if one is due, then send what ``commands(t_us)`` returns, in order (default: the
    ArmCommand at arm ticks, then the ActuatorCommand, both stamped t). Records every
    stamp it sees.
    """

    def __init__(self, veh, arm, vp, *, arm_state_hz=100.0, arm_cmd_hz=100.0, script=None, policy=None):
        self.veh, self.arm, self.vp = veh, arm, vp
        self.arm_state_period_us = us(1.0 / arm_state_hz)
        self.arm_cmd_period_us = us(1.0 / arm_cmd_hz)
        self.hover = hover_motors(vp)
        self.script = script  # (t_us, default commands) -> commands to send
        self.policy = policy  # (fake, t_us) -> (motors, q_sp): feedback on the samples
        self.stream: list[tuple[str, int]] = []  # ("odo" | "imu", t_us) in arrival order
        self.ticks: list[int] = []
        self.arm_states: list[ArmState] = []
        self.last_odo: VehicleState | None = None
        self.last_imu: ImuSample | None = None
        self.arm_waits_failed = 0

    def default_commands(self, t_us: int) -> list:
        t = t_us * 1e-6
        if self.policy is not None:
            motors, q_sp = self.policy(self, t_us)
        else:
            motors, q_sp = self.hover, np.array(ARM_Q_SP)
        out = []
        if t_us % self.arm_cmd_period_us == 0:
            out.append(ArmCommand(t, np.asarray(q_sp, dtype=float), np.zeros(3)))
        out.append(ActuatorCommand(t, np.asarray(motors, dtype=float), True))
        return out

    def _arm_state_for(self, t_us: int, timeout_s: float = 2.0) -> None:
        if any(us(s.t_s) == t_us for s in self.arm_states[-2:]):
            return
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            got = self.arm.poll(timeout_s=0.05)
            self.arm_states.extend(got)
            if any(us(s.t_s) == t_us for s in got):
                return
        self.arm_waits_failed += 1

    def tick(self, imu: ImuSample) -> None:
        t_us = us(imu.t_s)
        self.ticks.append(t_us)
        self.last_imu = imu
        self.arm_states.extend(self.arm.poll(0.0))
        if t_us % self.arm_state_period_us == 0:
            self._arm_state_for(t_us)
        cmds = self.default_commands(t_us)
        if self.script is not None:
            cmds = self.script(t_us, cmds)
        for c in cmds:
            if isinstance(c, ArmCommand):
                self.arm.send_command(c)
            else:
                self.veh.send_actuators(c)

    def run(self, done, *, max_ticks=None, wall_limit_s=30.0) -> None:
        deadline = time.monotonic() + wall_limit_s
        while not done() and time.monotonic() < deadline:
            for m in self.veh.poll(timeout_s=0.02):
                if isinstance(m, VehicleState):
                    self.stream.append(("odo", us(m.t_s)))
                    self.last_odo = m
                else:
                    self.stream.append(("imu", us(m.t_s)))
                    self.tick(m)
                    if max_ticks is not None and len(self.ticks) >= max_ticks:
                        return


def start_plant(proc: PlantProcess):
    box = {}
    th = threading.Thread(target=lambda: box.setdefault("result", proc.run()), daemon=True)
    th.start()
    return th, box


def run_inproc(
    vp, *, seed=0, world=None, max_time=0.2, timeout_s=2.0, script=None, policy=None, close_after=None, **kw
):
    """Plant (thread) + FakeController (this thread) over an InprocBus."""
    bus = InprocBus(queue_len=256)
    fc_v, pl_v = bus.vehicle_links("uam")
    fc_a, pl_a = bus.arm_links("uam")
    proc = PlantProcess(
        vp,
        world,
        seed,
        "mujoco",
        pl_v,
        pl_a,
        lockstep=True,
        arm_cmd_rate_hz=100.0,
        lockstep_timeout_s=timeout_s,
        max_time_s=max_time,
        **kw,
    )
    th, box = start_plant(proc)
    fake = FakeController(fc_v, fc_a, vp, script=script, policy=policy)
    fake.run(lambda: not th.is_alive(), max_ticks=close_after)
    if close_after is not None:
        fc_v.close()
        fc_a.close()
    th.join(30.0)
    assert not th.is_alive(), "plant did not finish"
    return proc, box["result"], fake


def assert_same_logs(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


# ----------------------------------------------------------------------------- lockstep
def test_lockstep_advances_exactly_with_the_exchanges(vehicle):
    t0 = time.perf_counter()
    proc, res, fake = run_inproc(vehicle, max_time=0.2)
    wall = time.perf_counter() - t0
    assert res.exit_code == EXIT_OK and res.reason == "max time reached"
    # one HIL_SENSOR every 2 ms from t = 2 ms; the plant waited for each answer
    assert fake.ticks == [2000 * n for n in range(1, 101)]
    assert res.steps == 200 and res.sim_time_s == pytest.approx(len(fake.ticks) * 0.002, abs=1e-12)
    assert res.exchanges == 100 and res.arm_exchanges == 20
    assert res.lockstep_timeouts == 0 and res.stale_actuator_commands == res.stale_arm_commands == 0
    # ODOMETRY every 4 ms, sent just before the HIL_SENSOR of the same time
    odo = [t for kind, t in fake.stream if kind == "odo"]
    assert odo == [4000 * n for n in range(1, 51)]
    for i, (kind, t) in enumerate(fake.stream):
        if kind == "odo":
            assert fake.stream[i + 1] == ("imu", t)
    # arm state every 2 ms (the wrist sensor's 500 Hz), always there when the controller needed it
    assert [us(s.t_s) for s in fake.arm_states] == [2000 * n for n in range(1, 101)]
    assert fake.arm_waits_failed == 0
    # the plant flew our commands: armed, motors spun up toward the hover speed
    st = proc.plant.status()
    assert st.armed and res.rejected_actuator_commands == 0
    w_hover = Mixer(vehicle).command_to_speed(fake.hover[0])
    assert np.all(np.abs(st.motor_speeds - w_hover) < 0.01 * w_hover)
    # truth log: rows at t = 0, 10, ..., 200 ms
    log = proc.truth_log()
    np.testing.assert_allclose(log["t"], np.arange(21) * 0.01, rtol=0, atol=1e-12)
    assert res.log_rows == 21 and log["p_ned"].shape == (21, 3)
    print(f"\ninproc lockstep: {res.steps / wall:.0f} plant steps/s wall ({wall:.2f} s)")


def altitude_policy(fake: FakeController, t_us: int):
    """Feedback on the noisy samples: PD on odometry altitude to 0.3 m, arm q1 from the
    measured q0, so every sensor sample shapes the commands."""
    vp = fake.vp
    mixer = Mixer(vp)
    thrust = vp.total_mass * vp.gravity
    if fake.last_odo is not None:
        thrust += 8.0 * (fake.last_odo.p_ned[2] + 0.3) + 3.0 * fake.last_odo.v_ned[2]
    thrust += 0.5 * fake.last_imu.omega_frd[0]
    f = mixer.allocate(min(max(thrust, 0.0), 30.0), np.zeros(3))
    q0 = fake.arm_states[-1].q[0] if fake.arm_states else 0.0
    return np.clip(mixer.thrusts_to_commands(f), 0.0, 1.0), (0.0, -0.3 + 0.5 * q0, 0.0)


def test_lockstep_is_deterministic(vehicle):
    a = run_inproc(vehicle, seed=3, max_time=0.3, policy=altitude_policy)
    b = run_inproc(vehicle, seed=3, max_time=0.3, policy=altitude_policy)
    c = run_inproc(vehicle, seed=4, max_time=0.3, policy=altitude_policy)
    for _proc, res, _ in (a, b, c):
        assert res.exit_code == EXIT_OK and res.lockstep_timeouts == 0 and res.exchanges == 150
    assert_same_logs(a[0].truth_log(), b[0].truth_log())
    # the noise really travels through the messages: another seed, another flight
    assert a[0].truth_log()["p_ned"][-1, 2] < -0.01  # it took off
    assert not np.array_equal(a[0].truth_log()["p_ned"], c[0].truth_log()["p_ned"])


@pytest.mark.wallclock
def test_lockstep_timeout_keeps_the_last_command(vehicle):
    ref_proc, ref, _ = run_inproc(vehicle, max_time=0.14)

    def silent_after_100ms(t_us, cmds):
        return cmds if t_us <= 100_000 else []

    t0 = time.perf_counter()
    proc, res, fake = run_inproc(vehicle, max_time=0.14, timeout_s=0.05, script=silent_after_100ms)
    wall = time.perf_counter() - t0
    assert res.exit_code == EXIT_OK and res.steps == 140
    # IMU ticks 102..140 ms: 20 actuator waits, arm ticks 110..140 ms: 4 arm waits
    assert res.actuator_timeouts == 20 and res.arm_timeouts == 4 and res.lockstep_timeouts == 24
    assert res.exchanges == 50 and res.arm_exchanges == 10
    assert fake.ticks[-1] == 140_000 and len(fake.ticks) == 70  # it kept stepping
    assert 24 * 0.05 * 0.9 < wall < 10.0  # each wait was bounded by the timeout
    # holding the last (constant) commands gives exactly the run where they kept coming
    assert_same_logs(ref_proc.truth_log(), proc.truth_log())
    assert proc.plant.status().armed


def test_stale_and_future_commands_are_dropped_and_counted(vehicle):
    ref_proc, _, _ = run_inproc(vehicle, max_time=0.1)
    full = np.ones(4)

    def script(t_us, cmds):
        t = t_us * 1e-6
        if t_us == 40_000:  # a stale full-throttle command before the right one
            return [ActuatorCommand(t - 0.002, full, True)] + cmds
        if t_us == 50_000:  # arm tick: a stale arm command first
            return [ArmCommand(t - 0.01, np.array((1.0, -1.0, 1.0)), np.zeros(3))] + cmds
        if t_us == 62_000:  # only a stale one: the plant must time out, not apply it
            return [ActuatorCommand(0.06, full, True)]
        if t_us == 70_000:  # a command from the future, then the right one
            return [ActuatorCommand(t + 0.002, full, True)] + cmds
        return cmds

    proc, res, _ = run_inproc(vehicle, max_time=0.1, timeout_s=0.05, script=script)
    assert res.exit_code == EXIT_OK
    assert res.stale_actuator_commands == 2 and res.stale_arm_commands == 1 and res.future_commands == 1
    assert res.actuator_timeouts == 1 and res.arm_timeouts == 0 and res.exchanges == 49
    # none of the dropped commands reached the physics
    assert_same_logs(ref_proc.truth_log(), proc.truth_log())


@pytest.mark.wallclock
def test_controller_disconnect_writes_the_log_and_exits_0(vehicle, tmp_path):
    log_path, summary_path = tmp_path / "truth.npz", tmp_path / "out" / "summary.json"
    t0 = time.perf_counter()
    proc, res, fake = run_inproc(vehicle, max_time=None, close_after=30, log_path=log_path, summary_path=summary_path)
    assert time.perf_counter() - t0 < 1.5  # noticed at once, not after a lockstep timeout
    assert res.exit_code == EXIT_OK and res.reason == "controller disconnected"
    assert res.exchanges == 30 and res.lockstep_timeouts == 0
    assert res.steps in (60, 62)  # seen right after the last answer, or at the next tick
    with np.load(log_path) as z:
        t = z["t"]
        assert z["p_ned"].shape == (t.size, 3)
    np.testing.assert_allclose(t, np.arange(t.size) * 0.01, rtol=0, atol=1e-12)
    assert t.size == 7  # 0 .. 60 ms
    summary = json.loads(summary_path.read_text())
    assert summary["exit"] == 0 and summary["reason"] == "controller disconnected"
    assert summary["steps"] == res.steps and summary["sim_time_s"] == pytest.approx(res.sim_time_s)
    assert summary["lockstep_timeouts"] == 0 and summary["stale_commands"] == 0
    assert summary["vehicle_link"]["received"] == 30 and summary["arm_link"]["received"] == 6
    assert summary["rejected_actuator_commands"] == 0 and summary["rejected_arm_commands"] == 0


@pytest.mark.wallclock
def test_nothing_advances_before_the_controller_connects(vehicle):
    veh = open_plant_vehicle_link("mavlink+tcp://127.0.0.1:0")
    bus = InprocBus()
    try:
        proc = PlantProcess(
            vehicle,
            None,
            0,
            "mujoco",
            veh,
            bus.arm_links("a")[1],
            lockstep=True,
            arm_cmd_rate_hz=100.0,
            connect_timeout_s=0.3,
        )
        t0 = time.perf_counter()
        res = proc.run()
        assert time.perf_counter() - t0 < 2.0
        assert res.exit_code == EXIT_NO_CONTROLLER and "did not connect" in res.reason
        assert res.steps == 0 and res.sim_time_s == 0.0 and res.log_rows == 0

        # stop() from another thread while waiting: a clean exit 0
        proc = PlantProcess(
            vehicle,
            None,
            0,
            "mujoco",
            veh,
            bus.arm_links("b")[1],
            lockstep=True,
            arm_cmd_rate_hz=100.0,
            connect_timeout_s=30.0,
        )
        th, box = start_plant(proc)
        time.sleep(0.2)
        t0 = time.perf_counter()
        proc.stop()
        th.join(5.0)
        assert not th.is_alive() and time.perf_counter() - t0 < 1.0
        assert box["result"].exit_code == EXIT_OK and box["result"].reason == "stopped"
        assert box["result"].steps == 0
    finally:
        veh.close()


def test_invalid_configuration_is_rejected(vehicle):
    bus = InprocBus()
    v, a = bus.vehicle_links("x")[1], bus.arm_links("x")[1]
    with pytest.raises(PlantProcessError, match="multiple of the IMU period"):
        PlantProcess(vehicle, None, 0, "mujoco", v, a, lockstep=True, arm_cmd_rate_hz=200.0 / 3.0)
    with pytest.raises(PlantProcessError, match="arm_cmd_rate_hz"):
        PlantProcess(vehicle, None, 0, "mujoco", v, a, lockstep=True, arm_cmd_rate_hz=300.0)
    with pytest.raises(PlantProcessError, match="log_hz"):
        PlantProcess(vehicle, None, 0, "mujoco", v, a, lockstep=True, arm_cmd_rate_hz=100.0, log_hz=0.0)
    with pytest.raises(PlantProcessError, match="lockstep_timeout_s"):
        PlantProcess(vehicle, None, 0, "mujoco", v, a, lockstep=True, arm_cmd_rate_hz=100.0, lockstep_timeout_s=0.0)
    with pytest.raises(PlantProcessError, match="lockstep must be"):
        PlantProcess(vehicle, None, 0, "mujoco", v, a, lockstep=1, arm_cmd_rate_hz=100.0)
    for bad in (-1e-6, math.nan, 2.0):
        with pytest.raises(PlantProcessError, match="lockstep_spin_s"):
            PlantProcess(vehicle, None, 0, "mujoco", v, a, lockstep=True, arm_cmd_rate_hz=100.0, lockstep_spin_s=bad)


# ----------------------------------------------------------------------------- real links
def _lockstep_over_mavlink_and_zenoh(vehicle, tmp_path, spin_s) -> dict:
    """0.3 s of lockstep against a fake controller over real links; the truth log."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    zport = free_port()
    name = f"plantproc-test-{int(spin_s * 1e6)}"
    pl_v = open_plant_vehicle_link("mavlink+tcp://127.0.0.1:0")
    pl_a = open_plant_arm_link(f"zenoh://127.0.0.1:{zport}", name)
    fc_a = fc_v = None
    try:
        proc = PlantProcess(
            vehicle,
            None,
            5,
            "mujoco",
            pl_v,
            pl_a,
            lockstep=True,
            arm_cmd_rate_hz=100.0,
            max_time_s=0.3,
            connect_timeout_s=15.0,
            log_path=tmp_path / "t.npz",
            lockstep_spin_s=spin_s,
        )
        th, box = start_plant(proc)
        fc_a = open_arm_link(f"zenoh://127.0.0.1:{zport}", name)
        assert fc_a.wait_connected(10.0)
        fc_v = open_vehicle_link(f"mavlink+tcp://127.0.0.1:{pl_v.port}")
        fake = FakeController(fc_v, fc_a, vehicle, policy=altitude_policy)
        t0 = time.perf_counter()
        fake.run(lambda: not th.is_alive())
        th.join(10.0)
        res = box["result"]
        wall = time.perf_counter() - t0
        assert res.exit_code == EXIT_OK and res.reason == "max time reached"
        assert fake.ticks == [2000 * n for n in range(1, 151)] and fake.arm_waits_failed == 0
        assert res.exchanges == 150 and res.arm_exchanges == 30
        assert res.lockstep_timeouts == 0 and res.stale_actuator_commands == res.stale_arm_commands == 0
        assert res.vehicle_link.received == 150 and res.arm_link.received == 30
        assert res.vehicle_link.dropped_malformed == 0 and res.vehicle_link.lost == 0
        assert res.arm_link.lost == 0 and res.peer_lockstep is True
        assert res.vehicle_link.sent == 150 + 75  # HIL_SENSOR + ODOMETRY
        assert res.arm_link.sent == 150  # arm states at the wrist sensor's 500 Hz (commands in: 100 Hz)
        with np.load(tmp_path / "t.npz") as z:
            np.testing.assert_allclose(z["t"], np.arange(31) * 0.01, rtol=0, atol=1e-12)
        print(f"\nMAVLink+Zenoh lockstep (spin {spin_s * 1e6:g} us): {res.steps / wall:.0f} plant steps/s wall")
        return proc.truth_log()
    finally:
        for link in (fc_v, fc_a, pl_a, pl_v):
            if link is not None:
                link.close()


@pytest.mark.wallclock
def test_lockstep_over_mavlink_and_zenoh(vehicle, tmp_path):
    slept = _lockstep_over_mavlink_and_zenoh(vehicle, tmp_path / "sleep", 0.0)
    spun = _lockstep_over_mavlink_and_zenoh(vehicle, tmp_path / "spin", DEFAULT_LOCKSTEP_SPIN_S)
    # Polling the links before sleeping on them changes when the plant sees a command,
    # never what it computes: the same flight, sample for sample.
    assert_same_logs(slept, spun)


def test_garbage_on_the_vehicle_link_is_dropped_and_counted(vehicle):
    from pymavlink.dialects.v20 import common as mavlink2

    pl_v = open_plant_vehicle_link("mavlink+tcp://127.0.0.1:0")
    bus = InprocBus(queue_len=256)
    fc_a, pl_a = bus.arm_links("g")
    sock = None
    try:
        proc = PlantProcess(
            vehicle,
            None,
            0,
            "mujoco",
            pl_v,
            pl_a,
            lockstep=True,
            arm_cmd_rate_hz=100.0,
            max_time_s=0.1,
            lockstep_timeout_s=1.0,
        )
        th, box = start_plant(proc)
        sock = socket.create_connection(("127.0.0.1", pl_v.port), timeout=5.0)
        sock.settimeout(0.05)
        enc = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        dec = mavlink2.MAVLink(None)
        hover = hover_motors(vehicle).tolist()
        rng = np.random.default_rng(12)
        bursts = garbage_bytes = ticks = 0

        def frame(t_us):
            msg = enc.hil_actuator_controls_encode(
                t_us,
                hover + [0.0] * 12,
                mavlink2.MAV_MODE_FLAG_SAFETY_ARMED | mavlink2.MAV_MODE_FLAG_HIL_ENABLED,
                mavlink2.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP,
            )
            raw = msg.pack(enc)
            enc.seq = (enc.seq + 1) % 256
            return raw

        deadline = time.monotonic() + 20.0
        while th.is_alive() and time.monotonic() < deadline:
            try:
                data = sock.recv(65536)
            except TimeoutError:
                continue
            if not data:
                break
            for m in dec.parse_buffer(data) or []:
                if m.get_type() != "HIL_SENSOR":
                    continue
                t_us = m.time_usec
                ticks += 1
                if t_us % 10_000 == 0:
                    fc_a.send_command(ArmCommand(t_us * 1e-6, np.array(ARM_Q_SP), np.zeros(3)))
                out = b""
                if ticks % 5 == 0:  # random bytes before the real answer
                    junk = rng.integers(0, 256, size=int(rng.integers(20, 300)), dtype=np.uint8).tobytes()
                    out += junk
                    bursts += 1
                    garbage_bytes += len(junk)
                elif ticks % 7 == 0:  # a copy of the answer with a broken CRC
                    bad = bytearray(frame(t_us))
                    bad[-1] ^= 0xFF
                    out += bytes(bad)
                    bursts += 1
                    garbage_bytes += len(bad)
                sock.sendall(out + frame(t_us))
            fc_a.poll(0.0)
        th.join(10.0)
        res = box["result"]
        assert res.exit_code == EXIT_OK and res.reason == "max time reached"
        assert ticks == 50 and bursts > 10
        assert res.exchanges == 50 and res.lockstep_timeouts == 0
        s = res.vehicle_link
        assert s.dropped_malformed == bursts and s.bytes_discarded == garbage_bytes
        assert s.received == 50 and s.dropped_invalid == s.dropped_nonfinite == 0
    finally:
        if sock is not None:
            sock.close()
        pl_v.close()


# ----------------------------------------------------------------------------- real time
@pytest.mark.wallclock
def test_realtime_paces_to_the_wall_clock(vehicle):
    bus = InprocBus(queue_len=256)
    fc_v, pl_v = bus.vehicle_links("rt")
    fc_a, pl_a = bus.arm_links("rt")
    proc = PlantProcess(vehicle, None, 0, "mujoco", pl_v, pl_a, lockstep=False, arm_cmd_rate_hz=100.0, max_time_s=0.5)
    hover = hover_motors(vehicle)
    t0 = time.perf_counter()
    th, box = start_plant(proc)
    n_imu = 0
    while th.is_alive() and time.perf_counter() - t0 < 10.0:
        for m in fc_v.poll(timeout_s=0.01):
            if isinstance(m, ImuSample):  # answer with the newest sample's time, never late on purpose
                n_imu += 1
                fc_v.send_actuators(ActuatorCommand(m.t_s, hover, True))
        for s in fc_a.poll(0.0):
            fc_a.send_command(ArmCommand(s.t_s, np.array(ARM_Q_SP), np.zeros(3)))
    th.join(5.0)
    res = box["result"]
    assert res.exit_code == EXIT_OK and res.reason == "max time reached"
    assert res.steps == 500 and res.sim_time_s == pytest.approx(0.5)
    rt = res.realtime
    # paced: not faster than real time, and slots run + skipped fit the wall time
    assert 0.5 <= res.wall_time_s < 2.0
    assert (res.steps + rt.skipped_steps - 1) * 1e-3 <= res.wall_time_s
    assert 0.0 <= rt.lateness_p50_s <= rt.lateness_p99_s <= rt.lateness_max_s
    assert res.exchanges == 0 and res.lockstep_timeouts == 0  # it never waited
    assert res.commands_applied > 100 and res.arm_commands_applied > 10 and proc.plant.status().armed
    assert n_imu == 250
    print(
        f"\nrealtime: wall {res.wall_time_s:.3f} s for 0.5 s, skipped {rt.skipped_steps}, "
        f"late>1ms {rt.late_steps}, lateness p50 {rt.lateness_p50_s * 1e6:.0f} us "
        f"p99 {rt.lateness_p99_s * 1e6:.0f} us max {rt.lateness_max_s * 1e6:.0f} us"
    )


# ----------------------------------------------------------------------------- CLI
def test_cli_resolves_mission_vehicle_seed_and_rates(tmp_path):
    args = build_parser().parse_args(["--mission", str(MISSION1), "--tlog", str(tmp_path / "a b.tlog")])
    cfg = resolve_config(args)
    assert cfg.seed == 1 and cfg.vp.name == "f450-arm3" and cfg.vehicle_name == "f450-arm3"
    assert len(cfg.world.disturbances) == 1 and cfg.world.disturbances[0].t_start == 17.0
    assert cfg.lockstep and cfg.arm_cmd_rate_hz == 100.0 and cfg.engine == "mujoco"
    assert cfg.lockstep_spin_s == DEFAULT_LOCKSTEP_SPIN_S > 0.0  # a process of its own: it polls
    assert cfg.arm_link_uri == "zenoh://127.0.0.1:7447"
    assert cfg.vehicle_link_uri.startswith("mavlink+tcp://127.0.0.1:4560?tlog=")
    from uam_fc.hal import parse_link_uri

    assert parse_link_uri(cfg.vehicle_link_uri).params["tlog"] == [str(tmp_path / "a b.tlog")]

    cfg = resolve_config(
        build_parser().parse_args(["--seed", "7", "--realtime", "--arm-cmd-rate", "50", "--vehicle-name", "v2"])
    )
    assert cfg.seed == 7 and not cfg.lockstep and cfg.arm_cmd_rate_hz == 50.0 and cfg.vehicle_name == "v2"
    default = World()
    assert cfg.world.contact_planes == () and cfg.world.disturbances == ()
    assert cfg.world.ground == default.ground and cfg.world.sensors == default.sensors

    ctrl = tmp_path / "ctrl.yaml"
    ctrl.write_text("rates: {inner_hz: 500, arm_hz: 50}\n")
    assert resolve_config(build_parser().parse_args(["--controller", str(ctrl)])).arm_cmd_rate_hz == 50.0


def test_cli_errors_exit_2(tmp_path, capsys):
    assert main(["--mission", str(tmp_path / "missing.yaml"), "--quiet"]) == EXIT_USAGE
    assert "missing.yaml" in capsys.readouterr().err
    assert main(["--vehicle-link", "inproc://uam", "--quiet"]) == EXIT_USAGE
    assert "InprocBus" in capsys.readouterr().err
    assert main(["--vehicle-link", "inproc://uam", "--tlog", "x.tlog", "--quiet"]) == EXIT_USAGE
    assert "--tlog" in capsys.readouterr().err
    assert main(["--lockstep-spin-us", "-1", "--quiet"]) == EXIT_USAGE
    assert "--lockstep-spin-us" in capsys.readouterr().err


@pytest.mark.wallclock
def test_sigterm_stops_a_plant_subprocess_cleanly(vehicle, tmp_path):
    from pymavlink import mavutil

    tport, zport = free_port(), free_port()
    name = "sigterm-test"
    log, summary, tlog = tmp_path / "truth.npz", tmp_path / "summary.json", tmp_path / "plant.tlog"
    cmd = [
        sys.executable,
        "-m",
        "uam_sitl.plant_process",
        "--vehicle-link",
        f"mavlink+tcp://127.0.0.1:{tport}",
        "--arm-link",
        f"zenoh://127.0.0.1:{zport}",
        "--vehicle-name",
        name,
        "--log",
        str(log),
        "--summary",
        str(summary),
        "--tlog",
        str(tlog),
        "--connect-timeout",
        "30",
    ]
    proc = subprocess.Popen(
        cmd,
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        cwd=tmp_path,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    fc_v = fc_a = None
    try:
        fc_a = open_arm_link(f"zenoh://127.0.0.1:{zport}", name)
        assert fc_a.wait_connected(30.0), "plant subprocess did not come up"
        fc_v = open_vehicle_link(f"mavlink+tcp://127.0.0.1:{tport}")
        fake = FakeController(fc_v, fc_a, vehicle)
        fake.run(lambda: proc.poll() is not None, max_ticks=50, wall_limit_s=30.0)
        assert len(fake.ticks) == 50
        t_sig = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        fake.run(lambda: proc.poll() is not None, wall_limit_s=10.0)  # keep answering meanwhile
        rc = proc.wait(timeout=10.0)
        assert time.monotonic() - t_sig < 5.0
        err = proc.stderr.read().decode()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for link in (fc_v, fc_a):
            if link is not None:
                link.close()
    assert rc == 0, err
    s = json.loads(summary.read_text())
    assert s["reason"] == "stopped" and s["exit"] == 0 and s["lockstep_timeouts"] == 0
    assert s["exchanges"] >= 50 and s["steps"] >= 100
    with np.load(log) as z:
        t = z["t"]
    assert t.size >= 11
    np.testing.assert_allclose(t, np.arange(t.size) * 0.01, rtol=0, atol=1e-12)
    # the tlog is a standard .tlog with our HIL_SENSOR out and the controller's answers in
    m = mavutil.mavlink_connection(str(tlog))
    kinds = {}
    while (msg := m.recv_match()) is not None:
        kinds[msg.get_type()] = kinds.get(msg.get_type(), 0) + 1
    assert kinds.get("HIL_SENSOR", 0) >= 50 and kinds.get("HIL_ACTUATOR_CONTROLS", 0) >= 50
    assert "stopped" in err
