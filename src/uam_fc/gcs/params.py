"""MAVLink parameters (PX4 conventions) over the controller configuration.

Every gain, rate, limit, switch and timeout of :class:`uam_fc.control.params.ControllerParams`
is one entry of :data:`PARAM_TABLE`, built from its declaration in
:mod:`uam_fc.control.param_table` (which also gives the dataclass defaults and the
loader's bounds, so the three cannot drift apart): an upper-case name of at most 16 characters, a wire
type (``FLOAT`` or ``INT32``; booleans and enums are ``INT32``), the path of the value in
``ControllerParams`` (a vector element carries its index), the limits the YAML loaders
enforce (exclusive bounds stay exclusive), unit, description and whether a new value only
takes effect at the next start (``reboot_required``: loop rates, the torque-KF backend and
the navigation odometry rate).

:class:`ParamStore` holds the current values for a ground-station link: it refuses what
the loaders would refuse (ranges, types, and the rules that tie fields together such as
rates dividing ``inner_hz``), so :meth:`ParamStore.controller_params` can never produce a
configuration that fails to load. The flight controller takes the result through
``FlightController.set_params``.

Wire encoding as PX4 (``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE``): a ``FLOAT`` goes
as the float32 ``param_value``; an ``INT32``'s four bytes are reinterpreted as that float32
(:func:`encode_value`, :func:`decode_value`). Names travel in a 16-byte field, NUL-padded
only if shorter (:func:`wire_name`, :func:`parse_wire_name`).

:func:`save_overlay` / :func:`load_overlay` keep changed values across restarts as a YAML
file shaped like ``config/controller.yaml`` holding only what differs from the base file.

Parameter values are in the units of ``controller.yaml`` (SI, except ``POS_TILT_MAX`` in
degrees like the file's ``tilt_max_deg``).
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import struct
import threading
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Mapping

import numpy as np
import yaml
from pymavlink.dialects.v20 import common as mavlink

from ..config import ConfigError, load_yaml
from ..control.param_schema import AXES, Param, Rule, fmt_value, interval_text
from ..control.param_table import CROSS_RULES, PARAMS, param
from ..control.params import ControllerParams, controller_from_dict

__all__ = [
    "ParamDef",
    "PARAM_TABLE",
    "SKIPPED_FIELDS",
    "MAV_PARAM_TYPE",
    "PARAM_ID_LEN",
    "ParamStore",
    "encode_value",
    "decode_value",
    "wire_name",
    "wire_name_bytes",
    "parse_wire_name",
    "controller_to_dict",
    "save_overlay",
    "load_overlay",
]

#: MAVLink ``param_type`` of each parameter type.
MAV_PARAM_TYPE: Mapping[str, int] = {
    "FLOAT": mavlink.MAV_PARAM_TYPE_REAL32,
    "INT32": mavlink.MAV_PARAM_TYPE_INT32,
}
#: Length of ``param_id`` on the wire (bytes).
PARAM_ID_LEN = 16

_FLT_MAX = float(np.finfo(np.float32).max)
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1
_NAME_RE = re.compile(r"[A-Z][A-Z0-9_]{0,15}")


@dataclass(frozen=True, slots=True)
class ParamDef:
    """One MAVLink parameter.

    ``name``: PX4-style, ``[A-Z][A-Z0-9_]*``, at most 16 characters. ``ptype``: ``"FLOAT"``
    or ``"INT32"``. ``path``: location in ``ControllerParams``, e.g. ``("attitude", "lam",
    0)``. ``min``/``max``: bounds (``None``: unbounded), exclusive where
    ``min_exclusive``/``max_exclusive``. ``unit``, ``description``: for ground-station
    metadata. ``reboot_required``: a new value is stored and saved but only takes effect
    at the next start. ``enum``: value -> meaning of an enumerated ``INT32``. ``convert``:
    ``"deg"`` if the parameter is in degrees and the field in radians.
    """

    name: str
    ptype: str
    path: tuple
    min: float | None = None
    max: float | None = None
    min_exclusive: bool = False
    max_exclusive: bool = False
    unit: str = ""
    description: str = ""
    reboot_required: bool = False
    enum: Mapping[int, str] | None = None
    convert: str | None = None

    def __post_init__(self):
        if not _NAME_RE.fullmatch(self.name):
            raise ValueError(f"parameter name must match [A-Z][A-Z0-9_]* with <= 16 characters, got {self.name!r}")
        if self.ptype not in MAV_PARAM_TYPE:
            raise ValueError(f"{self.name}: ptype must be FLOAT or INT32, got {self.ptype!r}")
        if self.convert not in (None, "deg"):
            raise ValueError(f"{self.name}: convert must be None or 'deg', got {self.convert!r}")
        if self.enum is not None:
            if self.ptype != "INT32":
                raise ValueError(f"{self.name}: an enum must be INT32")
            object.__setattr__(self, "enum", MappingProxyType({int(k): str(v) for k, v in self.enum.items()}))

    def __hash__(self) -> int:  # the enum mapping is not hashable; the name is unique
        return hash((self.name, self.ptype, self.path))

    @property
    def mav_type(self) -> int:
        """``MAV_PARAM_TYPE`` of this parameter."""
        return MAV_PARAM_TYPE[self.ptype]

    @property
    def yaml_key(self) -> tuple:
        """Key path of the value in ``controller.yaml`` (the field name, ``tilt_max`` as
        ``tilt_max_deg``), plus the element index of a vector."""
        key = self.path[1] + ("_deg" if self.convert == "deg" else "")
        return (self.path[0], key) + tuple(self.path[2:])

    def range_text(self) -> str:
        """The allowed interval, e.g. ``(0, 4000]``, or the enum values."""
        if self.enum is not None:
            return ", ".join(f"{k} ({v})" for k, v in self.enum.items())
        return interval_text(self.min, self.min_exclusive, self.max, self.max_exclusive)


# ----------------------------------------------------------------------------------
# The table, from the declarations of uam_fc.control.param_table
# ----------------------------------------------------------------------------------
def _defs(p: Param) -> tuple[ParamDef, ...]:
    """The MAVLink parameter(s) of one declaration: one per element of a vector."""
    (lo, lo_x), (hi, hi_x) = p.lower, p.upper
    common = dict(min=lo, max=hi, min_exclusive=lo_x, max_exclusive=hi_x, unit=p.unit, reboot_required=p.reboot)
    if isinstance(p.default, bool):
        return (ParamDef(p.mavlink, "INT32", (p.section, p.field), min=0, max=1,
                         description=p.description + " (0 off, 1 on)", reboot_required=p.reboot),)
    if p.choices is not None:
        return (ParamDef(p.mavlink, "INT32", (p.section, p.field), min=0, max=len(p.choices) - 1,
                         description=p.description, reboot_required=p.reboot, enum=dict(enumerate(p.choices))),)
    if p.is_vector:
        letters, words = AXES[p.axes]
        return tuple(
            ParamDef(p.mavlink + c, "FLOAT", (p.section, p.field, i), description=f"{p.description}, {w}", **common)
            for i, (c, w) in enumerate(zip(letters, words))
        )
    return (ParamDef(p.mavlink, "FLOAT", (p.section, p.field), description=p.description,
                     convert="deg" if p.deg else None, **common),)


PARAM_TABLE: tuple[ParamDef, ...] = tuple(d for p in PARAMS if p.mavlink is not None for d in _defs(p))

#: Fields of ``ControllerParams`` that are not parameters, with the reason.
SKIPPED_FIELDS: Mapping[tuple, str] = {
    ("source",): "where the configuration came from, not a setting",
    **{(p.section, p.field): p.not_mavlink for p in PARAMS if p.mavlink is None},
}


def _wire_rule(rule: Rule, lo: ParamDef, hi: ParamDef) -> tuple[tuple[str, str], Callable]:
    """``(names, check(get) -> message | None)`` of one declared cross-rule between two
    MAVLink parameters (one element pair of a vector rule)."""
    def check(get) -> str | None:
        return rule.wire_violation(lo.name, get(lo.name), hi.name, get(hi.name))
    return (lo.name, hi.name), check


def _wire_rules() -> tuple[tuple[tuple[str, ...], Callable], ...]:
    by_path: dict[tuple, list[ParamDef]] = {}
    for d in PARAM_TABLE:
        by_path.setdefault(d.path[:2], []).append(d)
    out = []
    for rule in CROSS_RULES:
        los, his = by_path[(rule.section, rule.lo)], by_path[(rule.section, rule.hi)]
        out.extend(_wire_rule(rule, lo, hi) for lo, hi in zip(los, his, strict=True))
    return tuple(out)


# Rules tying parameters together, as the loaders check them: (names, check(get) -> message).
_CROSS_RULES = _wire_rules()


# ----------------------------------------------------------------------------------
# Wire encoding
# ----------------------------------------------------------------------------------
def encode_value(ptype: str, value) -> float:
    """``param_value`` (float32 on the wire) for a value of type ``ptype``.

    ``FLOAT``: the value as is (``ValueError`` beyond the float32 range). ``INT32``: PX4's
    bytewise encoding, the int32's little-endian bytes read as a float32. Raises
    ``ValueError`` for a non-integral or out-of-range ``INT32`` and for the few int32
    values whose bytes form a signalling NaN (a Python float cannot carry those bits:
    -8388607..-4194305 and 2139095041..2143289343; no parameter comes near them).
    """
    if ptype == "FLOAT":
        v = float(value)
        if math.isfinite(v) and abs(v) > _FLT_MAX:
            raise ValueError(f"FLOAT value {v!r} exceeds the float32 range")
        return v
    if ptype == "INT32":
        i = _integral(value)
        if i is None or not _INT32_MIN <= i <= _INT32_MAX:
            raise ValueError(f"INT32 value must be an integer in [{_INT32_MIN}, {_INT32_MAX}], got {value!r}")
        raw = struct.pack("<i", i)
        f = struct.unpack("<f", raw)[0]
        if struct.pack("<f", f) != raw:
            raise ValueError(f"INT32 value {i} is a signalling-NaN bit pattern a float cannot carry")
        return f
    raise ValueError(f"ptype must be FLOAT or INT32, got {ptype!r}")


def decode_value(ptype: str, param_value: float) -> float | int:
    """The value a received ``param_value`` stands for (inverse of :func:`encode_value`)."""
    if ptype == "FLOAT":
        return float(param_value)
    if ptype == "INT32":
        try:
            return struct.unpack("<i", struct.pack("<f", param_value))[0]
        except (struct.error, OverflowError, TypeError) as e:
            raise ValueError(f"param_value {param_value!r} is not a float32: {e}") from None
    raise ValueError(f"ptype must be FLOAT or INT32, got {ptype!r}")


def wire_name(name: str) -> str:
    """``param_id`` as sent: the name NUL-padded to 16 characters (no terminator if it has
    16). Raises ``ValueError`` for a name longer than 16 or not printable ASCII."""
    _check_wire_text(name)
    return name + "\0" * (PARAM_ID_LEN - len(name))


def wire_name_bytes(name: str) -> bytes:
    """:func:`wire_name` as bytes, the type pymavlink's message constructors take."""
    return wire_name(name).encode("ascii")


