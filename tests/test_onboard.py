"""The onboard process (``uam_fc.onboard``) against a plant that follows docs/sitl_protocol.md.

The plant here is :class:`FakePlant`: ``uam_sitl.plant.Plant`` (MuJoCo engine) behind the
plant-side HAL links in a thread, doing what ``uam-plant`` does per step in lockstep: step,
publish arm state, ODOMETRY, HIL_SENSOR, then wait for the arm command (on arm ticks) and the
actuator message stamped with the step's time. Most tests use the in-process bus; one flies
over real MAVLink/TCP and Zenoh on loopback (free ports, multicast scouting off), through
the command line, with malformed traffic injected on both links; one runs the CLI as a child
process and stops it with SIGTERM.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from uam_fc.config import load_vehicle
from uam_fc.flight_log import merge_logs
from uam_fc.hal.inproc import InprocBus
from uam_fc.messages import ArmState
from uam_fc.mission import load_mission
from uam_fc.model.arm import Arm
from uam_fc.onboard import EXIT_INCOMPLETE, EXIT_OK, EXIT_PLANT_LOST, Onboard, OnboardOptions, main
from uam_fc.trajectory import SequencerFailure
from uam_sitl.plant import Plant
from uam_sitl.plant_log import plant_log_row
from uam_sitl.world import World, load_world

from helpers import VEHICLE_YAML, free_port, hop, us

# The take-off with a 1 s hold: a 4 s mission.
HOP = hop(1.0)

# The arm is told to reach forward after the arm link has died: it must not move.
REACH = """
mission:
  name: reach
  start: ground
  steps:
    - {type: takeoff, altitude: 1.0, duration: 2.0}
    - {type: arm_move, target_frd: [0.15, 0.0, 0.3], duration: 1.0}
    - {type: hold, duration: 0.5}
world:
  seed: 4
