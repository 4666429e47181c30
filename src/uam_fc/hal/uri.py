"""Choose a HAL backend from a URI string (as pymavlink's ``mavlink_connection`` does).

Vehicle links::

    mavlink+tcp://127.0.0.1:4560            controller connects / plant listens there
    mavlink+tcp://127.0.0.1:4560?tlog=fc.tlog&sysid=1&compid=1&plant_sysid=1&lockstep=1
    inproc://uam                            channel "uam" of the InprocBus passed in

Arm links::

    zenoh://127.0.0.1:7447                  plant listens on tcp/127.0.0.1:7447,
                                            controller connects to it
    zenoh:?listen=tcp/127.0.0.1:7448&connect=tcp/127.0.0.1:7447
                                            explicit endpoint lists (comma-separated or
                                            repeated); added to the host:port one if any
    zenoh://127.0.0.1:7447?queue=64&congestion=block
    inproc://uam

Query parameters per scheme (unknown ones are rejected):

* ``mavlink+tcp`` controller: ``sysid``, ``compid``, ``plant_sysid``, ``lockstep``, ``tlog``;
  plant: ``sysid``, ``compid``, ``fc_sysid``, ``tlog``.
* ``zenoh``: ``listen``, ``connect``, ``queue``, ``congestion`` (``drop`` | ``block``).

Every malformed URI, unknown scheme or parameter raises ``ValueError`` naming the URI.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from urllib.parse import parse_qs, urlsplit

from .base import ArmLink, PlantArmLink, PlantVehicleLink, VehicleLink
from .inproc import InprocBus

__all__ = [
    "VEHICLE_SCHEMES",
    "ARM_SCHEMES",
    "LinkUri",
    "parse_link_uri",
    "open_vehicle_link",
    "open_plant_vehicle_link",
    "open_arm_link",
    "open_plant_arm_link",
]

VEHICLE_SCHEMES = ("mavlink+tcp", "inproc")
ARM_SCHEMES = ("zenoh", "inproc")
_KNOWN = VEHICLE_SCHEMES + ARM_SCHEMES[:1]


@dataclass(frozen=True)
class LinkUri:
    """A parsed link URI: ``host``/``port`` may be None; ``params`` maps name -> values."""

    uri: str
    scheme: str
    host: str | None
    port: int | None
    name: str | None
    params: dict[str, list[str]] = field(default_factory=dict)


FAULTS_PREFIX = "faults+"


def parse_link_uri(uri: str) -> LinkUri:
    if isinstance(uri, str) and uri.startswith(FAULTS_PREFIX):
        # Fault injection wraps another link: parse the inner URI (see hal/faults.py).
        from .faults import wrap_faults

        uri = wrap_faults(uri)[0]
    if not isinstance(uri, str) or ":" not in uri:
        raise ValueError(f"not a link URI: {uri!r} (expected e.g. mavlink+tcp://127.0.0.1:4560)")
    parts = urlsplit(uri)
    scheme = parts.scheme.lower()
    if scheme not in _KNOWN:
        raise ValueError(f"{uri!r}: unknown link scheme {parts.scheme!r}; supported: {', '.join(_KNOWN)}")
    try:
        params = parse_qs(parts.query, keep_blank_values=True, strict_parsing=bool(parts.query))
        port = parts.port
    except ValueError as exc:
        raise ValueError(f"{uri!r}: {exc}") from None
    name = None
    if scheme == "inproc":
        name = (parts.netloc + parts.path).strip("/")
        if not name:
            raise ValueError(f"{uri!r}: inproc URI needs a channel name, e.g. inproc://uam")
    return LinkUri(uri, scheme, parts.hostname, port, name, params)


def _take(u: LinkUri, allowed: set[str]) -> dict[str, str | list[str]]:
    unknown = set(u.params) - allowed
    if unknown:
        raise ValueError(f"{u.uri!r}: unknown parameter(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
    return u.params


def _one(u: LinkUri, params, key: str) -> str | None:
    vals = params.get(key)
    if not vals:
        return None
    if len(vals) > 1:
        raise ValueError(f"{u.uri!r}: parameter {key!r} given {len(vals)} times")
    return vals[0]


def _int(u: LinkUri, params, key: str, default: int) -> int:
    v = _one(u, params, key)
    if v is None:
        return default
    try:
        return int(v)
    except ValueError:
        raise ValueError(f"{u.uri!r}: parameter {key!r} must be an integer, got {v!r}") from None


def _bool(u: LinkUri, params, key: str, default: bool) -> bool:
    v = _one(u, params, key)
    if v is None:
        return default
    low = v.lower()
    if low in ("1", "true", "yes", "on"):
        return True
    if low in ("0", "false", "no", "off"):
        return False
    raise ValueError(f"{u.uri!r}: parameter {key!r} must be a boolean, got {v!r}")


def _require_bus(u: LinkUri, bus: InprocBus | None) -> InprocBus:
    if bus is None:
        raise ValueError(f"{u.uri!r}: inproc links need the shared InprocBus (bus=...)")
    return bus


def _inproc_end(u: LinkUri, bus: InprocBus | None, what: str, plant: bool):
    """The controller's (``plant`` False) or the plant's end of the in-process pair of
    ``what`` ("vehicle" or "arm") links on ``u``'s channel; ``inproc://`` takes no parameters."""
    _take(u, set())
    bus = _require_bus(u, bus)
    pair = bus.vehicle_links(u.name) if what == "vehicle" else bus.arm_links(u.name)
    return pair[1 if plant else 0]


