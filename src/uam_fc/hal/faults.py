"""Fault injection as a HAL link wrapper (in the spirit of PX4's failure injection).

:class:`FaultyVehicleLink` and :class:`FaultyArmLink` wrap a **controller-side** link and
implement the same protocol (:class:`~uam_fc.hal.base.VehicleLink`,
:class:`~uam_fc.hal.base.ArmLink`), so :class:`~uam_fc.onboard.Onboard` runs on them
unchanged. They inject, from a seeded RNG (one run, one seed: the same faults):

* **drops**: each outgoing command and each incoming sample is dropped with probability
  ``drop`` (a dropped command is reported as sent, as a lost packet is on a real network);
* **delays**: each incoming sample is delayed with probability ``delay_share`` (default 1:
  every sample) by ``delay_s``;
* **garbage** (``garbage_hz`` > 0): malformed and hostile traffic is pushed through the
  inner link's own decoder at that rate, so the HAL counters (``dropped_malformed``,
  ``dropped_nonfinite`` ...) rise exactly as for garbage on the wire. MAVLink: random
  bytes and hostile frames (NaN odometry, non-unit quaternion, HIL_SENSOR without IMU bits,
  foreign sysid, MAVLink 1, bad CRC) are framed and checked by a framer of their own (so a
  real frame half-received on the TCP stream is never corrupted) with the link's checks and
  counters. Zenoh: junk payloads (bad magic, bad version, bad size, NaN) are put on the arm
  state key through the link's own session (they travel through Zenoh to its subscriber).
  Only MAVLink and Zenoh inner links support garbage (``ValueError`` otherwise). MAVLink
  garbage bypasses the link's ``.tlog`` and its sequence-gap counting (own component id).

Delay design (lockstep stays live)
----------------------------------
Delay is counted on the link's own **receive clock**: the newest sample stamp ``t_s`` it
has seen from the inner link (the plant's time, simulated in lockstep, ~wall in real time).
A delayed sample is held back until the receive clock reaches ``t_s + delay_s``. Samples
are released in arrival order (FIFO, as on the TCP streams both transports use): a sample
behind a held one waits with it (head-of-line blocking); drops do not reorder either.

In lockstep the plant stops sending while it waits for the answer to its last
``HIL_SENSOR``, so the receive clock stands still while we hold that sample: a pure
sample-time delay would deadlock until the plant's lockstep timeout. Therefore a held
sample is also released when the link goes **idle**: a blocking ``poll(timeout_s > 0)``
that sees nothing new from the inner link for ``idle_release_s`` of wall time (default
2 ms) releases everything held. Real-time polls (``timeout_s = 0``) never trigger the idle
release: there the delay is the true ``delay_s`` of plant time. In lockstep a delay thus
costs wall time (and, when the plant's ``lockstep_timeout_s`` is shorter than the idle
window, a lockstep timeout), never a dead loop.

The receive clock moves in steps of the link's sample period, so a real-time delay is
rounded up to it (vehicle link ~1 ms, arm link 10 ms at 100 Hz).

Garbage is paced on the same receive clock: ``floor(t_rx * garbage_hz)`` injections by the
receive-clock time ``t_rx`` (deterministic in lockstep), done inside ``poll``.

URI routing
-----------
``faults+<inner-uri>`` with ``fault_*`` query parameters, e.g.::

    faults+mavlink+tcp://127.0.0.1:4560?fault_drop=0.05&fault_delay_ms=3&fault_seed=1
    faults+zenoh://127.0.0.1:7447?queue=64&fault_drop=0.05&fault_garbage_hz=1000
    faults+inproc://uam?fault_drop=0.05&fault_delay_ms=3&fault_delay_share=0.1

Parameters: ``fault_drop`` (probability in [0, 1]), ``fault_delay_ms`` (>= 0),
``fault_delay_share`` ([0, 1], default 1), ``fault_garbage_hz`` (>= 0), ``fault_seed``
(int), ``fault_idle_ms`` (> 0, default 2). :func:`wrap_faults` splits such a URI into the
inner URI (other parameters kept) and a :class:`FaultSpec`; :func:`open_vehicle_link` and
:func:`open_arm_link` open the wrapped link (plain URIs pass straight through);
:mod:`uam_fc.hal.uri` routes ``faults+`` URIs here, so ``uam-fc --vehicle-link
faults+mavlink+tcp://...?fault_drop=0.05`` works as it is.

Counters: ``stats()`` returns :class:`FaultLinkStats`, the inner :class:`LinkStats` plus
``fault_*`` counters (``dataclasses.asdict`` puts them in the onboard summary);
``last_rx_t_s``/``last_rx_monotonic_s`` are those of the last sample *delivered* (after any
delay), so the onboard's state-to-actuator latency includes the injected delay.
"""

