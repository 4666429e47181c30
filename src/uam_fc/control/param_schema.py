"""What a parameter declaration is, and how the loader and the dataclasses use one.

A :class:`Param` is one field of one section of ``config/controller.yaml``: its default,
bounds, unit, description and, where it has one, its MAVLink name (PX4's
``*_params.yaml``/``module.yaml`` idea: one place, metadata with it). A cross-rule
(:class:`Order`, :class:`Divides`) ties two fields of a section together. The table
itself is :mod:`uam_fc.control.param_table`; from it

* :func:`declared` gives a section's frozen dataclass its field defaults (and checks that
  the class has exactly the declared fields, in the declared order);
* :func:`read_section` is the YAML loader of a section (bounds, then cross-rules, then
  unknown keys; errors are ``ConfigError`` naming the file and key path);
* :mod:`uam_fc.gcs.params` builds the MAVLink parameter table and its PARAM_SET rules;
* :mod:`uam_fc.params_doc` writes ``docs/parameters.md``.

Pure: no I/O. Values are in the units of ``controller.yaml`` (a ``deg`` parameter is in
degrees there and on MAVLink, in radians in its dataclass field).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "Param",
    "Order",
    "Divides",
    "Rule",
    "AXES",
    "declared",
    "read_section",
    "field_violation",
    "fmt_value",
    "interval_text",
]

#: Letters of the per-axis MAVLink names and the words of their descriptions.
AXES: dict[str, tuple[str, tuple[str, str, str]]] = {
    "RPY": ("RPY", ("roll", "pitch", "yaw")),
    "NED": ("XYZ", ("north", "east", "down")),
    "FRD": ("XYZ", ("forward", "right", "down")),
}


@dataclass(frozen=True, slots=True)
class Param:
    """One parameter: ``section.field`` of ``controller.yaml``.

    ``default``: a float, a bool, a str (one of ``choices``) or a tuple of floats (a
    vector; its length is the vector's). ``gt``/``ge``/``lt``/``le``: bounds (at most one
    lower and one upper; a vector's apply to each element and are lower bounds only).
    ``unit``, ``description``: for the documentation and ground stations.
    ``mavlink``: the MAVLink name, or for a vector the prefix its ``axes`` letters complete
    (``ATT_LAM_`` + ``R``); ``None`` with ``not_mavlink`` saying why. ``reboot``: a new
    value only takes effect at the next start. ``choices``: the values of a str
    parameter, in the order of their MAVLink ``INT32`` values. ``deg``: in degrees in
    ``controller.yaml`` (key ``<field>_deg``) and on MAVLink, radians in the field.
    ``array``: the dataclass holds the vector as a read-only ``numpy`` array, not a tuple.
    """

    section: str
    field: str
    default: Any
    unit: str = ""
    description: str = ""
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    mavlink: str | None = None
    axes: str | None = None
    reboot: bool = False
    choices: tuple[str, ...] | None = None
    deg: bool = False
    array: bool = False
    not_mavlink: str | None = None

    def __post_init__(self):
        where = f"{self.section}.{self.field}"
        if self.gt is not None and self.ge is not None or self.lt is not None and self.le is not None:
            raise ValueError(f"{where}: at most one lower and one upper bound")
        if (self.mavlink is None) == (self.not_mavlink is None):
            raise ValueError(f"{where}: give a MAVLink name or the reason it has none")
        if self.is_vector:
            if self.axes not in AXES or len(self.default) != 3:
                raise ValueError(f"{where}: a vector needs 3 elements and axes RPY, NED or FRD")
            if self.lt is not None or self.le is not None:
                raise ValueError(f"{where}: a vector takes lower bounds only")
        if self.choices is not None and self.default not in self.choices:
            raise ValueError(f"{where}: default {self.default!r} is not one of its choices")

    @property
    def is_vector(self) -> bool:
        return isinstance(self.default, tuple)

    @property
    def yaml_key(self) -> str:
        """Key in ``controller.yaml``."""
        return self.field + ("_deg" if self.deg else "")

    @property
    def lower(self) -> tuple[float | None, bool]:
        """``(bound, exclusive)`` of the lower bound."""
        return (self.gt, True) if self.gt is not None else (self.ge, False)

    @property
    def upper(self) -> tuple[float | None, bool]:
        """``(bound, exclusive)`` of the upper bound."""
        return (self.lt, True) if self.lt is not None else (self.le, False)

    def field_default(self):
        """The dataclass default: radians for a ``deg`` parameter, a read-only array for an
        ``array`` vector."""
        if self.deg:
            return math.radians(self.default)
        if self.array:
            a = np.array(self.default, dtype=float)
            a.setflags(write=False)
            return a
        return self.default

    def range_text(self) -> str:
        """The allowed interval, e.g. ``(0, 4000]``, or the choices."""
        if self.choices is not None:
            return ", ".join(self.choices)
        if isinstance(self.default, bool):
            return "true, false"
        return interval_text(*self.lower, *self.upper)


# ----------------------------------------------------------------------------------
# Cross-rules
# ----------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class _PairRule:
    """A named rule between the fields ``lo`` and ``hi`` of ``section``; the loader
    reports a violation at ``lo``."""

    name: str
    section: str
    lo: str
    hi: str

    @property
    def fields(self) -> tuple[str, str]:
        return (self.lo, self.hi)


@dataclass(frozen=True, slots=True)
class Order(_PairRule):
    """``lo < hi`` (``strict``) or ``lo <= hi``; per element for vectors."""

    strict: bool

    @property
    def op(self) -> str:
        return "<" if self.strict else "<="

    def holds(self, a: float, b: float) -> bool:
        return a < b if self.strict else a <= b

    def violation(self, a, b) -> str | None:
        """Why the values ``a`` (of ``lo``) and ``b`` (of ``hi``) break the rule, as the
        loader says it at ``lo``; ``None`` if they keep it."""
        if isinstance(a, (tuple, list, np.ndarray)):
            if all(self.holds(x, y) for x, y in zip(a, b)):
                return None
            return f"must be {self.op} {self.hi} per axis, got {self.lo}={list(a)}, {self.hi}={list(b)}"
        if self.holds(a, b):
            return None
        return f"must be {self.op} {b} ({self.hi}), got {a}"

    def wire_violation(self, lo_name: str, a, hi_name: str, b) -> str | None:
        """The same for one element, named by its MAVLink parameters."""
        if self.holds(a, b):
            return None
        return f"{lo_name} ({fmt_value(a)}) must be {self.op} {hi_name} ({fmt_value(b)})"

    def text(self) -> str:
        return f"`{self.lo}` {self.op} `{self.hi}`"


@dataclass(frozen=True, slots=True)
class Divides(_PairRule):
    """The rate ``lo`` is at most the rate ``hi`` and divides it by a whole number (to 1e-9
    relative)."""

    def _say(self, rate: float, base: float, above: str, fraction: str, **names) -> str | None:
        """``above`` if ``rate > base``, ``fraction`` if it does not divide ``base``, else
        ``None``; the templates are formatted with ``rate``, ``base`` and ``names``."""
        if rate > base:
            template = above
        else:
            ratio = base / rate
            if abs(ratio - round(ratio)) <= 1e-9:
                return None
            template = fraction
        return template.format(rate=rate, base=base, **names)

    def violation(self, rate: float, base: float) -> str | None:
        return self._say(
            rate,
            base,
            "must be <= {base} ({hi}), got {rate}",
            "must divide {hi} ({base:g}) by a whole number, got {rate:g}",
            hi=self.hi,
        )

    def wire_violation(self, lo_name: str, rate: float, hi_name: str, base: float) -> str | None:
        return self._say(
            rate,
            base,
            "{lo} ({r}) must be <= {hi} ({b})",
            "{lo} ({r}) must divide {hi} ({b}) by a whole number",
            lo=lo_name,
            hi=hi_name,
            r=fmt_value(rate),
            b=fmt_value(base),
        )

    def text(self) -> str:
        return f"`{self.lo}` <= `{self.hi}` and divides it by a whole number"


Rule = Order | Divides


def field_violation(rules: Iterable[Rule], section: str, get: Callable[[str], Any]) -> tuple[str, str] | None:
    """``(field, message)`` of the first rule of ``section`` the values ``get(field)``
    break, else ``None``."""
    for rule in rules:
        if rule.section == section:
            msg = rule.violation(get(rule.lo), get(rule.hi))
            if msg is not None:
                return rule.lo, msg
    return None


# ----------------------------------------------------------------------------------
# Dataclasses and the loader
# ----------------------------------------------------------------------------------
def declared(params: Iterable[Param], section: str):
    """Class decorator, placed under ``@dataclass``: sets the default of each field of
    ``section`` from its declaration, and refuses a class whose annotated fields are not
    exactly the declared ones in the declared order."""
    mine = [p for p in params if p.section == section]

    def apply(cls):
        names = list(cls.__dict__.get("__annotations__", {}))
        if names != [p.field for p in mine]:
            raise TypeError(
                f"{cls.__name__} fields {names} differ from the declared {section} fields {[p.field for p in mine]}"
            )
        for p in mine:
            if p.array:
                setattr(cls, p.field, dataclasses.field(default_factory=p.field_default))
            else:
                setattr(cls, p.field, p.field_default())
        return cls

    return apply


def read_section(reader, params: Iterable[Param], rules: Iterable[Rule], section: str, cls, **defaults):
    """``cls`` read from a :class:`uam_fc.config.Reader` of ``section``: each declared key
    (optional; its declared default, or ``defaults[field]`` when given and not ``None``)
    with its bounds, then the section's cross-rules, then unknown keys."""
    values: dict[str, Any] = {}
    for p in params:
        if p.section != section:
            continue
        default = defaults.get(p.field)
        default = p.default if default is None else default
        key = p.yaml_key
        if p.is_vector:
            v = reader.vector(key, len(p.default), list(default), gt=p.gt, ge=p.ge)
            values[p.field] = v if p.array else tuple(v.tolist())
        elif isinstance(p.default, bool):
            values[p.field] = reader.bool(key, default)
        elif p.choices is not None:
            values[p.field] = reader.str(key, default, choices=tuple(sorted(p.choices)))
        else:
            v = reader.float(key, float(default), gt=p.gt, ge=p.ge, lt=p.lt, le=p.le)
            values[p.field] = math.radians(v) if p.deg else v
    broken = field_violation(rules, section, values.__getitem__)
    if broken is not None:
        reader.fail(broken[1], broken[0])
    reader.done()
    return cls(**values)


# ----------------------------------------------------------------------------------
# Text
# ----------------------------------------------------------------------------------
def fmt_value(v) -> str:
    """A value in a message or a table: integers as such, floats to 10 significant digits."""
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(int(v))
    return f"{float(v):.10g}"


def interval_text(lo: float | None, lo_exclusive: bool, hi: float | None, hi_exclusive: bool) -> str:
    """``[0, 1]``, ``(0, +inf)``, ... (an unbounded side is open)."""
    lb = "(" if lo is None or lo_exclusive else "["
    rb = ")" if hi is None or hi_exclusive else "]"
    return f"{lb}{'-inf' if lo is None else fmt_value(lo)}, {'+inf' if hi is None else fmt_value(hi)}{rb}"
