"""The flight's ULog (``uam_fc.ulog``), read back with pyulog, PX4's own parser.

The writer against pyulog: every field of every type, the info, the parameters, the
logged strings; the recorder: what pyulog reads is what the recorder wrote, topic by topic,
timestamps included; pyulog's command-line tools on a flight; the topics PX4 Flight Review
plots; mission 1 in process (its ``flight.ulg`` against its ``log.npz``); the onboard loop
with ``--ulog``; a file cut at any byte, and a writer killed with SIGKILL, still open.
"""

from __future__ import annotations

import io
import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pyulog = pytest.importorskip("pyulog")
from pyulog import ULog  # noqa: E402

from uam_fc.ulog import TOPICS, UlogWriter, controller_param_values  # noqa: E402
from uam_fc.ulog.writer import LOG_LEVELS  # noqa: E402

from helpers import REPO  # noqa: E402

MISSION1 = REPO / "config" / "missions" / "mission1.yaml"
BIN = Path(sys.executable).parent

# What PX4 Flight Review's plots read: topic -> fields (pyulog's flattened names)
FLIGHT_REVIEW = {
    "vehicle_local_position": ["x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "heading", "xy_valid", "z_valid"],
    "vehicle_local_position_setpoint": ["x", "y", "z", "vx", "vy", "vz", "acceleration[0]", "thrust[2]", "yaw"],
    "vehicle_attitude": ["q[0]", "q[1]", "q[2]", "q[3]"],
    "vehicle_attitude_setpoint": ["q_d[0]", "q_d[1]", "q_d[2]", "q_d[3]", "thrust_body[2]"],
    "vehicle_angular_velocity": ["xyz[0]", "xyz[1]", "xyz[2]"],
    "vehicle_rates_setpoint": ["roll", "pitch", "yaw", "thrust_body[2]"],
    "actuator_motors": [f"control[{i}]" for i in range(4)],
    "vehicle_status": ["nav_state", "arming_state", "failsafe"],
    "sensor_combined": ["gyro_rad[0]", "accelerometer_m_s2[2]"],
}


def read(data: bytes) -> ULog:
    return ULog(io.BytesIO(data))


def topic(ulog: ULog, name: str):
    return ulog.get_dataset(name).data


# ----------------------------------------------------------------------------------
# The writer
# ----------------------------------------------------------------------------------
ALL_TYPES = (
    ("uint64_t", "timestamp"),
    ("int8_t", "i8"),
    ("uint8_t", "u8"),
    ("int16_t", "i16"),
    ("uint16_t", "u16"),
    ("int32_t", "i32"),
    ("uint32_t", "u32"),
    ("int64_t", "i64"),
    ("float", "f"),
    ("double", "d"),
    ("bool", "b"),
    ("float[3]", "v"),
    ("int16_t[2]", "k"),
)


def test_writer_round_trips_every_type_info_parameters_and_strings():
    f = io.BytesIO()
    w = UlogWriter(f, start_us=123)
    w.add_format("all_types", ALL_TYPES)
    w.add_format("other", (("uint64_t", "timestamp"), ("float", "x")))
    w.info("sys_name", "uam-fc")
    w.info("ver_sw", "0123456789abcdef0123456789abcdef01234567")
    w.info("answer", 42)
    w.param("MPC_XY_P", 0.95)
    w.param("FEAT_KF", 1)
    a = w.subscribe("all_types")
    b = w.subscribe("other", multi_id=1)
    rows = [
        (1000 * k, -k, k, -300 * k, 300 * k, -70000 * k, 70000 * k, -(2**40) * k, 0.5 * k, 1e-3 * k, k % 2 == 0)
        + (0.25 * k, -1.5, 3.0 * k)
        + (k, -k)
        for k in range(5)
    ]
    for r in rows:
        w.write(a, r)
    w.write(b, (7, 2.5))
    w.log("warning", 2000, "contact guard tripped: force")
    w.log("info", 3000, "étape 2")
    w.param("MPC_XY_P", 1.25)  # a change after the start
    w.close()
    u = read(f.getvalue())
    assert u.start_timestamp == 123
    d = topic(u, "all_types")
    names = [n for _, n in ALL_TYPES]
    for i, r in enumerate(rows):
        flat = dict(zip(names[:11], r[:11]))
        flat.update({"v[0]": r[11], "v[1]": r[12], "v[2]": r[13], "k[0]": r[14], "k[1]": r[15]})
        for k, v in flat.items():
            want = np.float32(v) if k.startswith(("f", "v")) else v
            assert d[k][i] == want, (k, i)
    o = u.get_dataset("other", 1)
    assert o.multi_id == 1 and list(o.data["timestamp"]) == [7] and o.data["x"][0] == 2.5
    assert u.msg_info_dict["sys_name"] == "uam-fc"
    assert u.msg_info_dict["ver_sw"] == "0123456789abcdef0123456789abcdef01234567"
    assert u.msg_info_dict["answer"] == 42
    assert u.initial_parameters["MPC_XY_P"] == pytest.approx(0.95) and u.initial_parameters["FEAT_KF"] == 1
    assert isinstance(u.initial_parameters["FEAT_KF"], int)
    assert [(p[1], p[2]) for p in u.changed_parameters] == [("MPC_XY_P", 1.25)]
    msgs = [(m.log_level, m.timestamp, m.message) for m in u.logged_messages]
    assert msgs == [
        (LOG_LEVELS["warning"], 2000, "contact guard tripped: force"),
        (LOG_LEVELS["info"], 3000, "étape 2"),
    ]
    assert u.logged_messages[0].log_level_str() == "WARNING"
    assert not u.file_corruption


def test_writer_refuses_what_the_format_forbids():
    w = UlogWriter(io.BytesIO())
    with pytest.raises(ValueError, match="first field"):
        w.add_format("x", (("float", "a"), ("uint64_t", "timestamp")))
    with pytest.raises(ValueError, match="bad field"):
        w.add_format("y", (("uint64_t", "timestamp"), ("complex", "z")))
    w.add_format("ok", (("uint64_t", "timestamp"), ("float", "a")))
    i = w.subscribe("ok")
    with pytest.raises(RuntimeError, match="before the first subscription"):
        w.add_format("late", (("uint64_t", "timestamp"),))
    with pytest.raises(struct.error):
        w.write(i, (1,))  # a field missing: nothing written


def test_the_header_and_flag_bits_are_as_the_spec_says():
    f = io.BytesIO()
    UlogWriter(f, start_us=5_000_000).close()
    b = f.getvalue()
    assert b[:7] == b"ULog\x01\x12\x35" and b[7] == 1 and struct.unpack("<Q", b[8:16])[0] == 5_000_000
    size, kind = struct.unpack("<HB", b[16:19])
    assert (size, chr(kind)) == (40, "B") and b[19 : 19 + 40] == bytes(40)


# ----------------------------------------------------------------------------------
# The recorder, on a flight
# ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """Mission 1 in process with flight.ulg, every data message the recorder wrote kept
    beside it (the writer's ``write`` wrapped)."""
    from uam_sitl import flight_ulog
    from uam_sitl.runner import RunOptions, run_mission

    out = tmp_path_factory.mktemp("mission1")
    written: dict[int, list] = {}
    real_open = flight_ulog.open_flight_ulog

    def spying_open(*a, **kw):
        ul = real_open(*a, **kw)
        w = ul.recorder.writer
        write = w.write

        def spy(msg_id, values):
            written.setdefault(msg_id, []).append(tuple(values))
            write(msg_id, values)

        w.write = spy
        return ul

    import uam_sitl.runner as runner

    runner.open_flight_ulog = spying_open
    try:
        t0 = time.perf_counter()
        res = run_mission(
            MISSION1, RunOptions(out_dir=out, progress=False, write_figures=False, write_ulog=True, engine="mujoco")
        )
        wall = time.perf_counter() - t0
    finally:
        runner.open_flight_ulog = real_open
    return out, res, written, wall


def test_every_topic_and_field_reads_back_as_written(flight):
    out, _, written, _ = flight
    u = ULog(str(out / "flight.ulg"))
    assert not u.file_corruption
    ids = {t.name: i for i, t in enumerate(TOPICS)}
    for t in TOPICS:
        rows = written.get(ids[t.name], [])
        assert rows, f"{t.name}: nothing written"
        d = topic(u, t.name)
        cols = [n for n in d if not n.startswith("_padding")]
        assert len(d["timestamp"]) == len(rows), t.name
        got = np.column_stack([d[c].astype(float) for c in cols])
        want = np.asarray(rows, dtype=float)
        # float fields are float32 in the file: compare at that precision, NaN to NaN
        np.testing.assert_array_equal(got, np.where(np.isfinite(want), want.astype(np.float32), want), err_msg=t.name)


def test_parameters_info_and_logged_strings_are_in_the_flight(flight):
    from uam_fc.control.params import load_controller

    out, res, _, _ = flight
    u = ULog(str(out / "flight.ulg"))
    params = controller_param_values(load_controller(None))
    assert len(u.initial_parameters) == len(params) > 50
    for name, v in params:
        assert u.initial_parameters[name] == pytest.approx(v, rel=1e-6), name
        assert isinstance(u.initial_parameters[name], type(v)), name
    info = u.msg_info_dict
    assert (
        info["sys_name"] == "uam-fc"
        and info["mission"] == res.metrics["mission"]
        and info["seed"] == res.metrics["seed"]
    )
    assert info["ver_hw"] == "f450-arm3"
    assert len(info.get("ver_sw", "0" * 40)) == 40  # the commit, when the tree is a git checkout
    texts = [m.message for m in u.logged_messages]
    assert any("takeoff" in s for s in texts) and texts[-1].endswith("done")


def test_flight_review_topics_and_fields_are_present(flight):
    u = ULog(str(flight[0] / "flight.ulg"))
    for name, fields in FLIGHT_REVIEW.items():
        d = topic(u, name)
        for f in fields:
            assert f in d, f"{name}.{f}"
            assert np.isfinite(d[f].astype(float)).any(), f"{name}.{f} all NaN"
    status = topic(u, "vehicle_status")
    assert 2 in set(status["arming_state"]) and 17 in set(status["nav_state"])  # armed, takeoff seen


def test_local_position_matches_the_npz_log_at_sampled_times(flight):
    out, _, _, _ = flight
    u = ULog(str(out / "flight.ulg"))
    log = np.load(out / "log.npz")
    t_us = np.round(log["t"] * 1e6).astype(np.int64)
    for name, col in (("vehicle_local_position", "nav_p_ned"), ("vehicle_local_position_groundtruth", "p_ned")):
        d = topic(u, name)
        ts = d["timestamp"].astype(np.int64)
        pick = np.linspace(0, t_us.size - 1, 40).astype(int)  # the rows of both are the outer loop's ticks
        k = np.searchsorted(ts, t_us[pick])
        assert np.all(ts[k] == t_us[pick]), name  # the same instants
        for i, axis in enumerate("xyz"):
            np.testing.assert_allclose(d[axis][k], log[col][pick, i], atol=1e-5, err_msg=f"{name}.{axis}")
    # the flight climbed: z goes negative (NED)
    assert topic(u, "vehicle_local_position")["z"].min() < -0.5


@pytest.mark.parametrize("tool", ["ulog_info", "ulog_params"])
def test_pyulog_command_line_tools_read_the_flight(flight, tool):
    exe = BIN / tool
    if not exe.exists():
        pytest.skip(f"{tool} not installed beside {sys.executable}")
    r = subprocess.run([str(exe), str(flight[0] / "flight.ulg")], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    if tool == "ulog_info":
        assert "vehicle_local_position " in r.stdout and "sys_name: uam-fc" in r.stdout
    else:
        assert "ATT_LAM_R," in r.stdout


# ----------------------------------------------------------------------------------
# Cut files
# ----------------------------------------------------------------------------------
def _message_ends(b: bytes) -> list[tuple[int, int, int]]:
    """(end offset, type, msg_id or -1) of each message after the header."""
    out, i = [], 16
    while i + 3 <= len(b):
        size, kind = struct.unpack_from("<HB", b, i)
        end = i + 3 + size
        if end > len(b):
            break
        out.append((end, kind, struct.unpack_from("<H", b, i + 3)[0] if kind == ord("D") else -1))
        i = end
    return out


def test_a_file_cut_at_any_byte_opens_up_to_its_last_complete_message(flight):
    b = (flight[0] / "flight.ulg").read_bytes()
    ends = _message_ends(b)
    assert ends[-1][0] == len(b)
    full = ULog(io.BytesIO(b))
    names = {i: t.name for i, t in enumerate(TOPICS)}
    first_data = next(e for e, k, _ in ends if k == ord("D"))
    rng = np.random.default_rng(0)
    for cut in sorted(rng.integers(first_data, len(b), 6)) + [first_data + 1, len(b) - 1]:
        u = ULog(io.BytesIO(b[:cut]))
        want: dict[str, int] = {}
        for end, kind, mid in ends:
            if end > cut:
                break
            if kind == ord("D"):
                want[names[mid]] = want.get(names[mid], 0) + 1
        got = {d.name: len(d.data["timestamp"]) for d in u.data_list}
        assert got == want, cut
        for name, n in want.items():
            np.testing.assert_array_equal(topic(u, name)["timestamp"], topic(full, name)["timestamp"][:n])


_KILLED_WRITER = """
import sys, time
from uam_fc.ulog import UlogWriter
f = open(sys.argv[1], "wb", buffering=1 << 20)  # a large buffer: only the flushes reach the disk
w = UlogWriter(f, flush_period_us=1_000_000)
w.add_format("x", (("uint64_t", "timestamp"), ("double", "v")))
i = w.subscribe("x")
for k in range(3500):  # 3.5 s of 1 kHz samples
    t = 1000 * k
    w.write(i, (t, k * 0.5))
    w.tick(t)
print("ready", flush=True)
time.sleep(60)
"""


def test_a_killed_writer_leaves_a_file_readable_to_its_last_flush(tmp_path):
    path = tmp_path / "killed.ulg"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO / "src"), os.environ.get("PYTHONPATH", "")]))
    p = subprocess.Popen([sys.executable, "-c", _KILLED_WRITER, str(path)], stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert p.stdout.readline().strip() == "ready"
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=10)
    u = ULog(str(path))
    ts = topic(u, "x")["timestamp"]
    assert ts[-1] >= 3_000_000  # the flush at 3 s reached the file; at most 1 s is lost
    np.testing.assert_array_equal(ts, 1000 * np.arange(ts.size))
    np.testing.assert_array_equal(topic(u, "x")["v"], 0.5 * np.arange(ts.size))