from __future__ import annotations

import dataclasses
import math
import random
import struct
import time
from collections import deque
from dataclasses import dataclass
from urllib.parse import parse_qs, urlencode, urlsplit, urlunsplit

from .base import ArmLink, LinkStats, VehicleLink
from .inproc import InprocBus
from .uri import open_arm_link as _open_arm_inner
from .uri import open_vehicle_link as _open_vehicle_inner
from .uri import parse_link_uri as _parse_inner

__all__ = [
    "FAULT_PREFIX",
    "FaultSpec",
    "FaultLinkStats",
    "FaultyVehicleLink",
    "FaultyArmLink",
    "wrap_faults",
    "open_vehicle_link",
    "open_arm_link",
    "parse_link_uri",
]

FAULT_PREFIX = "faults+"
_PARAMS = ("fault_drop", "fault_delay_ms", "fault_delay_share", "fault_garbage_hz", "fault_seed", "fault_idle_ms")


@dataclass(frozen=True)
class FaultSpec:
    """What to inject. ``drop``/``delay_share``: probabilities; ``delay_s``, ``idle_release_s``:
    seconds; ``garbage_hz``: injections per second of receive clock; ``seed``: RNG seed."""

    drop: float = 0.0
    delay_s: float = 0.0
    delay_share: float = 1.0
    garbage_hz: float = 0.0
    seed: int = 0
    idle_release_s: float = 0.002

    def __post_init__(self) -> None:
        for name in ("drop", "delay_share"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 <= v <= 1.0):
                raise ValueError(f"FaultSpec.{name} must be a probability in [0, 1], got {v!r}")
        for name in ("delay_s", "garbage_hz"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"FaultSpec.{name} must be finite and >= 0, got {v!r}")
        if not (
            isinstance(self.idle_release_s, (int, float))
            and math.isfinite(self.idle_release_s)
            and self.idle_release_s > 0.0
        ):
            raise ValueError(f"FaultSpec.idle_release_s must be finite and > 0, got {self.idle_release_s!r}")
        if not isinstance(self.seed, int):
            raise ValueError(f"FaultSpec.seed must be an integer, got {self.seed!r}")


@dataclass(frozen=True, slots=True)
class FaultLinkStats(LinkStats):
    """The inner link's counters plus the injected faults."""

    fault_dropped_rx: int = 0  # incoming samples dropped by the injector
    fault_dropped_tx: int = 0  # outgoing commands dropped by the injector
    fault_delayed: int = 0  # incoming samples chosen for a delay
    fault_held_back: int = 0  # samples released later than they arrived (delayed or behind one)
    fault_idle_releases: int = 0  # releases forced by an idle link (lockstep liveness)
    fault_garbage: int = 0  # garbage/hostile messages injected into the inner decoder


# ------------------------------------------------------------------------------ URIs
def _prob(uri: str, key: str, v: str) -> float:
    try:
        x = float(v)
    except ValueError:
        raise ValueError(f"{uri!r}: parameter {key!r} must be a number, got {v!r}") from None
    return x


