"""MAVSDK (the 4.x Python package, unchanged) flies the idle SITL vehicle over the GCS link.

One real-time SITL (plant + controller processes) for the module; MAVSDK listens on a
loopback UDP port the vehicle sends to, as it listens on 14540 for PX4. The scenarios run in
file order: telemetry, parameters, take-off/hold/land, a 3-waypoint mission, offboard.
"""

from __future__ import annotations

import math
import time

import pytest

mavsdk = pytest.importorskip("mavsdk")

from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk  # noqa: E402
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan  # noqa: E402
from mavsdk.plugins.offboard import Offboard, PositionNedYaw, VelocityNedYaw  # noqa: E402
from mavsdk.plugins.param import Param, ParamError  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode, Telemetry  # noqa: E402

import helpers  # noqa: E402
from helpers import fc_summary, free_udp_port, idle_sitl, landing_overlay  # noqa: E402

pytestmark = pytest.mark.wallclock  # MAVSDK flies the real-time SITL vehicle over loopback UDP

M_PER_DEG = 6371000.0 * math.pi / 180.0


def wait_for(cond, timeout: float):
    """:func:`helpers.wait_for` at 10 Hz: each poll of MAVSDK's telemetry is a gRPC call."""
    return helpers.wait_for(cond, timeout, period=0.1)


class Vehicle:
    def __init__(self, system):
        self.system = system
        self.telemetry = Telemetry(system)
        self.action = Action(system)
        self.param = Param(system)
        self.mission = Mission(system)
        self.offboard = Offboard(system)
        self.texts: list[str] = []
        self._h = self.telemetry.subscribe_status_text(lambda st, *_: self.texts.append(st.text))

    def ned(self):
        return self.telemetry.position_velocity_ned().position

    def armed(self) -> bool:
        return self.telemetry.armed()

    def wait_text(self, words: str, timeout: float = 5.0) -> str | None:
        """The first STATUSTEXT received so far or within ``timeout`` s that contains
        ``words``, or None: MAVSDK hands them over on its own thread, some time after the
        vehicle sent them."""
        return wait_for(lambda: next((t for t in list(self.texts) if words in t), None), timeout)

    def land_and_disarm(self, timeout: float = 40.0) -> None:
        self.action.land()
        assert wait_for(lambda: not self.armed(), timeout), (
            f"did not land and disarm within {timeout:g} s: at {self.telemetry.position().relative_altitude_m:.2f} m, "
            f"mode {self.telemetry.flight_mode()}, texts {self.texts}"
        )


@pytest.fixture(scope="module")
def sitl(tmp_path_factory):
    out = tmp_path_factory.mktemp("mavsdk_sitl")
    port, raw_port = free_udp_port(), free_udp_port()
    urls = [f"udp://127.0.0.1:{port}?bind=127.0.0.1:0", f"udp://127.0.0.1:{raw_port}?bind=127.0.0.1:0"]
    with idle_sitl(out, urls, landing_overlay(out)) as proc:
        sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        try:
            assert sdk.add_any_connection(f"udpin://127.0.0.1:{port}") == ConnectionResult.SUCCESS
            system = sdk.first_autopilot(40.0)
            assert system is not None, "MAVSDK found no autopilot"
            v = Vehicle(system)
            v.raw_port = raw_port
            h = wait_for(
                lambda: (lambda h: h if h.is_armable and h.is_home_position_ok and h.is_global_position_ok else None)(
                    v.telemetry.health()
                ),
                30.0,
            )
            assert h is not None, f"vehicle not ready: {v.telemetry.health()}"
            yield v, proc, out
        finally:
            del sdk
    s = fc_summary(out)
    assert s["exit_code"] == 0, s["reason"]


def test_connects_and_streams_position_and_attitude(sitl):
    v, proc, _ = sitl
    assert v.system.autopilot_type().name == "PX4"
    assert v.telemetry.health_all_ok(), v.telemetry.health()
    pos = v.telemetry.position()
    assert pos.latitude_deg == pytest.approx(47.397742, abs=1e-6)
    assert pos.longitude_deg == pytest.approx(8.545594, abs=1e-6)
    assert pos.relative_altitude_m == pytest.approx(0.0, abs=0.05)
    att = v.telemetry.attitude_euler()
    assert abs(att.roll_deg) < 2.0 and abs(att.pitch_deg) < 2.0, att
    # the streams are live: timestamps advance
    t0 = att.timestamp_us
    assert wait_for(lambda: v.telemetry.attitude_euler().timestamp_us > t0 + 200_000, 3.0), (
        f"attitude stamps stuck: {t0} then {v.telemetry.attitude_euler().timestamp_us}"
    )
    assert v.telemetry.flight_mode() == FlightMode.HOLD
    assert not v.armed() and not v.telemetry.in_air(), (v.armed(), v.telemetry.in_air())