def parse_wire_name(raw: str | bytes) -> str:
    """The parameter name in a received ``param_id`` (bytes or pymavlink's decoded str):
    everything up to the first NUL (C semantics, as PX4). Raises ``ValueError`` if it is
    empty, longer than 16, not ASCII or holds a non-printable character."""
    if isinstance(raw, (bytes, bytearray, memoryview)):
        b = bytes(raw).split(b"\0", 1)[0]
        try:
            text = b.decode("ascii")
        except UnicodeDecodeError:
            raise ValueError(f"param_id must be ASCII, got {b!r}") from None
    elif isinstance(raw, str):
        text = raw.split("\0", 1)[0]
    else:
        raise ValueError(f"param_id must be str or bytes, got {type(raw).__name__}")
    _check_wire_text(text)
    return text


def _check_wire_text(text: str) -> None:
    if not isinstance(text, str):
        raise ValueError(f"parameter name must be a str, got {type(text).__name__}")
    if not text:
        raise ValueError("parameter name is empty")
    if len(text) > PARAM_ID_LEN:
        raise ValueError(f"parameter name must have <= {PARAM_ID_LEN} characters, got {len(text)}: {text!r}")
    bad = [c for c in text if not " " <= c <= "~"]
    if bad:
        raise ValueError(f"parameter name must be printable ASCII, got {text!r}")