def _scheme_for(u: LinkUri, allowed: tuple[str, ...], what: str) -> None:
    if u.scheme not in allowed:
        raise ValueError(f"{u.uri!r}: scheme {u.scheme!r} does not carry {what} links; use {' or '.join(allowed)}")


def _tcp_addr(u: LinkUri) -> tuple[str, int]:
    from . import mavlink_endpoint as _mav

    return (u.host or _mav.DEFAULT_HOST, u.port if u.port is not None else _mav.DEFAULT_PORT)


def open_vehicle_link(uri: str, *, bus: InprocBus | None = None) -> VehicleLink:
    """Controller-side vehicle link for ``uri`` (``mavlink+tcp://`` or ``inproc://``,
    optionally wrapped in ``faults+``)."""
    if uri.startswith(FAULTS_PREFIX):
        from .faults import open_vehicle_link as open_faulty

        return open_faulty(uri, bus=bus)
    return _open_vehicle(uri, bus, plant=False)


def open_plant_vehicle_link(uri: str, *, bus: InprocBus | None = None) -> PlantVehicleLink:
    """Plant-side vehicle link for ``uri``; ``mavlink+tcp`` listens on host:port."""
    return _open_vehicle(uri, bus, plant=True)


def _open_vehicle(uri: str, bus: InprocBus | None, plant: bool):
    """The controller's (``plant`` False) or the plant's end of the vehicle link ``uri``: the
    two ends differ in which end of the in-process pair, which MAVLink class, and which
    system ids and flags (with their defaults) the query may set."""
    u = parse_link_uri(uri)
    _scheme_for(u, VEHICLE_SCHEMES, "vehicle")
    if u.scheme == "inproc":
        return _inproc_end(u, bus, "vehicle", plant)
    from . import mavlink_endpoint as _mav

    if plant:
        from .mavlink_plant import MavlinkPlantVehicleLink as link

        ids = {"sysid": _mav.PLANT_SYSID, "compid": _mav.PLANT_COMPID, "fc_sysid": _mav.FC_SYSID}
        flags = {}
    else:
        from .mavlink_vehicle import MavlinkVehicleLink as link

        ids = {"sysid": _mav.FC_SYSID, "compid": _mav.FC_COMPID, "plant_sysid": _mav.PLANT_SYSID}
        flags = {"lockstep": True}
    p = _take(u, {*ids, *flags, "tlog"})
    host, port = _tcp_addr(u)
    args = {key: _int(u, p, key, default) for key, default in ids.items()}
    args.update((key, _bool(u, p, key, default)) for key, default in flags.items())
    return link(host, port, **args, tlog_path=_one(u, p, "tlog"))


def _zenoh_args(u: LinkUri, plant: bool) -> dict:
    p = _take(u, {"listen", "connect", "queue", "congestion"})

    def endpoints(key: str) -> list[str]:
        out = []
        for v in p.get(key, []):
            out.extend(e.strip() for e in v.split(",") if e.strip())
        return out

    listen, connect = endpoints("listen"), endpoints("connect")
    if u.host is not None:
        host = f"[{u.host}]" if ":" in u.host else u.host
        ep = f"tcp/{host}:{u.port if u.port is not None else 7447}"
        (listen if plant else connect).insert(0, ep)
    elif not listen and not connect:
        raise ValueError(f"{u.uri!r}: zenoh URI needs host:port or listen=/connect= endpoints")
    args = {"listen": listen, "connect": connect, "queue_len": _int(u, p, "queue", 64)}
    cc = _one(u, p, "congestion")
    if cc is not None:
        args["congestion_control"] = cc
    return args


def open_arm_link(uri: str, vehicle_name: str, *, bus: InprocBus | None = None, session=None) -> ArmLink:
    """Controller-side arm link for ``uri`` (``zenoh:`` or ``inproc://``, optionally
    wrapped in ``faults+``)."""
    if uri.startswith(FAULTS_PREFIX):
        from .faults import open_arm_link as open_faulty

        return open_faulty(uri, vehicle_name, bus=bus, session=session)
    return _open_arm(uri, vehicle_name, bus, session, plant=False)


def open_plant_arm_link(uri: str, vehicle_name: str, *, bus: InprocBus | None = None, session=None) -> PlantArmLink:
    """Plant-side arm link for ``uri`` (``zenoh:`` or ``inproc://``)."""
    return _open_arm(uri, vehicle_name, bus, session, plant=True)


def _open_arm(uri: str, vehicle_name: str, bus: InprocBus | None, session, plant: bool):
    """The controller's (``plant`` False) or the plant's end of the arm link ``uri``: the two
    ends differ only in which end of the in-process pair and which Zenoh class they take."""
    u = parse_link_uri(uri)
    _scheme_for(u, ARM_SCHEMES, "arm")
    if u.scheme == "inproc":
        return _inproc_end(u, bus, "arm", plant)
    from . import zenoh_arm  # zenoh is imported only when asked for

    link = zenoh_arm.ZenohPlantArmLink if plant else zenoh_arm.ZenohArmLink
    return link(vehicle_name, session=session, **_zenoh_args(u, plant=plant))
