"""The command line of ``uam-plant``: its options (:func:`build_parser`) and what they
resolve to (:func:`resolve_config`: the vehicle, the world, the links, the rates), read
before any link opens so that a bad file or option is one line and exit 2.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlencode, urlsplit, urlunsplit

from uam_fc.config import VehicleParams, default_vehicle_path, load_vehicle
from uam_fc.hal.base import DEFAULT_LOCKSTEP_SPIN_S

from .engines import ENGINES
from .extras import resolve_engine
from .world import World, load_world

__all__ = [
    "DEFAULT_VEHICLE_LINK",
    "DEFAULT_ARM_LINK",
    "DEFAULT_ARM_CMD_RATE_HZ",
    "PlantConfig",
    "build_parser",
    "resolve_config",
]

DEFAULT_VEHICLE_LINK = "mavlink+tcp://127.0.0.1:4560"
DEFAULT_ARM_LINK = "zenoh://127.0.0.1:7447"
DEFAULT_ARM_CMD_RATE_HZ = 100.0


@dataclass(frozen=True)
class PlantConfig:
    """What the command line resolves to (see :func:`resolve_config`)."""

    vp: VehicleParams
    world: World
    seed: int
    engine: str
    vehicle_name: str
    vehicle_link_uri: str
    arm_link_uri: str
    lockstep: bool
    arm_cmd_rate_hz: float
    lockstep_timeout_s: float
    lockstep_spin_s: float
    connect_timeout_s: float
    max_time_s: float | None
    log_path: Path | None
    summary_path: Path | None
    mission_source: str | None
    log_hz: float = 100.0
    rt_priority: int = 0
    cpu: int | None = None


def build_parser() -> argparse.ArgumentParser:
    """The options of ``uam-plant`` (:func:`resolve_config` reads what they name)."""
    ap = argparse.ArgumentParser(
        prog="uam-plant",
        description="Simulated aerial manipulator (SITL plant): listens for uam-fc on the "
        "vehicle (MAVLink/TCP) and arm (Zenoh) links and is the time master in lockstep.",
    )
    ap.add_argument(
        "--mission",
        type=Path,
        default=None,
        help="mission YAML: its world: section (and its vehicle unless --vehicle); "
        "omitted: ground only, default sensors (idle vehicle)",
    )
    ap.add_argument(
        "--vehicle", type=Path, default=None, help="vehicle YAML (default: the mission's, else config/vehicle.yaml)"
    )
    ap.add_argument(
        "--plant",
        type=Path,
        default=None,
        metavar="FILE",
        help="plant overlay YAML: its world: keys replace the mission's (config/plants/*.yaml)",
    )
    ap.add_argument(
        "--controller",
        type=Path,
        default=None,
        help="controller YAML, read for rates.arm_hz (default: config/controller.yaml)",
    )
    ap.add_argument(
        "--engine", default=None, choices=ENGINES, help="physics engine (default: mujoco when installed, else rk4)"
    )
    ap.add_argument(
        "--seed", type=int, default=None, help="sensor noise seed (default: the mission's world.seed, else 0)"
    )
    ap.add_argument(
        "--vehicle-link",
        default=DEFAULT_VEHICLE_LINK,
        metavar="URI",
        help=f"plant side of the vehicle link, listens (default {DEFAULT_VEHICLE_LINK})",
    )
    ap.add_argument(
        "--arm-link",
        default=DEFAULT_ARM_LINK,
        metavar="URI",
        help=f"plant side of the arm link, listens (default {DEFAULT_ARM_LINK})",
    )
    ap.add_argument(
        "--vehicle-name",
        default=None,
        metavar="NAME",
        help="<vehicle> in the Zenoh keys uam/<vehicle>/arm/... (default: the vehicle file's name)",
    )
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument(
        "--lockstep",
        dest="lockstep",
        action="store_true",
        default=True,
        help="the plant is the time master and waits for the controller (default)",
    )
    mode.add_argument(
        "--realtime",
        dest="lockstep",
        action="store_false",
        help="pace to the monotonic clock at 1 kHz, never wait for commands",
    )
    ap.add_argument(
        "--rt-priority",
        type=int,
        default=0,
        metavar="N",
        help="--realtime: the physics loop's thread SCHED_FIFO at priority N, memory locked (0: normal policy, "
        "the default; uam-sitl --realtime asks for one below uam-fc's)",
    )
    ap.add_argument("--cpu", type=int, default=None, metavar="N", help="--realtime: pin the physics loop to CPU N")
    ap.add_argument(
        "--arm-cmd-rate",
        type=float,
        default=None,
        metavar="HZ",
        help="controller arm loop rate (default: the controller file's rates.arm_hz, else 100)",
    )
    ap.add_argument(
        "--lockstep-timeout",
        type=float,
        default=2.0,
        metavar="S",
        help="bound of each lockstep wait, wall time (default 2)",
    )
    ap.add_argument(
        "--lockstep-spin-us",
        type=float,
        default=DEFAULT_LOCKSTEP_SPIN_S * 1e6,
        metavar="US",
        help="lockstep: poll the links this long before sleeping on them, us (default %(default)g; 0: sleep at once)",
    )
    ap.add_argument(
        "--connect-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="wait this long for the controller on each link (default 10)",
    )
    ap.add_argument("--max-time", type=float, default=None, metavar="S", help="stop at this simulated time")
    ap.add_argument("--log", type=Path, default=None, metavar="PATH", help="truth log (npz, --log-hz rows per second)")
    ap.add_argument(
        "--log-hz",
        type=float,
        default=100.0,
        metavar="HZ",
        help="truth log rows per second of simulated time, dividing the 1 kHz step (default "
        "%(default)g; 1000: every physics step). Each row carries the extremes of the steps since "
        "the row before, whatever the rate",
    )
    ap.add_argument("--summary", type=Path, default=None, metavar="PATH", help="summary JSON")
    ap.add_argument(
        "--tlog", type=Path, default=None, metavar="PATH", help="MAVLink .tlog of the vehicle link (tlog= of the URI)"
    )
    ap.add_argument("--quiet", action="store_true", help="no status lines on stderr")
    return ap


def _with_tlog(uri: str, tlog: Path | None) -> str:
    if tlog is None:
        return uri
    parts = urlsplit(uri)
    if parts.scheme.lower() != "mavlink+tcp":
        raise ValueError(f"--tlog needs a mavlink+tcp vehicle link, got {uri!r}")
    query = "&".join(q for q in (parts.query, urlencode({"tlog": str(tlog)})) if q)
    return urlunsplit(parts._replace(query=query))


def resolve_config(args: argparse.Namespace) -> PlantConfig:
    """Load the files named by ``args`` (from :func:`build_parser`); raises
    :class:`~uam_fc.config.ConfigError` or ``ValueError`` with a readable message."""
    world, mission_vehicle, source = World(), None, None
    plant_path = getattr(args, "plant", None)
    if args.mission is not None:
        from uam_fc.mission import load_mission

        mf = load_mission(args.mission)
        world = load_world(args.mission, plant_path)
        mission_vehicle, source = mf.mission.vehicle_path, mf.source
    elif plant_path is not None:
        world = load_world(None, plant_path)
    if not 0.0 <= args.lockstep_spin_us <= 1e6:
        raise ValueError(f"--lockstep-spin-us {args.lockstep_spin_us:g}: 0..1000000")
    seed = world.seed if args.seed is None else int(args.seed)
    vp = load_vehicle(args.vehicle or mission_vehicle or default_vehicle_path())
    if args.arm_cmd_rate is not None:
        arm_hz = float(args.arm_cmd_rate)
    else:
        from uam_fc.control.params import default_controller_path, load_controller

        path = args.controller
        try:
            has_default = default_controller_path().is_file()
        except FileNotFoundError:
            has_default = False
        if path is None and not has_default:
            arm_hz = DEFAULT_ARM_CMD_RATE_HZ
        else:
            arm_hz = float(load_controller(path).rates.arm_hz)
    return PlantConfig(
        vp=vp,
        world=world,
        seed=seed,
        engine=_engine(args.engine),
        vehicle_name=args.vehicle_name or vp.name,
        vehicle_link_uri=_with_tlog(args.vehicle_link, args.tlog),
        arm_link_uri=args.arm_link,
        lockstep=bool(args.lockstep),
        arm_cmd_rate_hz=arm_hz,
        lockstep_timeout_s=float(args.lockstep_timeout),
        lockstep_spin_s=float(args.lockstep_spin_us) * 1e-6,
        connect_timeout_s=float(args.connect_timeout),
        max_time_s=args.max_time,
        log_path=args.log,
        summary_path=args.summary,
        mission_source=source,
        log_hz=float(args.log_hz),
        rt_priority=_priority(args.rt_priority),
        cpu=args.cpu,
    )


def _priority(p: int) -> int:
    if not 0 <= p <= 99:
        raise ValueError(f"--rt-priority {p}: 0 (normal policy) or 1..99")
    return int(p)


def _engine(asked: str | None) -> str:
    """The engine to fly (:func:`uam_sitl.extras.resolve_engine`); its note on stderr."""
    engine, note = resolve_engine(asked, "uam-plant")
    if note:
        print(note, file=sys.stderr, flush=True)
    return engine