# ----------------------------------------------------------------------------------
# The store
# ----------------------------------------------------------------------------------
class ParamStore:
    """Current parameter values over a base ``ControllerParams`` (the one the process
    started with).

    Safe to use from a ground-station thread while another thread reads
    :meth:`controller_params`: a set replaces the value table as a whole under a lock.
    Values are ``float`` for ``FLOAT`` and ``int`` for ``INT32`` parameters, in the units of
    ``controller.yaml``.
    """

    def __init__(self, cp: ControllerParams, table: tuple[ParamDef, ...] = PARAM_TABLE):
        if not isinstance(cp, ControllerParams):
            raise TypeError(f"cp must be ControllerParams, got {type(cp).__name__}")
        self._base = cp
        self._table = tuple(table)
        self._defs: dict[str, ParamDef] = {}
        self._index: dict[str, int] = {}
        self._kinds: dict[str, str] = {}
        # section -> field -> ParamDef (scalar) or list of ParamDef (vector, by index)
        self._layout: dict[str, dict[str, Any]] = {}
        values: dict[str, float | int] = {}
        for i, d in enumerate(self._table):
            if d.name in self._defs:
                raise ValueError(f"duplicate parameter name {d.name}")
            self._defs[d.name] = d
            self._index[d.name] = i
            field_value = _resolve(cp, d.path[:2], d.name)
            fields = self._layout.setdefault(d.path[0], {})
            if len(d.path) == 3:
                if not isinstance(field_value, (tuple, list, np.ndarray)) or not 0 <= d.path[2] < len(field_value):
                    raise ValueError(f"{d.name}: path {d.path} is not an element of a vector field")
                leaf = field_value[d.path[2]]
                fields.setdefault(d.path[1], []).append(d)
            elif len(d.path) == 2:
                leaf = field_value
                fields[d.path[1]] = d
            else:
                raise ValueError(f"{d.name}: path must be (section, field) or (section, field, index), got {d.path}")
            kind = _kind(d, leaf)
            self._kinds[d.name] = kind
            values[d.name] = _from_field(d, kind, leaf)
        for fields in self._layout.values():
            for field, entry in fields.items():
                if isinstance(entry, list):
                    n = len(_resolve(cp, (entry[0].path[0], field), entry[0].name))
                    if sorted(d.path[2] for d in entry) != list(range(n)):
                        raise ValueError(f"parameters of {entry[0].path[0]}.{field} must cover its {n} elements once")
                    entry.sort(key=lambda d: d.path[2])
        for d in self._table:
            msg = self._check_value(d, values[d.name], values)
            if msg is not None:
                raise ValueError(f"base configuration {cp.source}: {msg}")
        self._start = dict(values)
        self._values = values
        self._lock = threading.Lock()
        self._cp_cache: tuple[dict, ControllerParams] = (values, cp)

    # -- lookup -----------------------------------------------------------------------
    @property
    def base(self) -> ControllerParams:
        """The configuration the store started from."""
        return self._base

    @property
    def count(self) -> int:
        """Number of parameters (``param_count``)."""
        return len(self._table)

    def names(self) -> list[str]:
        """All names in table order (the ``param_index`` order)."""
        return [d.name for d in self._table]

    def definition(self, name: str) -> ParamDef:
        return self._def(name)

    def index(self, name: str) -> int:
        """``param_index`` of ``name``; ``KeyError`` if unknown."""
        self._def(name)
        return self._index[name]

    def ptype(self, name: str) -> str:
        return self._def(name).ptype

    def get(self, name: str) -> float | int:
        """Current value; ``KeyError`` if unknown."""
        self._def(name)
        return self._values[name]

    def get_by_index(self, i: int) -> tuple[str, float | int]:
        """``(name, value)`` of ``param_index`` ``i``; ``IndexError`` outside ``[0, count)``."""
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < len(self._table):
            raise IndexError(f"param_index must be in [0, {len(self._table) - 1}], got {i!r}")
        name = self._table[int(i)].name
        return name, self._values[name]

    # -- changes ------------------------------------------------------------------------
    def check(self, name: str, value) -> str | None:
        """``None`` if :meth:`set` would accept ``value`` for ``name``, else why not (naming
        the parameter, the value and what is allowed)."""
        return self._candidate(name, value)[0]

    def set(self, name: str, value) -> tuple[bool, str | None]:
        """Store ``value`` if valid: ``(True, None)``; else ``(False, message)`` and the
        stored value is unchanged. A ``reboot_required`` parameter is stored (and saved by
        :func:`save_overlay`) but only takes effect at the next start."""
        with self._lock:
            msg, values, cp = self._candidate(name, value)
            if msg is not None:
                return False, msg
            self._values = values
            self._cp_cache = (values, cp)
            return True, None

    def controller_params(self) -> ControllerParams:
        """The base configuration with the current values (validated as the loaders do)."""
        values, cp = self._cp_cache
        if values is self._values:
            return cp
        return self._build(self._values)

    def changed_since_start(self) -> dict[str, float | int]:
        """Parameters whose value differs from the start, in table order."""
        values, start = self._values, self._start
        return {d.name: values[d.name] for d in self._table if values[d.name] != start[d.name]}

    def pending_reboot(self) -> list[str]:
        """Changed ``reboot_required`` parameters (their new value is not in effect yet)."""
        values, start = self._values, self._start
        return [d.name for d in self._table if d.reboot_required and values[d.name] != start[d.name]]

    # -- internals ----------------------------------------------------------------------
    def _def(self, name: str) -> ParamDef:
        try:
            return self._defs[name]
        except (KeyError, TypeError):
            raise KeyError(f"unknown parameter {name!r}") from None

    def _candidate(self, name: str, value) -> tuple[str | None, dict | None, ControllerParams | None]:
        d = self._defs.get(name) if isinstance(name, str) else None
        if d is None:
            return f"unknown parameter {name!r}", None, None
        v, msg = _coerce(d, value)
        if msg is not None:
            return msg, None, None
        values = dict(self._values)
        values[name] = v
        msg = self._check_value(d, v, values)
        if msg is not None:
            return msg, None, None
        # The loaders themselves have the last word, so no rule can be missed here.
        try:
            cp = self._build(values)
            controller_from_dict(controller_to_dict(cp), f"<parameter {name}>")
        except (ConfigError, ValueError) as e:
            return f"{name} = {fmt_value(v)} refused: {e}", None, None
        return None, values, cp

    def _check_value(self, d: ParamDef, v, values: Mapping[str, float | int]) -> str | None:
        msg = _check_bounds(d, v)
        if msg is not None:
            return msg
        get = values.__getitem__
        for names, rule in _CROSS_RULES:
            if d.name in names and all(n in values for n in names):
                msg = rule(get)
                if msg is not None:
                    return f"{d.name} = {fmt_value(v)} refused: {msg}"
        return None

    def _build(self, values: Mapping[str, float | int]) -> ControllerParams:
        base = self._base
        sections = {}
        for section, fields in self._layout.items():
            obj = getattr(base, section)
            changes = {}
            for field, entry in fields.items():
                if isinstance(entry, list):
                    elems = [_to_field(d, self._kinds[d.name], values[d.name]) for d in entry]
                    old = getattr(obj, field)
                    if isinstance(old, np.ndarray):
                        arr = np.array(elems, dtype=old.dtype)
                        arr.setflags(write=False)
                        changes[field] = arr
                    else:
                        changes[field] = type(old)(elems)
                else:
                    changes[field] = _to_field(entry, self._kinds[entry.name], values[entry.name])
            sections[section] = dataclasses.replace(obj, **changes)
        return dataclasses.replace(base, **sections)


