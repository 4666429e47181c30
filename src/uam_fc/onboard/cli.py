"""``uam-fc``: the command line of the onboard process (:func:`main`, :func:`build_parser`).

It loads the configuration and the mission, opens the vehicle and arm links from their URIs
and the ground-station link (in its own process unless ``--gcs-thread``), runs
:class:`~uam_fc.onboard.loop.Onboard` and prints a one-line JSON summary. Failures are one
clear line on stderr and an exit code (:mod:`uam_fc.onboard.result`).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import sys
import threading
import traceback
from pathlib import Path
from urllib.parse import quote

from ..cli_args import add_config_args
from ..config import ConfigError, default_vehicle_path, load_vehicle
from ..control.ablation import apply_ablation, resolve_ablation
from ..control.params import ControllerParams, load_controller
from ..defaults import file_or_shipped
from ..hal.base import DEFAULT_LOCKSTEP_SPIN_S, LinkError
from ..realtime import DEFAULT_PRIORITY, GcPacer, LoopPolicy, apply_policy
from .loop import Onboard, OnboardOptions
from .result import EXIT_CONFIG, EXIT_INTERNAL, EXIT_LINK, EXIT_OK, json_ready
from .ulog_stream import OnboardUlog

__all__ = ["build_parser", "build_gcs", "main"]


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="uam-fc",
        description="Onboard flight controller: MAVLink vehicle link, Zenoh arm link, onboard mission.",
        epilog="Exit codes: 0 done (mission completed, or idle run stopped), 1 mission not completed, "
        "128+N interrupted by signal N, 2 configuration error, 3 plant lost, 4 link error, 5 internal error.",
    )
    add_config_args(ap)
    ap.add_argument(
        "--mission",
        type=Path,
        default=None,
        help="mission YAML, or a shipped one by name (mission1); without one: idle disarmed until SIGINT/SIGTERM",
    )
    ap.add_argument(
        "--vehicle-link", default="mavlink+tcp://127.0.0.1:4560", help="vehicle link URI (default %(default)s)"
    )
    ap.add_argument("--arm-link", default="zenoh://127.0.0.1:7447", help="arm link URI (default %(default)s)")
    ap.add_argument(
        "--vehicle-name", default=None, help="<vehicle> of the Zenoh keys (default: the vehicle file's name)"
    )
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", dest="realtime", action="store_false", help="follow the plant's clock (default)")
    mode.add_argument("--realtime", dest="realtime", action="store_true", help="run on the monotonic clock")
    ap.set_defaults(realtime=False)
    ap.add_argument("--arm-state-rate", type=float, default=None, help="arm state rate of the plant, Hz (default 500)")
    ap.add_argument(
        "--arm-state-delay",
        type=float,
        default=0.0,
        metavar="S",
        help="lockstep: the plant sends arm states this long after their stamp, s (default 0)",
    )
    ap.add_argument(
        "--ablation",
        default=None,
        metavar="NAME",
        help="feature preset of the ablation ladder (uam_fc.control.ablation): "
        "pd, pid, kf, ii, thesis, thesis+ff, full (default: the controller file's switches)",
    )
    ap.add_argument("--no-estimator", action="store_true", help="alias of --ablation pd")
    ap.add_argument("--log", type=Path, default=None, help="write the time-series log here (.npz)")
    ap.add_argument("--summary", type=Path, default=None, help="write the JSON summary here")
    ap.add_argument(
        "--ulog", type=Path, default=None, help="stream the flight into this ULog file (.ulg, docs/logs.md)"
    )
    ap.add_argument(
        "--tlog", type=Path, default=None, help="record the vehicle link as a MAVLink .tlog (added to the URI as tlog=)"
    )
    ap.add_argument(
        "--odometry-timeout",
        type=float,
        default=None,
        help="s (default: failsafe.odometry_timeout, 0.5 = nav.dead_reckoning_s)",
    )
    ap.add_argument("--arm-timeout", type=float, default=None, help="s (default: failsafe.arm_timeout, 0.2)")
    ap.add_argument("--plant-timeout", type=float, default=None, help="s, wall (default: failsafe.plant_timeout, 1.0)")
    ap.add_argument("--lockstep-timeout", type=float, default=2.0, help="s, wall (default %(default)s)")
    ap.add_argument(
        "--lockstep-spin-us",
        type=float,
        default=DEFAULT_LOCKSTEP_SPIN_S * 1e6,
        metavar="US",
        help="lockstep: poll the links this long before sleeping on them, us (default %(default)g; "
        "0: sleep at once; see docs/links.md)",
    )
    ap.add_argument("--connect-timeout", type=float, default=30.0, help="s, wall (default %(default)s)")
    ap.add_argument("--max-time", type=float, default=None, help="mission time limit, s (default 1.5 x nominal + 30)")
    ap.add_argument("--log-hz", type=float, default=100.0, help="log rows per second (default %(default)s)")
    r = ap.add_argument_group("real-time policy (docs/deploy.md)")
    r.add_argument(
        "--rt-priority",
        type=int,
        default=None,
        metavar="N",
        help=f"the control loop's thread SCHED_FIFO at priority N (1-99), its memory locked and its garbage "
        f"collections paced between ticks; 0: the normal policy (default: {DEFAULT_PRIORITY} with --realtime, "
        "0 in lockstep); the link and ground-station threads keep the normal policy",
    )
    r.add_argument("--cpu", type=int, default=None, metavar="N", help="pin the control loop's thread to CPU N")
    c = ap.add_argument_group("default files (docs/deploy.md)")
    c.add_argument(
        "--print-config",
        nargs="?",
        const="",
        default=None,
        metavar="NAME",
        help="write the shipped file NAME (vehicle, controller, gcs, mission1, controller/vio, plants/nominal...) "
        "to stdout and exit; without NAME: list the names",
    )
    c.add_argument(
        "--write-config",
        type=Path,
        default=None,
        metavar="DIR",
        help="copy every shipped file into DIR, keeping the layout (a mission's vehicle: ../vehicle.yaml holds)",
    )
    g = ap.add_argument_group("ground station (docs/gcs.md)")
    g.add_argument("--gcs-config", type=Path, default=None, help="GCS link YAML (default: config/gcs.yaml)")
    g.add_argument(
        "--gcs",
        action="append",
        default=None,
        metavar="URL",
        help="GCS endpoint, repeatable, replaces the file's list: udp://HOST:PORT[?bind=HOST:PORT] or udpin://HOST:PORT",
    )
    g.add_argument("--no-gcs", action="store_true", help="no ground-station link")
    g.add_argument("--sysid", type=int, default=None, help="MAVLink system id (default: the GCS file's, 1)")
    g.add_argument("--signing-key", type=Path, default=None, help="MAVLink 2 signing key file: signing on")
    g.add_argument(
        "--params-overlay",
        type=Path,
        default=None,
        help="parameter overlay YAML: loaded at start if it exists, written on PREFLIGHT_STORAGE",
    )
    g.add_argument(
        "--gcs-thread",
        action="store_true",
        help="run the GCS link in a thread of this process instead of its own process (debugging)",
    )
    g.add_argument(
        "--no-autostart",
        action="store_true",
        help="with --mission: load it but wait on the ground for a ground station to arm and start it",
    )
    return ap


def build_gcs(args, cp: ControllerParams):
    """(the ground-station link or None, ControllerParams with the overlay applied, mission
    converter, the exposure warning or None: :func:`uam_fc.gcs.config.exposure_warning`). The
    link runs in its own process (``uam_fc.gcs.process``) unless ``--gcs-thread``."""
    if args.no_gcs:
        return None, cp, None, None
    from ..gcs.config import exposure_warning, load_gcs_config, load_signing_key, parse_endpoint
    from ..gcs.mission_items import items_to_plan
    from ..gcs.params import load_overlay
    from ..gcs.process import GcsProcess, make_link

    cfg = load_gcs_config(args.gcs_config)
    changes = {}
    if args.gcs:
        changes["endpoints"] = tuple(parse_endpoint(u) for u in args.gcs)
    if args.sysid is not None:
        if not 1 <= args.sysid <= 255:
            raise ValueError(f"--sysid {args.sysid}: 1..255")
        changes["system_id"] = args.sysid
    if args.signing_key is not None:
        changes["signing_key"] = args.signing_key
    if args.params_overlay is not None:
        changes["params_overlay"] = args.params_overlay
    cfg = dataclasses.replace(cfg, **changes)
    if cfg.params_overlay is not None and cfg.params_overlay.exists():
        cp = load_overlay(cp, cfg.params_overlay)
    if cfg.signing_key is not None:
        load_signing_key(cfg.signing_key)  # a missing or bad key is a configuration error here
    warning = exposure_warning(cfg)
    home = cfg.home

    def convert(items, on_ground: bool, p_ned, commander):
        return items_to_plan(items, home, commander=commander, start_on_ground=on_ground, start_p_ned=p_ned)

    if args.gcs_thread:
        return make_link(cfg, cp), cp, convert, warning
    return GcsProcess(cfg, cp), cp, convert, warning


def _vehicle_uri(uri: str, *, tlog: Path | None, realtime: bool) -> str:
    """``uri`` with ``tlog=`` (and ``lockstep=0`` in real time) added for MAVLink links."""
    from ..hal.uri import parse_link_uri

    u = parse_link_uri(uri)
    if u.scheme != "mavlink+tcp":
        if tlog is not None:
            raise ValueError(f"--tlog needs a mavlink+tcp vehicle link, got {uri!r}")
        return uri
    extra = []
    if tlog is not None:
        if "tlog" in u.params:
            raise ValueError(f"{uri!r}: give the tlog either in the URI or with --tlog, not both")
        extra.append("tlog=" + quote(str(tlog), safe="/"))
    if realtime and "lockstep" not in u.params:
        extra.append("lockstep=0")
    if not extra:
        return uri
    return uri + ("&" if "?" in uri else "?") + "&".join(extra)


def _apply_policy(args) -> LoopPolicy | None:
    """The real-time policy for the calling thread, the control loop's (:mod:`uam_fc.realtime`):
    asked once the links and the ground-station thread exist, so their threads keep the normal
    policy. A refusal is one warning line; the loop runs with what was granted."""
    prio = args.rt_priority if args.rt_priority is not None else (DEFAULT_PRIORITY if args.realtime else 0)
    if prio == 0 and args.cpu is None:
        return None
    granted, warning = apply_policy(prio, args.cpu)
    if warning is not None:
        print(warning, file=sys.stderr)
    return LoopPolicy(granted, GcPacer() if args.realtime and prio > 0 else None)


def _policy_line(rt: dict) -> str:
    """``SCHED_FIFO 50, cpu 1, mlock, gc paced (12, max 0.4 ms)``: the summary's policy in brief."""
    parts = [rt["scheduler"] + (f" {rt['priority']}" if rt["priority"] else "")]
    if rt["affinity"] is not None:
        parts.append("cpu " + ",".join(map(str, rt["affinity"])))
    parts.append("mlock" if rt["mlock"] else "no mlock")
    if rt["gc"] == "paced":
        parts.append(f"gc paced ({rt['gc_collections']}, max {rt['gc_max_s'] * 1e3:.2f} ms)")
    return ", ".join(parts)


