"""What several test modules share: the repository's paths, loopback ports, the short hop
mission, bounded waits, and the raw-pymavlink side of the ground-station tests with the idle
SITL vehicle they talk to (``uam_sitl.idle``: a child process group, bounded, cleaned up).

Ports come from binding port 0 on 127.0.0.1, never a fixed number, so that tests running
at the same time in parallel workers cannot collide.
"""

from __future__ import annotations

import time
from pathlib import Path

import yaml

from uam_sitl.idle import fc_summary, flood, free_udp_port, idle_sitl, wait_for_vehicle
from uam_sitl.launch import free_port

__all__ = [
    "REPO",
    "VEHICLE_YAML",
    "HOP",
    "hop",
    "write_hover_mission",
    "free_port",
    "free_udp_port",
    "us",
    "wait_for",
    "until",
    "snapshot",
    "landing_overlay",
    "recv",
    "command",
    "accepted",
    "disarmed",
    "fc_summary",
    "flood",
    "idle_sitl",
    "wait_for_vehicle",
]

REPO = Path(__file__).resolve().parents[1]
VEHICLE_YAML = REPO / "config" / "vehicle.yaml"


def hop(hold_s: float = 2.0, seed: int = 3) -> str:
    """Mission YAML: take off from the ground to 1 m in 3 s, then hold for ``hold_s`` s."""
    return f"""
mission:
  name: hop
  start: ground
  steps:
    - {{type: takeoff, altitude: 1.0, duration: 3.0}}
    - {{type: hold, duration: {hold_s}}}
world:
  seed: {seed}
"""


#: The hop with a 2 s hold: a 5 s mission that ends hovering at 1 m.
HOP = hop()


def write_hover_mission(path: Path, duration: float, **world) -> Path:
    """A mission that starts in the air at 1 m and holds for ``duration`` s (a flight of a
    fraction of a second, for what a run writes rather than how it flies), with ``world``'s
    keys beside seed 3 and the start; written to ``path``."""
    doc = {
        "mission": {
            "name": path.stem,
            "vehicle": str(VEHICLE_YAML),
            "start": "air",
            "steps": [{"type": "hold", "duration": duration}],
        },
        "world": {"seed": 3, "initial": {"p_ned": [0.0, 0.0, -1.0]}, **world},
    }
    path.write_text(yaml.safe_dump(doc))
    return path


def us(t_s: float) -> int:
    """Seconds to whole microseconds, as the links stamp messages."""
    return int(round(t_s * 1e6))


def wait_for(cond, timeout: float, period: float = 0.005):
    """Poll ``cond`` until it returns a truthy value; that value, or None once ``timeout`` s
    have passed (``cond`` is tried at least once)."""
    t_end = time.monotonic() + timeout
    while True:
        v = cond()
        if v:
            return v
        if time.monotonic() >= t_end:
            return None
        time.sleep(period)


def until(cond, step=None, timeout: float = 5.0, what: str = "condition") -> None:
    """Call ``step`` (default: sleep 2 ms) until ``cond()`` holds; AssertionError naming
    ``what`` after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        if step is None:
            time.sleep(0.002)
        else:
            step()


def snapshot(**kw):
    """A :class:`uam_fc.gcs.telemetry.Snapshot` of a vehicle at rest on the ground at the
    origin, level, disarmed, in LOITER; ``kw`` replaces any field."""
    from uam_fc.commander import LandedState, Mode
    from uam_fc.gcs.telemetry import Snapshot

    base = dict(
        t_s=12.5,
        armed=False,
        mode=Mode.LOITER,
        landed_state=LandedState.ON_GROUND,
        p_ned=(0.0, 0.0, 0.0),
        v_ned=(0.0, 0.0, 0.0),
        q_wxyz=(1.0, 0.0, 0.0, 0.0),
        omega_frd=(0.0, 0.0, 0.0),
        home_ned=(0.0, 0.0, 0.0),
    )
    base.update(kw)
    return Snapshot(**base)


# ----------------------------------------------------------------------------------
# A ground station on a pymavlink connection (mavutil), against the idle SITL vehicle
# ----------------------------------------------------------------------------------
def landing_overlay(out_dir: Path, **commander) -> list[str]:
    """``uam-sitl`` arguments for a controller overlay (written into ``out_dir``) that lands
    at 1 m/s and disarms 0.5 s after touching down, where the defaults take 0.5 m/s and 2 s,
    with ``commander``'s other keys: the real-time ground-station flights check that the
    vehicle lands and disarms, and at the defaults each landing costs them seconds of waiting."""
    path = Path(out_dir) / "landing_overlay.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({"commander": {"land_speed": 1.0, "disarm_land": 0.5, **commander}}))
    return ["--controller-overlay", str(path)]


def recv(m, kind, timeout, cond=lambda msg: True):
    """The next ``kind`` message on pymavlink connection ``m`` satisfying ``cond``, or None."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        msg = m.recv_match(type=kind, blocking=True, timeout=0.5)
        if msg is not None and cond(msg):
            return msg
    return None


def command(m, cmd, *params):
    """Send COMMAND_LONG ``cmd`` to 1/1 and return its COMMAND_ACK (or None within 5 s)."""
    p = list(params) + [0.0] * (7 - len(params))
    m.mav.command_long_send(1, 1, cmd, 0, *p)
    return recv(m, "COMMAND_ACK", 5.0, lambda a: a.command == cmd)


def accepted(m, cmd, *params) -> None:
    """:func:`command`, asserting that its ACK came and says MAV_RESULT_ACCEPTED."""
    from pymavlink.dialects.v20.common import MAV_RESULT_ACCEPTED

    ack = command(m, cmd, *params)
    assert ack is not None and ack.result == MAV_RESULT_ACCEPTED, f"command {cmd}{params}: {ack}"


def disarmed(m, timeout: float):
    """The vehicle's (system 1) next HEARTBEAT without the armed flag within ``timeout`` s, or None."""
    from pymavlink.dialects.v20.common import MAV_MODE_FLAG_SAFETY_ARMED

    def down(h) -> bool:
        return h.get_srcSystem() == 1 and not h.base_mode & MAV_MODE_FLAG_SAFETY_ARMED

    return recv(m, "HEARTBEAT", timeout, down)