def _resolve(cp, path: tuple, name: str):
    obj = cp
    for key in path:
        if not isinstance(key, str) or not dataclasses.is_dataclass(obj) or not hasattr(obj, key):
            raise ValueError(f"{name}: path {path} does not name a field of ControllerParams")
        obj = getattr(obj, key)
    return obj


def _kind(d: ParamDef, leaf) -> str:
    if d.enum is not None:
        if not isinstance(leaf, str):
            raise ValueError(f"{d.name}: an enum parameter needs a str field, got {leaf!r}")
        return "enum"
    if isinstance(leaf, (bool, np.bool_)):
        if d.ptype != "INT32":
            raise ValueError(f"{d.name}: a bool field must be INT32")
        return "bool"
    if isinstance(leaf, (int, np.integer)) and d.ptype == "INT32":
        return "int"
    if isinstance(leaf, (float, np.floating)) and d.ptype == "FLOAT":
        return "deg" if d.convert == "deg" else "float"
    raise ValueError(f"{d.name}: field value {leaf!r} does not fit ptype {d.ptype}")


def _from_field(d: ParamDef, kind: str, leaf) -> float | int:
    if kind == "enum":
        for k, v in d.enum.items():
            if v == leaf:
                return int(k)
        raise ValueError(f"{d.name}: {leaf!r} is not one of {', '.join(d.enum.values())}")
    if kind == "bool":
        return int(bool(leaf))
    if kind == "int":
        return int(leaf)
    if kind == "deg":
        return _deg_for(float(leaf))
    return float(leaf)