# ----------------------------------------------------------------------------------
# The onboard loop (uam-fc --ulog)
# ----------------------------------------------------------------------------------
def test_the_onboard_loop_streams_its_ticks(vp, cp, tmp_path):
    from test_onboard import HOP, FakePlant, mission_file

    from uam_fc.hal.inproc import InprocBus
    from uam_fc.mission import load_mission
    from uam_fc.onboard import Onboard, OnboardOptions
    from uam_fc.onboard.ulog_stream import OnboardUlog
    from uam_sitl.world import load_world

    path = mission_file(tmp_path, HOP)
    world = load_world(path)
    bus = InprocBus()
    fc_v, pl_v = bus.vehicle_links("uam")
    fc_a, pl_a = bus.arm_links("uam")
    onboard = Onboard(vp, cp, load_mission(path).mission, fc_v, fc_a, OnboardOptions(lockstep=True))
    ul = OnboardUlog(onboard, tmp_path / "fc.ulg")
    plant = FakePlant(vp, pl_v, pl_a, world=world, seed=world.seed)
    plant.start()
    try:
        result = onboard.run()
    finally:
        ul.close()
    plant.join(timeout=10.0)
    assert result.completed
    u = ULog(str(tmp_path / "fc.ulg"))
    assert not u.file_corruption
    att = topic(u, "vehicle_attitude")
    dt = np.diff(att["timestamp"].astype(np.int64))
    assert np.all(dt == 4000)  # 250 Hz on the controller's clock
    lp = topic(u, "vehicle_local_position")
    assert lp["z"].min() < -0.8  # the hop climbed to about 1 m
    assert set(topic(u, "vehicle_status")["nav_state"]) >= {3}  # the mission mode
    assert any(m.message.startswith("mission_started") for m in u.logged_messages)
    for t in TOPICS:
        if t.group != "truth":
            assert t.name in {d.name for d in u.data_list}, t.name


