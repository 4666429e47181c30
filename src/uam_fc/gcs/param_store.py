"""The current MAVLink parameter values of a ground-station link, over a base configuration.

:class:`ParamStore` refuses what the loaders would refuse (ranges, types, and the rules that
tie fields together such as rates dividing ``inner_hz``), so
:meth:`ParamStore.controller_params` can never produce a configuration that fails to load.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..config import ConfigError
from ..control.param_schema import fmt_value
from ..control.params import ControllerParams, controller_from_dict
from .param_defs import CROSS_RULE_CHECKS, PARAM_TABLE, ParamDef
from .param_overlay import controller_to_dict, deg_for
from .param_wire import FLT_MAX, INT32_MAX, INT32_MIN, integral

__all__ = ["ParamStore"]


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
        for names, rule in CROSS_RULE_CHECKS:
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
        return deg_for(float(leaf))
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
        i = integral(value)
        if i is None:
            return None, f"{d.name} = {float(value)!r} refused: INT32, must be an integer (allowed {d.range_text()})"
        if not INT32_MIN <= i <= INT32_MAX:
            return None, f"{d.name} = {i} refused: outside the int32 range (allowed {d.range_text()})"
        return i, None
    v = float(value)
    if not math.isfinite(v):
        return None, f"{d.name} = {v} refused: must be finite (allowed {d.range_text()})"
    if abs(v) > FLT_MAX:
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