def _to_field(d: ParamDef, kind: str, v):
    if kind == "enum":
        return d.enum[int(v)]
    if kind == "bool":
        return bool(v)
    if kind == "int":
        return int(v)
    if kind == "deg":
        return math.radians(v)  # exactly as the loader (param_schema.read_section)
    return float(v)


def _coerce(d: ParamDef, value) -> tuple[float | int | None, str | None]:
    if isinstance(value, (bool, np.bool_)):
        value = int(value)
    if not isinstance(value, (int, float, np.integer, np.floating)):
        return None, f"{d.name} = {value!r} refused: must be a number (allowed {d.range_text()})"
    if d.ptype == "INT32":
        if isinstance(value, (float, np.floating)) and not math.isfinite(value):
            return None, f"{d.name} = {float(value)} refused: must be finite (allowed {d.range_text()})"
        i = _integral(value)
        if i is None:
            return None, f"{d.name} = {float(value)!r} refused: INT32, must be an integer (allowed {d.range_text()})"
        if not _INT32_MIN <= i <= _INT32_MAX:
            return None, f"{d.name} = {i} refused: outside the int32 range (allowed {d.range_text()})"
        return i, None
    v = float(value)
    if not math.isfinite(v):
        return None, f"{d.name} = {v} refused: must be finite (allowed {d.range_text()})"
    if abs(v) > _FLT_MAX:
        return None, f"{d.name} = {v!r} refused: exceeds the float32 range (allowed {d.range_text()})"
    return v, None