"""

FC_LOG_COLUMNS = {
    "t",
    "t_mission",
    "step_index",
    "step_kind",
    "airborne",
    "q_sp",
    "p_ref_ned",
    "ee_ref_ned",
    "ee_est_ned",
    "motors",
    "thrust_n",
    "tau_hat_frd",
    "d_hat_ned",
    "nav_p_ned",
    "armed",
    "mission_active",
    "failsafe",
    "odometry_lost",
    "arm_link_lost",
}


# ----------------------------------------------------------------------------------
# The plant side
# ----------------------------------------------------------------------------------
class FakePlant(threading.Thread):
    """Plant half of the SITL protocol in a thread (lockstep or paced real time).

    ``stop_odometry_at`` / ``stop_arm_at`` (s): stop publishing that stream from then on;
    ``close_at`` (s): close both links (plant death); ``calls``: {t: fn()} run once at t;
    ``t_end``: last step. Records what it receives, its truth every 10 ms and its waits
    that timed out (``lockstep_timeouts``).
    """

    def __init__(self, vp, vehicle, arm, *, world=None, seed=0, lockstep=True, arm_cmd_rate_hz=100.0,
                 t_end=20.0, timeout_s=2.0, stop_odometry_at=None, stop_arm_at=None, close_at=None,
                 calls=None, wait_connected_s=0.0):  # fmt: skip
        super().__init__(daemon=True)
        self.vp, self.vehicle, self.arm = vp, vehicle, arm
        self.world = World() if world is None else world
        self.seed = seed
        self.lockstep = lockstep
        self.arm_us = us(1.0 / arm_cmd_rate_hz)
        self.t_end, self.timeout_s = t_end, timeout_s
        self.stop_odometry_at, self.stop_arm_at, self.close_at = stop_odometry_at, stop_arm_at, close_at
        self.calls = dict(calls or {})
        self.wait_connected_s = wait_connected_s
        self.actuators: list = []  # (t_s, motors, armed) accepted per step
        self.arm_cmds: list = []  # (t_s, q_sp) accepted per arm tick
        self.truth: list[dict] = []
        self.lockstep_timeouts = 0
        self.closed_monotonic: float | None = None
        self.error: BaseException | None = None
        self.plant: Plant | None = None
        self.halt = threading.Event()

    def run(self) -> None:
        try:
            self._run()
        except BaseException as exc:  # reported by the test through .error
            self.error = exc
        finally:
            if self.closed_monotonic is None:
                self._close()

    def _close(self) -> None:
        self.closed_monotonic = time.monotonic()
        self.vehicle.close()
        self.arm.close()

    def _wait(self, get, t_us: int):
        """The command stamped ``t_us`` (older ones are skipped), or None."""
        deadline = time.monotonic() + self.timeout_s
        while True:
            cmd = get(0.05)
            if cmd is not None:
                c_us = us(cmd.t_s)
                if c_us == t_us:
                    return cmd
                if c_us > t_us:
                    raise AssertionError(f"command from the future: {cmd.t_s} at t = {t_us * 1e-6}")
                continue
            if not self.vehicle.connected:
                return None
            if time.monotonic() > deadline:
                self.lockstep_timeouts += 1
                return None

    def _publish(self, plant: Plant, meas) -> None:
        t = plant.t_s
        if meas.arm is not None and not (self.stop_arm_at is not None and t >= self.stop_arm_at):
            self.arm.send_state(meas.arm)
        if meas.odometry is not None and not (self.stop_odometry_at is not None and t >= self.stop_odometry_at):
            self.vehicle.send_state(meas.odometry)
        if meas.imu is not None:
            self.vehicle.send_imu(meas.imu)

    def _run(self) -> None:
        self.plant = plant = Plant(self.vp, self.world, engine="mujoco", seed=self.seed)
        if self.wait_connected_s:
            assert self.vehicle.wait_connected(self.wait_connected_s), "controller did not connect (vehicle)"
            assert self.arm.wait_connected(self.wait_connected_s), "controller did not connect (arm)"
        act = arm_cmd = None
        k = 0
        t_wall0 = time.monotonic()
        while not self.halt.is_set():
            if self.lockstep:
                meas = plant.step(act, arm_cmd) if k > 0 else plant.sensors_due()
                act = arm_cmd = None
            else:
                delay = t_wall0 + k * plant.dt - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                acts = self.vehicle.poll_actuators()
                cmds = self.arm.poll_commands()
                act = acts[-1] if acts else None
                arm_cmd = cmds[-1] if cmds else None
                if act is not None:
                    self.actuators.append((act.t_s, act.motors, act.armed))
                meas = plant.step(act, arm_cmd)
            t = plant.t_s
            t_us = us(t)
            for tc in [tc for tc in self.calls if t >= tc]:
                self.calls.pop(tc)()
            if self.close_at is not None and t >= self.close_at:
                self._close()
                return
            if t_us % 10_000 == 0:
                self.truth.append(plant_log_row(plant))
            self._publish(plant, meas)
            if self.lockstep and meas.imu is not None:
                if t_us % self.arm_us == 0:
                    arm_cmd = self._wait(self.arm.wait_command, t_us)
                    if arm_cmd is not None:
                        self.arm_cmds.append((arm_cmd.t_s, arm_cmd.q_sp.copy()))
                act = self._wait(self.vehicle.wait_actuators, t_us)
                if act is None and not self.vehicle.connected:
                    return  # the controller finished and closed its links
                if act is not None:
                    self.actuators.append((act.t_s, act.motors.copy(), act.armed))
            if t >= self.t_end:
                return
            k += 1

    def truth_arrays(self) -> dict:
        return {k: np.array([r[k] for r in self.truth]) for k in self.truth[0]}


# ----------------------------------------------------------------------------------
# Fixtures and a runner
# ----------------------------------------------------------------------------------
def mission_file(tmp_path: Path, text: str, name: str = "m.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def fly_inproc(vp, cp, mission_text, tmp_path, *, plant_kw=None, onboard_kw=None, stop_at=None):
    """One lockstep run over the in-process bus; returns (result, plant, onboard)."""
    path = mission_file(tmp_path, mission_text) if mission_text else None
    mf = load_mission(path) if path else None
    world = load_world(path) if path else World()
    seed = world.seed
    bus = InprocBus()
    fc_v, pl_v = bus.vehicle_links("uam")
    fc_a, pl_a = bus.arm_links("uam")
    kw = dict(lockstep=True, arm_state_rate_hz=world.sensors.arm_state_rate_hz)
    kw.update(onboard_kw or {})
    onboard = Onboard(vp, cp, mf.mission if mf else None, fc_v, fc_a, OnboardOptions(**kw))
    calls = {}
    if stop_at is not None:
        t_stop, fn = stop_at
        calls[t_stop] = lambda: fn(onboard)
    plant = FakePlant(vp, pl_v, pl_a, world=world, seed=seed, calls=calls, **(plant_kw or {}))
    plant.start()
    result = onboard.run()
    plant.join(timeout=10.0)
    assert not plant.is_alive(), "the plant did not finish"
    if plant.error is not None:
        raise plant.error
    return result, plant, onboard


@pytest.fixture(scope="module")
def hop_run(vp, cp, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("hop")
    t0 = time.perf_counter()
    result, plant, onboard = fly_inproc(
        vp, cp, HOP, tmp, onboard_kw=dict(log_path=tmp / "fc_log.npz", summary_path=tmp / "fc_summary.json")
    )
    return result, plant, onboard, tmp, time.perf_counter() - t0


# ----------------------------------------------------------------------------------
# Lockstep over the in-process bus
# ----------------------------------------------------------------------------------
def test_lockstep_mission_completes_at_the_target(hop_run):
    result, plant, onboard, tmp, wall = hop_run
    print(
        f"\nhop (4 s mission) inproc lockstep: {result.ticks} ticks in {result.stats.wall_time_s:.2f} s wall = "
        f"{result.stats.ticks_per_s_wall:.0f} ticks/s; latency p50 {result.stats.latency.p50_s * 1e6:.0f} us, "
        f"p99 {result.stats.latency.p99_s * 1e6:.0f} us; update p50 {result.stats.update.p50_s * 1e6:.0f} us"
    )
    assert result.exit_code == EXIT_OK and result.completed, result.reason
    assert result.reason == "mission complete"
    assert not result.odometry_failsafe and not result.arm_link_lost
    assert plant.lockstep_timeouts == 0
    # The vehicle is at the takeoff altitude, above its start.
    x = plant.plant.state
    assert abs(x[2] - (-1.0)) < 0.05, x[:3]
    assert np.hypot(x[0], x[1]) < 0.05, x[:3]
    # The mission started at 10 ms (first arm state, on the 100 Hz grid) and lasted 4 s.
    started = [e for e in result.events if e.event == "mission_started"]
    assert len(started) == 1 and started[0].t_s == pytest.approx(0.01)
    assert result.mission_time_s == pytest.approx(4.0, abs=0.011)
    # Every HIL_SENSOR (500 Hz from 2 ms) was answered with actuators stamped with its time.
    t_act = np.array([a[0] for a in plant.actuators])
    n = len(t_act)
    assert np.array_equal(np.round(t_act * 1e6), np.arange(1, n + 1) * 2000)
    assert result.ticks == n
    # One arm command on every 100 Hz tick, stamped with it (the plant waited for each).
    t_arm = np.array([a[0] for a in plant.arm_cmds])
    assert np.array_equal(np.round(t_arm * 1e6), np.arange(1, len(t_arm) + 1) * 10_000)
    assert result.stats.arm_cmd_misaligned == 0 and result.stats.duplicate_samples == 0
    # Disarmed until the mission starts, armed after.
    armed = np.array([a[2] for a in plant.actuators])
    assert not armed[t_act < 0.0099].any() and armed[t_act > 0.0101].all()


def test_log_and_summary_are_written(hop_run):
    result, plant, onboard, tmp, wall = hop_run
    log = np.load(tmp / "fc_log.npz")
    assert FC_LOG_COLUMNS <= set(log.files)
    t = log["t"]
    # One row per 10 ms of controller time from the first tick on the grid.
    assert np.allclose(np.diff(t), 0.01, atol=1e-9)
    assert t[0] == pytest.approx(0.01) and len(t) == len(result.log)
    assert log["motors"].shape == (len(t), 4)
    assert np.all(log["armed"][1:]) and not log["failsafe"].any()
    assert np.allclose(log["t_mission"], t - 0.01, atol=1e-9)
    assert np.array_equal(log["t_plant"], t)  # lockstep: the tick's time is the plant's
    # The estimate the controller flew on agrees with the truth the plant logged.
    truth = plant.truth_arrays()
    common, ia, ib = np.intersect1d(np.round(t * 1e6), np.round(truth["t"] * 1e6), return_indices=True)
    assert len(common) > 300
    assert np.max(np.abs(log["nav_p_ned"][ia] - truth["p_ned"][ib])) < 0.03
    s = json.loads((tmp / "fc_summary.json").read_text())
    assert s["completed"] is True and s["exit_code"] == 0 and s["mode"] == "lockstep"
    assert s["links"]["vehicle"]["received"] == result.vehicle_link.received > 0
    assert s["links"]["arm"]["received"] > 0
    assert s["fc"] == {"rejected_samples": 0, "control_faults": 0}
    assert s["timing"]["state_to_actuator_latency_s"]["count"] == result.ticks
    assert s["timing"]["scheduler"] is None
    assert s["log_rows"] == len(t)
    assert [e["event"] for e in s["events"]] == ["mission_started"]
    assert s["sequencer_warnings"] == [] and s["sequencer_failures"] == []
    # a task not done shows beside the warnings as its failure's dict
    f = SequencerFailure("timeout", 2.5, 1, "steps[1] (goto): not within 0.05 m of [0.0, 0.0, -1.0] 10.0 s after ...")
    assert dataclasses.replace(result, sequencer_failures=(f,)).summary()["sequencer_failures"] == [f.to_dict()]


def test_two_lockstep_runs_give_identical_logs(hop_run, vp, cp, tmp_path):
    first = hop_run[0].log.arrays()
    second, _, _ = fly_inproc(vp, cp, HOP, tmp_path)
    again = second.log.arrays()
    assert first.keys() == again.keys()
    for k in first:
        assert np.array_equal(first[k], again[k], equal_nan=first[k].dtype.kind == "f"), k


def test_odometry_timeout_starts_a_failsafe_descent_and_lands(vp, cp, tmp_path):
    result, plant, onboard = fly_inproc(vp, cp, HOP, tmp_path, plant_kw=dict(stop_odometry_at=2.0))
    assert result.exit_code == EXIT_INCOMPLETE and not result.completed
    assert "landed and disarmed" in result.reason
    ev = {e.event: e for e in result.events}
    # Last odometry at 1.996 s; the timeout (0.5 s of simulated time: failsafe.odometry_timeout,
    # by default the navigation's dead-reckoning horizon nav.dead_reckoning_s) trips at the
    # first tick after 2.496 s.
    assert ev["odometry_timeout"].t_s == pytest.approx(2.498, abs=1e-9)
    assert "failsafe descent" in ev["odometry_timeout"].detail
    t_fs = ev["odometry_timeout"].t_s
    t_land = ev["failsafe_landed"].t_s
    assert t_land > t_fs + 1.0
    truth = plant.truth_arrays()
    t, z, q = truth["t"], truth["p_ned"][:, 2], truth["q_wxyz"]
    # Descending at 0.5 m/s once the climb has been stopped, then down on the ground.
    z_fs = np.interp(t_fs, t, z)
    assert z_fs < -0.6
    sel = (t > t_fs + 0.6) & (z < z_fs + 0.5 * (t - t_fs) - 1e-9) & (z < -0.15)
    rate = np.polyfit(t[sel], z[sel], 1)[0]
    assert sel.sum() > 20 and rate == pytest.approx(0.5, abs=0.1)
    assert z[-1] > -0.05
    # Level while descending (airborne, above 5 cm): tilt below 5 deg. On the ground, until the
    # land detector disarms, the vehicle rocks on the plant's ground contact with its arm below
    # it (up to 11 deg since the failsafe trips at the 0.5 s navigation horizon, not 0.1 s);
    # that is the ground model's business, not the descent's.
    # The descent ends at the first touchdown (5 cm above the ground): the arm's tool reaches
    # it first and the vehicle may bounce on the ground model before the detector disarms.
    tilt = np.degrees(2 * np.arcsin(np.clip(np.hypot(q[:, 1], q[:, 2]), 0, 1)))
    t_touch = t[(t > t_fs) & (z >= -0.05)][0]
    assert np.max(tilt[(t > t_fs) & (t < t_touch)]) < 5.0
    # The last command disarmed the motors; the log shows the failsafe.
    assert plant.actuators[-1][2] is False and not np.any(plant.actuators[-1][1])
    log = result.log.arrays()
    assert log["failsafe"][log["t"] > t_fs + 0.01].all() and not log["failsafe"][log["t"] < t_fs].any()
    assert np.array_equal(log["step_kind"][log["failsafe"]], np.zeros(log["failsafe"].sum()))


def test_arm_timeout_holds_the_arm_setpoint(vp, cp, tmp_path):
    result, plant, onboard = fly_inproc(
        vp, cp, REACH, tmp_path, plant_kw=dict(stop_arm_at=1.0), onboard_kw=dict(lockstep_timeout_s=0.3)
    )
    ev = {e.event: e for e in result.events}
    # Last arm state at 0.998 s (500 Hz); 0.2 s of simulated time later the link is declared lost.
    assert ev["arm_link_timeout"].t_s == pytest.approx(1.2, abs=1e-9)
    t_lost = ev["arm_link_timeout"].t_s
    # The mission went on (vehicle flew it) but ended with the arm held: not completed.
    assert result.exit_code == EXIT_INCOMPLETE and result.arm_link_lost
    assert "arm link lost" in result.reason
    assert result.mission_time_s == pytest.approx(3.5, abs=0.011)
    # One lockstep wait for the missing arm state timed out; after that no more waiting.
    assert result.stats.arm_state_wait_timeouts == 1
    assert plant.lockstep_timeouts == 0
    # Every arm command after the loss is the last setpoint, bit for bit, still one per arm tick.
    t_cmd = np.array([c[0] for c in plant.arm_cmds])
    q_cmd = np.array([c[1] for c in plant.arm_cmds])
    held = q_cmd[t_cmd > t_lost]
    assert len(held) > 200
    assert np.array_equal(held, np.broadcast_to(held[0], held.shape))
    assert np.array_equal(np.round(t_cmd * 1e6), np.arange(1, len(t_cmd) + 1) * 10_000)
    # The feedforward froze on the last arm state the controller got.
    assert onboard.fc.arm_state.t_s == pytest.approx(0.998)
    # The arm_move would have swung the arm forward; it stayed hanging.
    q_goal = Arm(vp.arm).inverse_kinematics(np.array([0.15, 0.0, 0.3]), np.zeros(3))
    assert np.max(np.abs(q_goal)) > 0.3
    q_end = plant.plant.state[13:16]
    assert np.max(np.abs(q_end)) < 0.05, q_end
    assert np.max(np.abs(held[0])) < 0.05
    assert plant.plant.state[2] == pytest.approx(-1.0, abs=0.06)
    log = result.log.arrays()
    assert log["arm_link_lost"][log["t"] > t_lost + 0.01].all()


@pytest.mark.wallclock
def test_plant_death_ends_the_run_with_exit_3(vp, cp, tmp_path):
    cp = dataclasses.replace(cp, failsafe=dataclasses.replace(cp.failsafe, plant_timeout=0.3))
    result, plant, onboard = fly_inproc(
        vp, cp, HOP, tmp_path, plant_kw=dict(close_at=1.0),
        onboard_kw=dict(log_path=tmp_path / "log.npz", summary_path=tmp_path / "s.json"),
    )  # fmt: skip
    returned = time.monotonic()
    assert result.exit_code == EXIT_PLANT_LOST and not result.completed
    assert "plant lost" in result.reason
    took = returned - plant.closed_monotonic
    assert 0.3 <= took < 0.3 + 0.5, took
    assert result.stats.t_end_s == pytest.approx(0.998)
    assert [e.event for e in result.events] == ["mission_started", "vehicle_link_lost"]
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["exit_code"] == 3 and "plant lost" in s["reason"]
    assert len(np.load(tmp_path / "log.npz")["t"]) == len(result.log) > 90


def test_idle_without_mission_stays_disarmed_until_stopped(vp, cp, tmp_path):
    result, plant, onboard = fly_inproc(vp, cp, None, tmp_path, stop_at=(0.5, lambda ob: ob.stop()))
    assert result.exit_code == EXIT_OK and "idle" in result.reason
    assert result.mission is None and not result.completed
    assert [e.event for e in result.events] == ["idle"]
    motors = np.array([a[1] for a in plant.actuators])
    armed = np.array([a[2] for a in plant.actuators])
    assert len(plant.actuators) >= 249 and not armed.any() and not motors.any()
    assert abs(plant.plant.state[2]) < 0.01
    log = result.log.arrays()
    assert not log["armed"].any() and not log["mission_active"].any()
    # Idle holds where it started (the estimate there), and the arm posture.
    assert np.allclose(log["p_ref_ned"][-1], log["nav_p_ned"][-1], atol=0.01)
    assert np.max(np.abs(plant.plant.state[13:16])) < 0.01


def test_stop_by_signal_during_a_mission_exits_128_plus_signal(vp, cp, tmp_path):
    result, plant, onboard = fly_inproc(vp, cp, HOP, tmp_path, stop_at=(0.3, lambda ob: ob.stop(signal.SIGINT)))
    assert result.exit_code == 130 and not result.completed
    assert "SIGINT" in result.reason


# ----------------------------------------------------------------------------------
# Real time
# ----------------------------------------------------------------------------------
@pytest.mark.wallclock
def test_realtime_run_reports_lateness_and_latency(vp, cp, tmp_path):
    bus = InprocBus()
    fc_v, pl_v = bus.vehicle_links("uam")
    fc_a, pl_a = bus.arm_links("uam")
    onboard = Onboard(vp, cp, None, fc_v, fc_a, OnboardOptions(lockstep=False, summary_path=tmp_path / "s.json"))
    plant = FakePlant(vp, pl_v, pl_a, lockstep=False, t_end=30.0)
    plant.start()
    live = []
    timer = threading.Timer(1.2, onboard.stop)
    peek = threading.Timer(0.6, lambda: live.append(onboard.stats()))
    timer.start()
    peek.start()
    try:
        result = onboard.run()
    finally:
        timer.cancel()
        peek.cancel()
        plant.halt.set()
        plant.join(timeout=5.0)
    assert plant.error is None, plant.error
    st = result.stats
    sch = st.scheduler
    print(
        f"\nrealtime 500 Hz, 1.2 s: {sch.ticks} ticks, missed {sch.missed_ticks}, overruns {sch.overruns}; "
        f"lateness p50 {sch.lateness_p50_s * 1e6:.0f} us p99 {sch.lateness_p99_s * 1e6:.0f} us "
        f"max {sch.lateness_max_s * 1e6:.0f} us; state-to-actuator latency p50 {st.latency.p50_s * 1e6:.0f} us "
        f"p99 {st.latency.p99_s * 1e6:.0f} us max {st.latency.max_s * 1e6:.0f} us (n = {st.latency.count}); "
        f"update p50 {st.update.p50_s * 1e6:.0f} us"
    )
    assert result.exit_code == EXIT_OK and st.mode == "realtime"
    # Statistics can be read while the loop runs (e.g. by a ground-station thread).
    assert len(live) == 1 and 100 < live[0].ticks < result.ticks and live[0].scheduler.ticks > 100
    assert sch.ticks - 1 <= result.ticks <= sch.ticks and 300 <= sch.ticks <= 700  # the stop tick sends nothing
    assert sch.ticks + sch.missed_ticks == pytest.approx(1.2 * 500, abs=30)
    assert 0.0 <= sch.lateness_p50_s <= sch.lateness_p99_s <= sch.lateness_max_s < 1.0
    assert sch.interval_p50_s == pytest.approx(0.002, abs=0.001)
    assert st.latency.count > 100
    assert 0.0 <= st.latency.p50_s <= st.latency.p99_s <= st.latency.max_s < 1.0
    assert 0.0 < st.update.p50_s <= st.update.p99_s
    # The plant got disarmed commands, stamped with the plant's own sample times.
    assert len(plant.actuators) > 100 and not any(a[2] for a in plant.actuators)
    stamps = np.array([a[0] for a in plant.actuators])
    assert np.all(np.diff(stamps) >= 0) and 0.0 < stamps[-1] <= plant.plant.t_s
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["timing"]["scheduler"]["ticks"] == sch.ticks
    assert s["timing"]["state_to_actuator_latency_s"]["p99_s"] == pytest.approx(st.latency.p99_s)


# ----------------------------------------------------------------------------------
# Real links, through the command line
# ----------------------------------------------------------------------------------
def _inject_garbage(vehicle, arm, vehicle_name: str) -> None:
    """Malformed traffic on both links: must be dropped and counted, never crash the loop."""
    from pymavlink.dialects.v20 import common as mavlink2

    enc = mavlink2.MAVLink(None, srcSystem=1, srcComponent=200)
    nan21 = [math.nan] * 21
    odo_nan = enc.odometry_encode(1, 1, 12, math.nan, 0, 0, [1, 0, 0, 0], 0, 0, 0, 0, 0, 0, nan21, nan21, 0, 6, 100)
    odo_badq = enc.odometry_encode(1, 1, 12, 0, 0, 0, [2, 0, 0, 0], 0, 0, 0, 0, 0, 0, nan21, nan21, 0, 6, 100)
    imu_bits = enc.hil_sensor_encode(1, 0, 0, -9.81, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    good = bytearray(enc.heartbeat_encode(6, 8, 0, 0, 4).pack(enc))
    good[-1] ^= 0xFF  # bad CRC
    for frame in (b"\x00\x01garbage\x02", bytes(good), odo_nan.pack(enc), odo_badq.pack(enc), imu_bits.pack(enc)):
        vehicle._send_frame(frame)  # raw bytes on the plant's stream (test-only reach-in)
    key = f"uam/{vehicle_name}/arm/state"
    arm.session.put(key, b"junk")
    arm.session.put(key, struct.pack("<2sBBIQ9f", b"UA", 1, 2, 0, 0, math.nan, *([0.0] * 8)))


@pytest.mark.wallclock
def test_real_mavlink_and_zenoh_mission_through_the_cli(vp, tmp_path, capsys):
    from pymavlink import mavutil

    from uam_fc.hal.mavlink_plant import MavlinkPlantVehicleLink
    from uam_fc.hal.zenoh_arm import ZenohPlantArmLink

    mission = mission_file(tmp_path, HOP)
    load_mission(mission)
    world = load_world(mission)
    seed = world.seed
    zport = free_port()
    pl_v = MavlinkPlantVehicleLink("127.0.0.1", 0)
    pl_a = ZenohPlantArmLink(vp.name, listen=[f"tcp/127.0.0.1:{zport}"])
    plant = FakePlant(
        vp, pl_v, pl_a, world=world, seed=seed, wait_connected_s=20.0,
        calls={1.0: lambda: _inject_garbage(pl_v, pl_a, vp.name)},
    )  # fmt: skip
    plant.start()
    argv = [
        "--mission", str(mission), "--vehicle-link", f"mavlink+tcp://127.0.0.1:{pl_v.port}",
        "--arm-link", f"zenoh://127.0.0.1:{zport}", "--lockstep", "--log", str(tmp_path / "fc_log.npz"),
        "--summary", str(tmp_path / "fc_summary.json"), "--tlog", str(tmp_path / "fc.tlog"),
    ]  # fmt: skip
    t0 = time.perf_counter()
    code = main(argv)
    wall = time.perf_counter() - t0
    plant.join(timeout=10.0)
    assert not plant.is_alive() and plant.error is None, plant.error
    out = capsys.readouterr()
    assert code == EXIT_OK, out.err
    s = json.loads((tmp_path / "fc_summary.json").read_text())
    print(
        f"\nhop over MAVLink/TCP + Zenoh: {s['ticks']} ticks in {wall:.2f} s wall (process {s['wall_time_s']:.2f} s) = "
        f"{s['ticks_per_s_wall']:.0f} ticks/s; latency p50 "
        f"{s['timing']['state_to_actuator_latency_s']['p50_s'] * 1e6:.0f} us "
        f"p99 {s['timing']['state_to_actuator_latency_s']['p99_s'] * 1e6:.0f} us"
    )
    assert s["completed"] is True and json.loads(out.out)["completed"] is True
    assert plant.lockstep_timeouts == 0
    assert abs(plant.plant.state[2] + 1.0) < 0.05
    log = np.load(tmp_path / "fc_log.npz")
    assert FC_LOG_COLUMNS <= set(log.files)
    assert np.allclose(np.diff(log["t"]), 0.01, atol=1e-9)
    # The garbage was dropped and counted by the HAL, under the first check it failed.
    lv, la = s["links"]["vehicle"], s["links"]["arm"]
    assert (
        lv["dropped_malformed"] >= 1
        and lv["bytes_discarded"] >= 10
        and lv["dropped_nonfinite"] == 1
        and lv["dropped_invalid"] == 2
    )
    assert la["dropped_malformed"] == 1 and la["dropped_nonfinite"] == 1
    assert s["fc"]["rejected_samples"] == 0
    # The vehicle link was recorded as a .tlog that pymavlink reads.
    tl = mavutil.mavlink_connection(str(tmp_path / "fc.tlog"))
    n_act = 0
    while (m := tl.recv_match(type="HIL_ACTUATOR_CONTROLS")) is not None:
        assert m.flags & mavutil.mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
        n_act += 1
    tl.close()
    assert n_act == s["ticks"]


@pytest.mark.wallclock
def test_sigterm_stops_an_idle_cli_process_cleanly(tmp_path):
    from uam_fc.hal.mavlink_plant import MavlinkPlantVehicleLink
    from uam_fc.hal.zenoh_arm import ZenohPlantArmLink

    vp = load_vehicle(VEHICLE_YAML)
    zport = free_port()
    pl_v = MavlinkPlantVehicleLink("127.0.0.1", 0)
    pl_a = ZenohPlantArmLink("idle", listen=[f"tcp/127.0.0.1:{zport}"])
    plant = FakePlant(vp, pl_v, pl_a, wait_connected_s=30.0, t_end=120.0)
    plant.start()
    argv = [
        sys.executable, "-m", "uam_fc.onboard", "--vehicle-link", f"mavlink+tcp://127.0.0.1:{pl_v.port}",
        "--arm-link", f"zenoh://127.0.0.1:{zport}", "--vehicle-name", "idle", "--no-estimator",
        "--log", str(tmp_path / "log.npz"), "--summary", str(tmp_path / "s.json"),
    ]  # fmt: skip
    proc = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env={**os.environ, "PYTHONUNBUFFERED": "1"}
    )
    try:
        deadline = time.monotonic() + 30.0
        while len(plant.actuators) < 100:  # flying (idle) in lockstep
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no lockstep traffic"
            time.sleep(0.02)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=15.0)
    finally:
        if proc.poll() is None:
            proc.kill()
        plant.join(timeout=10.0)
    assert proc.returncode == EXIT_OK, err.decode()
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["exit_code"] == 0 and "SIGTERM" in s["reason"] and s["mission"] is None
    assert len(np.load(tmp_path / "log.npz")["t"]) == s["log_rows"] > 0
    assert not any(a[2] for a in plant.actuators)


def test_cli_errors_are_one_line_and_exit_2(tmp_path, capsys):
    bad = mission_file(tmp_path, "mission:\n  steps: []\n", "bad.yaml")
    cases = [
        ["--mission", str(bad)],
        ["--vehicle", str(tmp_path / "missing.yaml")],
        ["--vehicle-link", "udp://127.0.0.1:1"],
        ["--arm-link", "zenoh://127.0.0.1:7447?bogus=1"],
        ["--vehicle-link", "inproc://uam"],  # needs a bus: not from the command line
        ["--lockstep-spin-us", "-5"],
        ["--lockstep-spin-us", "nan"],
    ]
    for argv in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert err.startswith("uam-fc: ") and "\n" not in err, err


def test_constructor_rejects_bad_rates_and_timeouts(vp, cp):
    bus = InprocBus()
    fc_v, _ = bus.vehicle_links("x")
    fc_a, _ = bus.arm_links("x")
    for kw in (
        dict(arm_state_rate_hz=0.0),
        dict(log_hz=math.nan),
        dict(lockstep_spin_s=-1e-3),
        dict(lockstep_spin_s=math.nan),
    ):
        with pytest.raises(ValueError):
            Onboard(vp, cp, None, fc_v, fc_a, OnboardOptions(lockstep=True, **kw))
    bad_timeout = dataclasses.replace(cp, failsafe=dataclasses.replace(cp.failsafe, odometry_timeout=-1.0))
    with pytest.raises(ValueError):
        Onboard(vp, bad_timeout, None, fc_v, fc_a, OnboardOptions(lockstep=True))
    with pytest.raises(TypeError):
        Onboard(vp, cp, None, fc_v, fc_a, OnboardOptions(lockstep=True), clock=object())


def test_arm_states_from_the_past_are_counted_as_duplicates(vp, cp):
    """In lockstep an arm state stamped at or before the newest one used is dropped."""
    bus = InprocBus()
    fc_v, pl_v = bus.vehicle_links("d")
    fc_a, pl_a = bus.arm_links("d")
    ob = Onboard(vp, cp, None, fc_v, fc_a, OnboardOptions(lockstep=True))
    intake = ob.arm_intake
    pl_a.send_state(ArmState(0.02, np.zeros(3), np.zeros(3)))
    used = intake.drain(0.0, None)
    assert used.t_s == 0.02
    pl_a.send_state(ArmState(0.01, np.zeros(3), np.zeros(3)))
    assert intake.drain(0.0, used) is None and intake.duplicates == 1
    assert ob.stats().duplicate_samples == 1


@pytest.mark.wallclock
def test_realtime_mission_flies_and_completes(vp, cp, tmp_path):
    """The same mission in real time: scheduler on the monotonic clock, plant paced at 1 kHz."""
    mpath = mission_file(tmp_path, HOP)
    mf = load_mission(mpath)
    world = load_world(mpath)
    seed = world.seed
    bus = InprocBus()
    fc_v, pl_v = bus.vehicle_links("uam")
    fc_a, pl_a = bus.arm_links("uam")
    onboard = Onboard(vp, cp, mf.mission, fc_v, fc_a, OnboardOptions(lockstep=False))
    plant = FakePlant(vp, pl_v, pl_a, world=world, seed=seed, lockstep=False, t_end=30.0)
    plant.start()
    try:
        result = onboard.run()
    finally:
        plant.halt.set()
        plant.join(timeout=5.0)
    assert plant.error is None, plant.error
    assert result.exit_code == EXIT_OK and result.completed, result.reason
    assert result.mission_time_s == pytest.approx(4.0, abs=0.05)
    assert abs(plant.plant.state[2] + 1.0) < 0.1, plant.plant.state[:3]
    # Every 2 ms period of the run is accounted for, run or skipped (the scheduler does not
    # queue up missed ticks), and the loop kept running. How many it ran is the machine's speed
    # as much as the code's (CI under load: 1315 of 2012), measured by bench/bench_sitl.py.
    sch = result.stats.scheduler
    periods = result.stats.wall_time_s * 500.0
    assert sch.ticks + sch.missed_ticks == pytest.approx(periods, rel=0.03), (sch, periods)
    assert sch.ticks > 0.5 * periods, sch
    log = result.log.arrays()
    assert FC_LOG_COLUMNS <= set(log) and np.all(np.diff(log["t"]) > 0.0)
    # Each row says which plant time it computed from, so it joins the plant's truth although
    # the two clocks differ: every row after the first sample does, the nav estimate agrees.
    tp = log["t_plant"]
    assert np.all(np.diff(tp) >= 0.0) and tp[-1] <= plant.plant.t_s
    truth = plant.truth_arrays()
    merged = merge_logs(log, truth)
    # The truth starts at 10 ms and ends at the last 10 ms the plant logged before it was halted,
    # which under load can be a few ms before the newest sample the controller saw: the rows
    # within the truth's span (half a period either side) all join.
    span = (tp >= 0.005) & (tp <= truth["t"][-1] + 0.005 + 1e-9)
    assert merged["t"].size == np.count_nonzero(span) > 1500 // 5
    assert np.count_nonzero(tp >= 0.005) - np.count_nonzero(span) <= 1  # at most the last row
    assert np.max(np.abs(merged["nav_p_ned"] - merged["p_ned"])) < 0.03


def test_rt_priority_sets_fifo_on_the_calling_thread_or_says_why():
    """The policy of uam-fc's loop (uam_fc.realtime.apply_policy): SCHED_FIFO for the calling
    thread when privileged; otherwise one warning line and the normal policy; priority 0 asks
    for nothing. In a child process, so the test runner keeps its own policy. Out of range:
    uam-fc refuses it as a configuration error."""
    code = (
        "import os, sys\n"
        "from uam_fc.realtime import apply_policy\n"
        "g, w = apply_policy(0)\n"
        "print('after0', os.sched_getscheduler(0), w)\n"
        "g, w = apply_policy(7, lock_memory=False)\n"
        "print(w or '', file=sys.stderr)\n"
        "print('after7', os.sched_getscheduler(0), os.sched_getparam(0).sched_priority, g.scheduler)\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert f"after0 {os.SCHED_OTHER} None" in p.stdout
    if os.geteuid() == 0:
        assert f"after7 {os.SCHED_FIFO} 7 SCHED_FIFO" in p.stdout
    else:
        assert "SCHED_FIFO 7 (not permitted)" in p.stderr and f"after7 {os.SCHED_OTHER} 0 SCHED_OTHER" in p.stdout
    p = subprocess.run(
        [sys.executable, "-m", "uam_fc.onboard", "--realtime", "--rt-priority", "100", "--no-gcs"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2 and "--rt-priority 100: 0 (normal policy) or 1..99" in p.stderr
