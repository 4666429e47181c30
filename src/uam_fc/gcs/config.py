"""The ground-station link's configuration: endpoint URLs, ``config/gcs.yaml`` and the signing key file.

:func:`load_gcs_config` reads the YAML once into a frozen :class:`GcsConfig`; a bad key or
value fails at load with its key path (:class:`~uam_fc.config.ConfigError`).
:func:`parse_endpoint` turns one endpoint URL into an :class:`Endpoint` (the URL forms are
listed in :mod:`uam_fc.gcs.link`). :func:`load_signing_key` reads the MAVLink 2 signing key.
No sockets here: :mod:`uam_fc.gcs.udp_peers` opens them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

from ..config import ConfigError, Reader, load_yaml
from .geo import GeoHome
from .telemetry import DEFAULT_RATES_HZ, STREAMED

__all__ = [
    "Endpoint",
    "GcsConfig",
    "DEFAULT_ENDPOINTS",
    "parse_endpoint",
    "exposure_warning",
    "default_gcs_path",
    "gcs_config_from_dict",
    "load_gcs_config",
    "load_signing_key",
]


@dataclass(frozen=True, slots=True)
class Endpoint:
    url: str
    kind: str  # "udp" | "udpin"
    bind: tuple[str, int]
    remote: tuple[str, int] | None


def _hostport(text: str, what: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host:
        raise ValueError(f"{what}: expected HOST:PORT, got {text!r}")
    try:
        p = int(port)
    except ValueError:
        raise ValueError(f"{what}: port {port!r} is not a number") from None
    if not 0 <= p <= 65535:
        raise ValueError(f"{what}: port {p} outside 0..65535")
    return host, p


_LOOPBACK = ("127.", "localhost", "::1")


def exposure_warning(cfg: GcsConfig) -> str | None:
    """One line when the link accepts unsigned commands (arming and missions included) on a
    socket bound beyond loopback - the PX4-like default binds 0.0.0.0, so anyone who reaches
    the machine's network can command the vehicle; None when signing is on or every socket
    binds loopback."""
    if cfg.signing_key is not None:
        return None
    exposed = [f"{h}:{p}" for h, p in (e.bind for e in cfg.endpoints) if not h.startswith(_LOOPBACK)]
    if not exposed:
        return None
    return (
        "uam-fc: warning: the ground-station link accepts unsigned commands from beyond loopback on "
        + ", ".join(exposed)
        + ": bind 127.0.0.1 (udp://HOST:PORT?bind=127.0.0.1:PORT) or turn MAVLink 2 signing "
        "on (signing_key, --signing-key); docs/deploy.md"
    )


def parse_endpoint(url: str) -> Endpoint:
    u = urlsplit(url)
    if u.scheme not in ("udp", "udpin"):
        raise ValueError(f"GCS endpoint {url!r}: scheme must be udp:// (send to) or udpin:// (listen)")
    addr = _hostport(u.netloc, f"GCS endpoint {url!r}")
    q = parse_qs(u.query, keep_blank_values=True)
    unknown = set(q) - {"bind"}
    if unknown:
        raise ValueError(f"GCS endpoint {url!r}: unknown option(s) {sorted(unknown)}; known: bind")
    if u.scheme == "udpin":
        if "bind" in q:
            raise ValueError(f"GCS endpoint {url!r}: udpin:// listens on its address; bind= is for udp://")
        return Endpoint(url, "udpin", addr, None)
    bind = _hostport(q["bind"][-1], f"GCS endpoint {url!r} bind") if "bind" in q else ("0.0.0.0", 0)
    return Endpoint(url, "udp", bind, addr)


@dataclass(frozen=True, slots=True)
class GcsConfig:
    """``config/gcs.yaml``. ``home``: the geodetic point of the NED origin (GLOBAL_POSITION_INT
    and mission coordinates); ``signing_key``: path of the MAVLink 2 signing key (32 bytes, raw
    or 64 hex digits) or None (signing off); ``params_overlay``: where PREFLIGHT_STORAGE saves
    changed parameters; ``stream_rates_hz``: per message, Hz (0: off)."""

    system_id: int = 1
    component_id: int = 1
    endpoints: tuple[Endpoint, ...] = ()
    home: GeoHome = GeoHome(47.397742, 8.545594, 488.0)
    signing_key: Path | None = None
    params_overlay: Path | None = None
    max_rx_frames_per_s: float = 2000.0
    request_queue: int = 64
    stream_rates_hz: dict = field(default_factory=lambda: dict(DEFAULT_RATES_HZ))
    source: str = "<defaults>"


DEFAULT_ENDPOINTS = ("udp://127.0.0.1:14550?bind=0.0.0.0:18570", "udp://127.0.0.1:14540?bind=0.0.0.0:14580")


def default_gcs_path() -> Path:
    """``gcs.yaml`` of the default configuration (:mod:`uam_fc.defaults`)."""
    from ..defaults import default_path

    return default_path("gcs.yaml")


def gcs_config_from_dict(data: Any, source: str = "<dict>", base_dir: Path | None = None) -> GcsConfig:
    r = Reader({} if data is None else data, source)
    base = Path(".") if base_dir is None else Path(base_dir)
    sysid = r.int("system_id", 1, ge=1, le=255)
    compid = r.int("component_id", 1, ge=1, le=255)
    raw = r.raw("endpoints", list(DEFAULT_ENDPOINTS))
    if not isinstance(raw, list) or not all(isinstance(x, str) for x in raw):
        r.fail(
            f"must be a list of endpoint URLs (udp://HOST:PORT?bind=HOST:PORT or udpin://HOST:PORT), got {raw!r}",
            "endpoints",
        )
    eps = []
    for i, url in enumerate(raw):
        try:
            eps.append(parse_endpoint(url))
        except ValueError as exc:
            r.fail(str(exc), f"endpoints[{i}]")
    h = r.section("home", {})
    home = GeoHome(
        h.float("lat_deg", 47.397742, ge=-90.0, le=90.0),
        h.float("lon_deg", 8.545594, ge=-180.0, le=180.0),
        h.float("alt_m", 488.0, ge=-500.0, le=9000.0),
    )
    h.done()

    def path_of(key: str) -> Path | None:
        v = r.raw(key, None)
        if v is None:
            return None
        if not isinstance(v, str) or not v:
            r.fail(f"must be a file path or null, got {v!r}", key)
        return Path(v) if Path(v).is_absolute() else base / v

    key = path_of("signing_key")
    overlay = path_of("params_overlay")
    rate = r.float("max_rx_frames_per_s", 2000.0, gt=0.0, le=1e6)
    qlen = r.int("request_queue", 64, ge=1, le=10000)
    rates = dict(DEFAULT_RATES_HZ)
    s = r.section("stream_rates_hz", {})
    for name in STREAMED:
        rates[name] = s.float(name, rates[name], ge=0.0, le=500.0)
    s.done()
    r.done()
    return GcsConfig(
        system_id=sysid,
        component_id=compid,
        endpoints=tuple(eps),
        home=home,
        signing_key=key,
        params_overlay=overlay,
        max_rx_frames_per_s=rate,
        request_queue=qlen,
        stream_rates_hz=rates,
        source=source,
    )


def load_gcs_config(path: str | Path | None = None) -> GcsConfig:
    path = default_gcs_path() if path is None else Path(path)
    return gcs_config_from_dict(load_yaml(path), str(path), path.parent)


def load_signing_key(path: Path) -> bytes:
    """32-byte key from a file: raw bytes, or 64 hex digits (whitespace ignored)."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ConfigError(f"{path}: signing key cannot be read: {exc.strerror}") from None
    text = data.strip()
    if len(text) == 64:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (ValueError, UnicodeDecodeError):
            pass
    if len(data) == 32:
        return data
    raise ConfigError(f"{path}: signing key must be 32 bytes or 64 hex digits, got {len(data)} bytes")