def _close(*links) -> None:
    for link in links:
        if link is not None:
            link.close()


def _config_files(args) -> int:
    """``--print-config`` / ``--write-config``: the shipped files for a user to edit."""
    from .. import defaults

    try:
        if args.write_config is not None:
            for p in defaults.write_tree(args.write_config):
                print(p)
            return EXIT_OK
        if not args.print_config:
            for name, rel in defaults.names().items():
                print(f"{name:24s} {rel}")
            return EXIT_OK
        sys.stdout.write(defaults.read_text(args.print_config))
    except (ValueError, OSError) as exc:
        print(f"uam-fc: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    return EXIT_OK


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.print_config is not None or args.write_config is not None:
        return _config_files(args)
    from ..hal.uri import open_arm_link, open_vehicle_link, parse_link_uri
    from ..mission import load_mission
    from ..mission_check import check_contact_yaw, check_mission_arm

    try:
        args.mission = file_or_shipped(args.mission)
        mf = load_mission(args.mission) if args.mission is not None else None
        plan = mf.mission if mf is not None else None
        vehicle_path = args.vehicle or (plan.vehicle_path if plan is not None else None) or default_vehicle_path()
        vp = load_vehicle(vehicle_path)
        if mf is not None:
            check_mission_arm(mf, vp.arm)
            for w in check_contact_yaw(mf, vp):
                print(f"uam-fc: warning: {w}", file=sys.stderr)
        cp = load_controller(args.controller, args.controller_overlay)
        ablation = resolve_ablation(args.ablation, args.no_estimator)
        if ablation is not None:
            cp = apply_ablation(cp, ablation)
        arm_rate = 500.0 if args.arm_state_rate is None else args.arm_state_rate
        name = args.vehicle_name or vp.name
        vehicle_uri = _vehicle_uri(args.vehicle_link, tlog=args.tlog, realtime=args.realtime)
        parse_link_uri(args.arm_link)
        if args.no_autostart and plan is None:
            raise ValueError("--no-autostart needs --mission")
        if args.rt_priority is not None and not 0 <= args.rt_priority <= 99:
            raise ValueError(f"--rt-priority {args.rt_priority}: 0 (normal policy) or 1..99")
        if not 0.0 <= args.lockstep_spin_us <= 1e6:
            raise ValueError(f"--lockstep-spin-us {args.lockstep_spin_us:g}: 0..1000000")
        gcs, cp, convert, exposed = build_gcs(args, cp)
    except (ConfigError, ValueError) as exc:
        print(f"uam-fc: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    except OSError as exc:
        print(f"uam-fc: {exc}", file=sys.stderr)
        return EXIT_LINK
    if gcs is not None and not args.gcs_thread:
        gcs.launch()  # its interpreter starts (~1 s) while the vehicle and arm links open
    vehicle = arm = None
    try:
        vehicle = open_vehicle_link(vehicle_uri)
        arm = open_arm_link(args.arm_link, name)
    except (ValueError, LinkError, OSError) as exc:
        _close(vehicle, gcs)
        print(f"uam-fc: {exc}", file=sys.stderr)
        return EXIT_CONFIG if isinstance(exc, ValueError) else EXIT_LINK
    if exposed:  # once the configuration holds: errors stay one line
        print(exposed, file=sys.stderr)
    try:
        fs = cp.failsafe
        cp = dataclasses.replace(
            cp,
            failsafe=dataclasses.replace(
                fs,
                odometry_timeout=fs.odometry_timeout if args.odometry_timeout is None else args.odometry_timeout,
                arm_timeout=fs.arm_timeout if args.arm_timeout is None else args.arm_timeout,
                plant_timeout=fs.plant_timeout if args.plant_timeout is None else args.plant_timeout,
            ),
        )
        options = OnboardOptions(
            lockstep=not args.realtime,
            arm_state_rate_hz=arm_rate,
            arm_state_delay_s=float(args.arm_state_delay),
            lockstep_timeout_s=args.lockstep_timeout,
            lockstep_spin_s=args.lockstep_spin_us * 1e-6,
            connect_timeout_s=args.connect_timeout,
            log_hz=args.log_hz,
            max_mission_time_s=args.max_time,
            log_path=args.log,
            summary_path=args.summary,
            autostart=not args.no_autostart,
        )
        onboard = Onboard(vp, cp, plan, vehicle, arm, options, gcs=gcs, mission_converter=convert)
        ulog = OnboardUlog(onboard, args.ulog) if args.ulog is not None else None
    except (ValueError, OSError) as exc:
        _close(vehicle, arm, gcs)
        print(f"uam-fc: {exc}", file=sys.stderr)
        return EXIT_CONFIG

    def on_signal(signum, frame):
        onboard.stop(signum)

    handlers = {}
    if threading.current_thread() is threading.main_thread():
        handlers = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    if gcs is not None:
        if args.gcs_thread:
            sys.setswitchinterval(0.0005)  # the GCS thread hands the interpreter back within 0.5 ms
        try:
            if args.gcs_thread:
                gcs.start()
            else:
                gcs.wait_ready()
        except OSError as exc:
            _close(vehicle, arm)
            print(f"uam-fc: {exc}", file=sys.stderr)
            return EXIT_LINK
    policy = onboard.realtime = _apply_policy(args)
    pacer = policy.pacer if policy is not None else None
    if pacer is not None:
        pacer.start()  # after start-up: what it allocated is frozen
    try:
        result = onboard.run()
    except Exception as exc:
        print(f"uam-fc: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        traceback.print_exc()
        return EXIT_INTERNAL
    finally:
        if pacer is not None:
            pacer.stop()
        if ulog is not None:
            ulog.close()
        for s, h in handlers.items():
            signal.signal(s, h)
        if gcs is not None:
            gcs.close()
    st = result.stats
    print(
        json.dumps(
            json_ready(
                {
                    "completed": result.completed,
                    "exit_code": result.exit_code,
                    "reason": result.reason,
                    "mode": st.mode,
                    "ticks": st.ticks,
                    "ticks_per_s_wall": st.ticks_per_s_wall,
                    "latency_p50_s": st.latency.p50_s,
                    "latency_p99_s": st.latency.p99_s,
                    "lateness_p99_s": st.scheduler.lateness_p99_s if st.scheduler is not None else None,
                    "policy": None if result.realtime is None else _policy_line(result.realtime),
                    "events": [f"{e.t_s:.3f} {e.event}" for e in result.events],
                }
            )
        )
    )
    if result.exit_code != EXIT_OK:
        print(f"uam-fc: {result.reason}", file=sys.stderr)
    return result.exit_code