def _check_bounds(d: ParamDef, v) -> str | None:
    if d.enum is not None:
        if v not in d.enum:
            return f"{d.name} = {v} refused: must be one of {d.range_text()}"
        return None
    lo, hi = d.min, d.max
    bad = None
    if lo is not None and not (v > lo if d.min_exclusive else v >= lo):
        bad = f"must be {'>' if d.min_exclusive else '>='} {fmt_value(lo)}"
    elif hi is not None and not (v < hi if d.max_exclusive else v <= hi):
        bad = f"must be {'<' if d.max_exclusive else '<='} {fmt_value(hi)}"
    if bad is None:
        return None
    unit = f" {d.unit}" if d.unit else ""
    return f"{d.name} = {fmt_value(v)}{unit} refused: {bad} (allowed {d.range_text()})"


def _integral(value) -> int | None:
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    try:
        f = float(value)
    except (TypeError, ValueError):
        return None
    if not math.isfinite(f) or f != math.floor(f):
        return None
    return int(f)


def _deg_for(rad: float) -> float:
    """Degrees ``d`` with ``math.radians(d) == rad`` (so the YAML round trip is exact),
    preferring the shortest decimal."""
    d0 = math.degrees(rad)
    for cand in (float(f"{d0:.12g}"), d0):
        if math.radians(cand) == rad:
            return cand
    up = down = d0
    for _ in range(8):
        up, down = math.nextafter(up, math.inf), math.nextafter(down, -math.inf)
        for cand in (up, down):
            if math.radians(cand) == rad:
                return cand
    return d0