def wrap_faults(uri: str) -> tuple[str, FaultSpec | None]:
    """Split ``faults+<inner>?...fault_*=...`` into (inner URI, :class:`FaultSpec`).

    A URI without the ``faults+`` prefix is returned unchanged with None; ``fault_*``
    parameters without the prefix (or unknown ``fault_*`` names) raise ``ValueError``."""
    if not isinstance(uri, str):
        raise ValueError(f"not a link URI: {uri!r}")
    if not uri.startswith(FAULT_PREFIX):
        if "fault_" in (urlsplit(uri).query if ":" in uri else ""):
            raise ValueError(f"{uri!r}: fault_* parameters need a {FAULT_PREFIX!r} URI")
        return uri, None
    inner = uri[len(FAULT_PREFIX) :]
    parts = urlsplit(inner)
    try:
        params = parse_qs(parts.query, keep_blank_values=True, strict_parsing=bool(parts.query))
    except ValueError as exc:
        raise ValueError(f"{uri!r}: {exc}") from None
    keep, fault = [], {}
    for key, vals in params.items():
        if key.startswith("fault_"):
            if key not in _PARAMS:
                raise ValueError(f"{uri!r}: unknown fault parameter {key!r}; allowed: {list(_PARAMS)}")
            if len(vals) != 1:
                raise ValueError(f"{uri!r}: parameter {key!r} given {len(vals)} times")
            fault[key] = vals[0]
        else:
            keep.extend((key, v) for v in vals)
    kw = {}
    if "fault_drop" in fault:
        kw["drop"] = _prob(uri, "fault_drop", fault["fault_drop"])
    if "fault_delay_ms" in fault:
        kw["delay_s"] = _prob(uri, "fault_delay_ms", fault["fault_delay_ms"]) * 1e-3
    if "fault_delay_share" in fault:
        kw["delay_share"] = _prob(uri, "fault_delay_share", fault["fault_delay_share"])
    if "fault_garbage_hz" in fault:
        kw["garbage_hz"] = _prob(uri, "fault_garbage_hz", fault["fault_garbage_hz"])
    if "fault_idle_ms" in fault:
        kw["idle_release_s"] = _prob(uri, "fault_idle_ms", fault["fault_idle_ms"]) * 1e-3
    if "fault_seed" in fault:
        try:
            kw["seed"] = int(fault["fault_seed"])
        except ValueError:
            raise ValueError(f"{uri!r}: parameter 'fault_seed' must be an integer") from None
    try:
        spec = FaultSpec(**kw)
    except ValueError as exc:
        raise ValueError(f"{uri!r}: {exc}") from None
    inner_uri = urlunsplit(parts._replace(query=urlencode(keep, safe="/,:")))
    return inner_uri, spec


def parse_link_uri(uri: str):
    """:func:`uam_fc.hal.uri.parse_link_uri` of the inner URI (fault parameters checked)."""
    return _parse_inner(wrap_faults(uri)[0])


def open_vehicle_link(uri: str, *, bus: InprocBus | None = None) -> VehicleLink:
    """Controller-side vehicle link; wrapped in :class:`FaultyVehicleLink` for ``faults+``."""
    inner_uri, spec = wrap_faults(uri)
    link = _open_vehicle_inner(inner_uri, bus=bus)
    if spec is None:
        return link
    try:
        return FaultyVehicleLink(link, spec=spec)
    except Exception:
        link.close()
        raise


def open_arm_link(uri: str, vehicle_name: str, *, bus: InprocBus | None = None, session=None) -> ArmLink:
    """Controller-side arm link; wrapped in :class:`FaultyArmLink` for ``faults+``."""
    inner_uri, spec = wrap_faults(uri)
    link = _open_arm_inner(inner_uri, vehicle_name, bus=bus, session=session)
    if spec is None:
        return link
    try:
        return FaultyArmLink(link, spec=spec)
    except Exception:
        link.close()
        raise