def test_reads_and_sets_parameters(sitl):
    v, _, _ = sitl
    assert v.param.get_param_float("MIS_TAKEOFF_ALT") == pytest.approx(2.5)
    v.action.set_takeoff_altitude(2.0)  # MAVSDK sets MIS_TAKEOFF_ALT
    assert v.action.get_takeoff_altitude() == pytest.approx(2.0)
    v.param.set_param_float("MPC_LAND_SPEED", 1.2)  # the landing overlay's 1.0 (0.5 by default) changed
    assert v.param.get_param_float("MPC_LAND_SPEED") == pytest.approx(1.2)
    # Out of range: refused, the old value echoed (MAVSDK then reports an error).
    with pytest.raises(ParamError):
        v.param.set_param_float("MPC_LAND_SPEED", 50.0)
    assert v.param.get_param_float("MPC_LAND_SPEED") == pytest.approx(1.2)
    assert v.wait_text("refused"), f"no STATUSTEXT saying why the parameter was refused; texts {v.texts}"
    allp = v.param.get_all_params()
    names = {p.name for p in allp.float_params} | {p.name for p in allp.int_params}
    assert {"ATT_LAM_R", "COM_OF_LOSS_T", "RATE_INNER_HZ", "FEAT_TORQUE_EST"} <= names
    assert v.param.get_param_int("FEAT_TORQUE_EST") == 1


def test_arms_takes_off_to_2m_holds_lands_and_disarms(sitl):
    v, _, _ = sitl
    v.action.arm()
    assert wait_for(v.armed, 3.0), f"not armed within 3 s; texts {v.texts}"
    v.action.takeoff()
    alt = wait_for(lambda: (lambda a: a if a > 1.95 else None)(v.telemetry.position().relative_altitude_m), 15.0)
    assert alt is not None, f"take-off stalled at {v.telemetry.position().relative_altitude_m:.2f} m"
    assert wait_for(lambda: v.telemetry.flight_mode() == FlightMode.HOLD, 5.0), (
        f"mode {v.telemetry.flight_mode()} 5 s after the take-off altitude, not HOLD"
    )
    assert v.telemetry.in_air(), v.telemetry.landed_state()
    # hold: 2 s at 2 m within a few centimetres
    samples = []
    t_end = time.monotonic() + 2.0
    while time.monotonic() < t_end:
        samples.append(v.telemetry.position().relative_altitude_m)
        time.sleep(0.1)
    assert min(samples) > 1.95 and max(samples) < 2.05, (min(samples), max(samples))
    v.land_and_disarm()
    # EXTENDED_SYS_STATE (1 Hz) may say "on the ground" a moment after the HEARTBEAT said "disarmed"
    assert wait_for(lambda: not v.telemetry.in_air(), 3.0), (
        f"still in the air after disarming: {v.telemetry.landed_state()}"
    )
    assert v.telemetry.position().relative_altitude_m == pytest.approx(0.0, abs=0.05)
    assert v.wait_text("Landing detected"), f"no STATUSTEXT 'Landing detected'; texts {v.texts}"


def _offset(lat0, lon0, north_m, east_m):
    return lat0 + north_m / M_PER_DEG, lon0 + east_m / (M_PER_DEG * math.cos(math.radians(lat0)))


def test_uploads_and_flies_a_3_waypoint_mission(sitl):
    v, _, _ = sitl
    home = v.telemetry.home()
    pts = [(1.0, 0.0, 2.0), (1.0, 1.0, 2.5), (0.0, 0.0, 2.0)]  # (north, east, altitude) m, 1 m or more apart
    items = []
    for n, e, alt in pts:
        lat, lon = _offset(home.latitude_deg, home.longitude_deg, n, e)
        items.append(
            MissionItem(
                latitude_deg=lat,
                longitude_deg=lon,
                relative_altitude_m=alt,
                speed_m_s=1.0,
                is_fly_through=False,
                acceptance_radius_m=0.2,
                yaw_deg=float("nan"),
            )
        )
    v.mission.upload_mission(MissionPlan(items))
    down = v.mission.download_mission()
    assert len(down.mission_items) == 3, down.mission_items
    for it, (n, e, alt) in zip(down.mission_items, pts):
        lat, lon = _offset(home.latitude_deg, home.longitude_deg, n, e)
        assert it.latitude_deg == pytest.approx(lat, abs=2e-7) and it.relative_altitude_m == pytest.approx(
            alt, abs=1e-3
        ), (it, (lat, lon, alt))
    v.action.arm()
    assert wait_for(v.armed, 3.0), f"not armed within 3 s; texts {v.texts}"
    v.mission.start_mission()
    seen = set()

    def progress():
        p = v.ned()
        for i, (n, e, alt) in enumerate(pts):
            if math.dist((p.north_m, p.east_m, -p.down_m), (n, e, alt)) < 0.25:
                seen.add(i)
        return v.mission.is_mission_finished()

    assert wait_for(progress, 60.0), f"mission not finished: {v.mission.mission_progress()}"
    assert seen == {0, 1, 2}, f"waypoints passed within 0.25 m: {sorted(seen)}"
    prog = v.mission.mission_progress()
    assert prog.current == prog.total == 3, prog
    p = v.ned()
    assert math.dist((p.north_m, p.east_m, -p.down_m), pts[-1]) < 0.25, (p, pts[-1])
    v.land_and_disarm()