# ----------------------------------------------------------------------------------
# YAML
# ----------------------------------------------------------------------------------
def controller_to_dict(cp: ControllerParams) -> dict:
    """``cp`` as a ``controller.yaml``-shaped dict of plain YAML types (every section and
    field; ``position.tilt_max`` as ``tilt_max_deg``): ``controller_from_dict`` of it gives
    back ``cp`` field by field."""
    out: dict[str, dict] = {}
    for f in dataclasses.fields(cp):
        if f.name == "source":
            continue
        sec = getattr(cp, f.name)
        d = {}
        for sf in dataclasses.fields(sec):
            x = getattr(sec, sf.name)
            p = param(f.name, sf.name)
            d[p.yaml_key] = _deg_for(float(x)) if p.deg else _plain(x)
        out[f.name] = d
    return out


def _plain(x):
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x)
    if isinstance(x, str):
        return x
    if isinstance(x, np.ndarray):
        return [_plain(v) for v in x.tolist()]
    if isinstance(x, (tuple, list)):
        return [_plain(v) for v in x]
    raise TypeError(f"cannot write {type(x).__name__} {x!r} to YAML")


def save_overlay(store: ParamStore, path: str | Path) -> None:
    """Write the values that differ from ``store.base`` to ``path``, nested as in
    ``controller.yaml`` (vectors whole), after a header comment. Replaces the file
    atomically (a crash leaves the old or the new file, never half of one)."""
    path = Path(path)
    base = controller_to_dict(store.base)
    current = controller_to_dict(store.controller_params())
    diff = {}
    for section, fields in current.items():
        changed = {k: v for k, v in fields.items() if base[section].get(k) != v}
        if changed:
            diff[section] = changed
    header = [
        "# uam-fc parameter overlay: values changed through MAVLink parameters.",
        f"# Base: {store.base.source}. Only values that differ from it are listed (vectors whole);",
        "# load with uam_fc.gcs.params.load_overlay(base, path), which applies the base file's rules.",
    ]
    pending = store.pending_reboot()
    if pending:
        header.append(f"# Take effect at the next start: {', '.join(pending)}")
    text = "\n".join(header) + "\n"
    if diff:
        text += yaml.safe_dump(diff, sort_keys=False, default_flow_style=None)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def load_overlay(base: ControllerParams, path: str | Path) -> ControllerParams:
    """``base`` with the values of the overlay file at ``path`` (see :func:`save_overlay`),
    validated by the same loader rules; errors (``ConfigError``) name the overlay file and
    the key. An empty overlay gives ``base`` back (with a new ``source``)."""
    path = Path(path)
    data = load_yaml(path)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: <top>: must be a mapping, got {type(data).__name__}")
    merged = controller_to_dict(base)
    for section, values in data.items():
        if isinstance(values, dict) and isinstance(merged.get(section), dict):
            merged[section] = {**merged[section], **values}
        else:  # an unknown section or a non-mapping: the loader names it
            merged[section] = values
    cp = controller_from_dict(merged, str(path))
    return dataclasses.replace(cp, source=f"{base.source} + {path}")