# --------------------------------------------------------------------------- garbage
class _MavlinkGarbage:
    """Random bytes and hostile frames through a framer of their own, with the inner
    link's checks and counters (test/bench reach-in to the MAVLink endpoint)."""

    def __init__(self, inner, rng: random.Random) -> None:
        from pymavlink.dialects.v20 import common as mavlink2

        from . import mavlink_codec
        from .mavlink_framer import MavlinkFramer

        self._inner = inner
        self._rng = rng
        self._framer = MavlinkFramer(inner._counters)
        peer = inner._peer_sysid
        enc = mavlink2.MAVLink(None, srcSystem=peer, srcComponent=201)  # own seq space
        foreign = mavlink2.MAVLink(None, srcSystem=(peer + 1) % 256, srcComponent=200)
        nan21 = [math.nan] * 21
        self._stx_v1, self._sysid_at = mavlink_codec.STX_V1, mavlink_codec.V2_SYSID
        self._frames = []

        def add(e, msg):
            self._frames.append(bytes(msg.pack(e)))

        add(enc, enc.odometry_encode(1, 1, 12, math.nan, 0, 0, [1, 0, 0, 0], 0, 0, 0, 0, 0, 0, nan21, nan21, 0, 6, 100))
        add(enc, enc.odometry_encode(1, 1, 12, 0, 0, 0, [2, 0, 0, 0], 0, 0, 0, 0, 0, 0, nan21, nan21, 0, 6, 100))
        add(enc, enc.hil_sensor_encode(1, 0, 0, -9.81, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))
        add(foreign, foreign.hil_sensor_encode(1, 0, 0, -9.81, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0x3F, 0))
        bad = bytearray(enc.heartbeat_encode(6, 8, 0, 0, 4).pack(enc))
        bad[-1] ^= 0xFF
        self._frames.append(bytes(bad))

    def inject(self) -> None:
        rng = self._rng
        if rng.random() < 0.5:
            data = bytes(rng.getrandbits(8) for _ in range(rng.randint(4, 40)))
        else:
            data = self._frames[rng.randrange(len(self._frames))]
        inner = self._inner
        c = inner._counters
        for msg, frame in self._framer.feed(data):
            if frame[0] == self._stx_v1:
                c.dropped_wrong_version += 1
                continue
            if frame[self._sysid_at] != inner._peer_sysid:
                c.dropped_wrong_sysid += 1
                continue
            try:
                m = inner._convert(msg)
            except Exception:
                c.dropped_malformed += 1
                continue
            if m is not None:  # cannot happen with the frames above; never deliver it
                raise AssertionError(f"hostile MAVLink frame was accepted: {msg}")


class _ZenohGarbage:
    """Junk payloads on the arm state key through the link's own session."""

    def __init__(self, inner, rng: random.Random) -> None:
        self._session = inner.session
        self._key = inner.sub_key
        self._rng = rng
        nan = struct.pack("<2sBBIQ9f", b"UA", 1, 2, 0, 0, math.nan, *([0.0] * 8))
        self._payloads = [
            b"junk",
            struct.pack("<2sBBIQ9f", b"UA", 9, 2, 0, 0, *([0.0] * 9)),  # bad version
            struct.pack("<2sBBIQ6f", b"UA", 1, 2, 0, 0, *([0.0] * 6)),  # bad size
            nan,
        ]

    def inject(self) -> None:
        rng = self._rng
        if rng.random() < 0.25:
            p = bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 60)))
            if p[:2] == b"UA":
                p = b"XX" + p[2:]
        else:
            p = self._payloads[rng.randrange(len(self._payloads))]
        self._session.put(self._key, p)


def _garbage_for(inner, rng: random.Random):
    from .mavlink_vehicle import MavlinkVehicleLink

    if isinstance(inner, MavlinkVehicleLink):
        return _MavlinkGarbage(inner, rng)
    try:
        from .zenoh_arm import ZenohArmLink
    except ImportError:  # pragma: no cover - zenoh missing
        ZenohArmLink = ()
    if ZenohArmLink and isinstance(inner, ZenohArmLink):
        return _ZenohGarbage(inner, rng)
    raise ValueError(f"garbage injection needs a MAVLink or Zenoh inner link, got {type(inner).__name__}")