def test_flies_offboard_setpoints_and_falls_back_to_hold(sitl):
    v, _, _ = sitl
    v.action.arm()
    assert wait_for(v.armed, 3.0), f"not armed within 3 s; texts {v.texts}"
    v.action.takeoff()
    assert wait_for(lambda: v.telemetry.position().relative_altitude_m > 1.9, 15.0), (
        f"take-off stalled at {v.telemetry.position().relative_altitude_m:.2f} m"
    )
    assert wait_for(lambda: v.telemetry.flight_mode() == FlightMode.HOLD, 5.0), (
        f"mode {v.telemetry.flight_mode()} 5 s after the take-off altitude, not HOLD"
    )
    target = PositionNedYaw(1.0, -0.5, -2.0, 30.0)
    v.offboard.set_position_ned(target)
    v.offboard.start()
    assert wait_for(lambda: v.telemetry.flight_mode() == FlightMode.OFFBOARD, 3.0), (
        f"mode {v.telemetry.flight_mode()} 3 s after offboard start, not OFFBOARD; texts {v.texts}"
    )

    def at_target():
        v.offboard.set_position_ned(target)  # keep streaming, as an offboard client must
        p = v.ned()
        return math.dist((p.north_m, p.east_m, p.down_m), (1.0, -0.5, -2.0)) < 0.05

    assert wait_for(at_target, 15.0), f"offboard target not reached: {v.ned()}"
    assert v.telemetry.attitude_euler().yaw_deg == pytest.approx(30.0, abs=2.0)
    # velocity setpoints move the vehicle
    p0 = v.ned()
    t_end = time.monotonic() + 2.0
    while time.monotonic() < t_end:
        v.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.5, 0.0, 30.0))
        time.sleep(0.05)
    p1 = v.ned()
    assert p1.east_m - p0.east_m == pytest.approx(1.0, abs=0.3), (p0, p1)
    v.offboard.stop()  # MAVSDK re-sends the last setpoint until stop(), which switches to hold
    assert wait_for(lambda: v.telemetry.flight_mode() == FlightMode.HOLD, 3.0), (
        f"mode {v.telemetry.flight_mode()} 3 s after offboard stop, not HOLD"
    )
    # Raw MAVLink client whose setpoints stop: after COM_OF_LOSS_T (1 s) the vehicle holds and says so.
    from pymavlink import mavutil

    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{v.raw_port}", source_system=254, source_component=191)
    try:
        assert m.wait_heartbeat(timeout=5), f"no HEARTBEAT on udpin:127.0.0.1:{v.raw_port} within 5 s"
        mask = sum(
            getattr(mavutil.mavlink, f"POSITION_TARGET_TYPEMASK_{a}_IGNORE")  # position only
            for a in ("VX", "VY", "VZ", "AX", "AY", "AZ", "YAW", "YAW_RATE")
        )

        def sp():
            m.mav.set_position_target_local_ned_send(
                0, 1, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED, mask, 0.0, 0.0, -2.0, 0, 0, 0, 0, 0, 0, 0, 0
            )

        for _ in range(5):
            sp()
            time.sleep(0.05)
        m.mav.command_long_send(
            1,
            1,
            mavutil.mavlink.MAV_CMD_DO_SET_MODE,
            0,
            mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            6,
            0,
            0,
            0,
            0,
            0,
        )
        ack = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=3)
        assert ack is not None and ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED, f"DO_SET_MODE offboard: {ack}"
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            sp()
            time.sleep(0.05)
        t_stop = time.monotonic()
        text = None
        while time.monotonic() - t_stop < 5.0 and text is None:
            msg = m.recv_match(type="STATUSTEXT", blocking=True, timeout=0.5)
            if msg is not None and "Offboard setpoints lost" in msg.text:
                text = time.monotonic() - t_stop
        assert text is not None, "no STATUSTEXT about the lost setpoints"
        assert 0.9 <= text <= 1.6, f"fallback after {text:.2f} s (COM_OF_LOSS_T 1 s)"
        assert wait_for(lambda: v.telemetry.flight_mode() == FlightMode.HOLD, 3.0), (
            f"mode {v.telemetry.flight_mode()} 3 s after the setpoints stopped, not HOLD"
        )
        p = v.ned()
        assert math.dist((p.north_m, p.east_m, p.down_m), (0.0, 0.0, -2.0)) < 0.1, p
    finally:
        m.close()
    v.land_and_disarm()
