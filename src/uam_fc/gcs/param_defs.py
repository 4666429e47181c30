"""The MAVLink parameter table: one :class:`ParamDef` per value the ground station may set.

Built from the declarations of :mod:`uam_fc.control.param_table` (which also give the
dataclass defaults and the loader's bounds, so the three cannot drift apart): a vector
becomes one parameter per element, a boolean or an enum an ``INT32``. The table's cross
rules (:data:`CROSS_RULE_CHECKS`) are the loader's rules between fields, phrased on
parameter names.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

from ..control.param_schema import AXES, Param, Rule, interval_text
from ..control.param_table import CROSS_RULES, PARAMS
from .param_wire import MAV_PARAM_TYPE

__all__ = ["ParamDef", "PARAM_TABLE", "SKIPPED_FIELDS", "CROSS_RULE_CHECKS"]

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
        return (
            ParamDef(
                p.mavlink,
                "INT32",
                (p.section, p.field),
                min=0,
                max=1,
                description=p.description + " (0 off, 1 on)",
                reboot_required=p.reboot,
            ),
        )
    if p.choices is not None:
        return (
            ParamDef(
                p.mavlink,
                "INT32",
                (p.section, p.field),
                min=0,
                max=len(p.choices) - 1,
                description=p.description,
                reboot_required=p.reboot,
                enum=dict(enumerate(p.choices)),
            ),
        )
    if p.is_vector:
        letters, words = AXES[p.axes]
        return tuple(
            ParamDef(p.mavlink + c, "FLOAT", (p.section, p.field, i), description=f"{p.description}, {w}", **common)
            for i, (c, w) in enumerate(zip(letters, words))
        )
    return (
        ParamDef(
            p.mavlink,
            "FLOAT",
            (p.section, p.field),
            description=p.description,
            convert="deg" if p.deg else None,
            **common,
        ),
    )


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


#: Rules tying parameters together, as the loaders check them: (names, check(get) -> message).
CROSS_RULE_CHECKS = _wire_rules()