# ---------------------------------------------------------------------------- wrapper
class _FaultyLink:
    _stream_id = 0

    def __init__(self, inner, spec: FaultSpec | None = None, **kw) -> None:
        if spec is None:
            spec = FaultSpec(**kw)
        elif kw:
            raise TypeError("give either spec= or the FaultSpec fields, not both")
        self.inner = inner
        self.spec = spec
        self._rng = random.Random(2 * spec.seed + self._stream_id)
        self._held: deque = deque()  # (release_t_s or None, sample, inner-poll generation)
        self._gen = 0  # inner polls so far
        self._t_rx = -math.inf  # receive clock: newest stamp seen
        self._n = dict(
            fault_dropped_rx=0,
            fault_dropped_tx=0,
            fault_delayed=0,
            fault_held_back=0,
            fault_idle_releases=0,
            fault_garbage=0,
        )
        self._last_t: float | None = None
        self._last_mono: float | None = None
        self._garbage = (
            _garbage_for(inner, random.Random(2 * spec.seed + self._stream_id + 7919))
            if spec.garbage_hz > 0.0
            else None
        )
        self._garbage_t0: float | None = None

    # -- protocol
    @property
    def connected(self) -> bool:
        return self.inner.connected

    def close(self) -> None:
        self.inner.close()

    @property
    def last_rx_monotonic_s(self) -> float | None:
        return self._last_mono

    def stats(self) -> FaultLinkStats:
        s = self.inner.stats()
        d = {f.name: getattr(s, f.name) for f in dataclasses.fields(LinkStats)}
        d["last_rx_t_s"] = self._last_t
        d["last_rx_monotonic_s"] = self._last_mono
        return FaultLinkStats(**d, **self._n)

    def fault_counters(self) -> dict:
        return dict(self._n)

    # -- internals
    def _send(self, fn, cmd) -> bool:
        spec = self.spec
        if spec.drop > 0.0 and self._rng.random() < spec.drop:
            self._n["fault_dropped_tx"] += 1
            return True  # lost on the way: the sender cannot tell
        return fn(cmd)

    def _inject_garbage(self) -> None:
        g = self._garbage
        if g is None or not math.isfinite(self._t_rx):
            return
        if self._garbage_t0 is None:
            self._garbage_t0 = self._t_rx
        due = int(math.floor((self._t_rx - self._garbage_t0) * self.spec.garbage_hz)) + 1
        while self._n["fault_garbage"] < due:
            g.inject()
            self._n["fault_garbage"] += 1

    def _admit(self, samples) -> None:
        spec, rng, held = self.spec, self._rng, self._held
        for s in samples:
            if s.t_s > self._t_rx:
                self._t_rx = s.t_s
            if spec.drop > 0.0 and rng.random() < spec.drop:
                self._n["fault_dropped_rx"] += 1
                continue
            if spec.delay_s > 0.0 and (spec.delay_share >= 1.0 or rng.random() < spec.delay_share):
                self._n["fault_delayed"] += 1
                held.append((s.t_s + spec.delay_s, s, self._gen))
            else:
                held.append((None, s, self._gen))

    def _release(self, out: list, *, force: bool) -> None:
        held = self._held
        while held:
            due, s, gen = held[0]
            if not force and due is not None and self._t_rx < due - 1e-9:
                break  # FIFO: everything behind a held sample waits with it
            held.popleft()
            if gen != self._gen:
                self._n["fault_held_back"] += 1
            out.append(s)

    def _poll(self, timeout_s: float) -> list:
        inner = self.inner
        deadline = time.monotonic() + max(0.0, timeout_s)
        out: list = []
        self._gen += 1
        self._admit(inner.poll(0.0))
        self._inject_garbage()
        self._release(out, force=False)
        idle_since = time.monotonic()
        while not out and timeout_s > 0.0:
            now = time.monotonic()
            remaining = deadline - now
            if remaining <= 0.0:
                break
            if self._held:
                wait = min(remaining, max(0.0, idle_since + self.spec.idle_release_s - now))
            else:
                wait = remaining
            got = inner.poll(wait)
            self._gen += 1
            if got:
                self._admit(got)
                self._inject_garbage()
                self._release(out, force=False)
                idle_since = time.monotonic()
            elif self._held and time.monotonic() - idle_since >= self.spec.idle_release_s - 1e-6:
                self._n["fault_idle_releases"] += 1
                self._release(out, force=True)
        if out:
            self._last_t = out[-1].t_s
            self._last_mono = time.monotonic()
        return out


class FaultyVehicleLink(_FaultyLink):
    """A :class:`VehicleLink` that drops, delays and garbles (see the module docstring)."""

    _stream_id = 0

    def poll(self, timeout_s: float = 0.0) -> list:
        return self._poll(timeout_s)

    def send_actuators(self, cmd) -> bool:
        return self._send(self.inner.send_actuators, cmd)

    @property
    def reset_counter(self):
        return getattr(self.inner, "reset_counter", None)


class FaultyArmLink(_FaultyLink):
    """An :class:`ArmLink` that drops, delays and garbles (see the module docstring)."""

    _stream_id = 1

    def poll(self, timeout_s: float = 0.0) -> list:
        return self._poll(timeout_s)

    def send_command(self, cmd) -> bool:
        return self._send(self.inner.send_command, cmd)

    @property
    def session(self):
        return self.inner.session