def test_parameter_changes_and_events_are_logged_at_the_tick_they_happen(vp, cp, tmp_path):
    import dataclasses
    from types import SimpleNamespace

    from uam_fc.commander_types import Mode
    from uam_fc.controller_io import Setpoints
    from uam_fc.flight_controller import FlightController
    from uam_fc.onboard.result import OnboardEvent
    from uam_fc.onboard.ulog_stream import OnboardUlog

    fc = FlightController(vp, cp)
    ob = SimpleNamespace(
        cp=cp, vp=vp, plan=None, fc=fc, commander=SimpleNamespace(mode=Mode.POSCTL),
        failsafe=SimpleNamespace(active=False), events=[], ulog=None,
    )  # fmt: skip
    ul = OnboardUlog(ob, tmp_path / "p.ulg")
    assert ob.ulog is ul
    sp = Setpoints(armed=False)
    ul.tick(ob, 0.0, sp, fc.update(0.0, sp), None)
    lam = tuple(cp.attitude.lam)
    ob.cp = dataclasses.replace(cp, attitude=dataclasses.replace(cp.attitude, lam=(lam[0] + 0.25,) + lam[1:]))
    ob.events.append(OnboardEvent(0.01, "odometry_timeout", "no odometry for 0.2 s"))
    ul.tick(ob, 0.01, sp, fc.update(0.01, sp), None)
    ul.close()
    u = ULog(str(tmp_path / "p.ulg"))
    assert [(k, v) for _, k, v in u.changed_parameters] == [("ATT_LAM_R", pytest.approx(lam[0] + 0.25))]
    assert [(m.log_level_str(), m.timestamp, m.message) for m in u.logged_messages] == [
        ("WARNING", 10_000, "odometry_timeout: no odometry for 0.2 s")
    ]
    st = topic(u, "vehicle_status")
    assert list(st["nav_state"]) == [2] and list(st["arming_state"]) == [1]  # position mode, disarmed
    assert "mission" not in u.msg_info_dict
