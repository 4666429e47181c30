"""The parameter language of the generators: what ``vary.<name>.<param>`` may be.

A generator declares each parameter as a :class:`_Spec` (kind, default, range); :class:`_Params`
validates a campaign's mapping against them at load (a :class:`~uam_fc.config.ConfigError`
``"<file>: vary.<name>.<param>: <what>"``) and draws their values per run, raising
:class:`_Infeasible` for a draw outside the range (the generator then draws again) and
:class:`ScenarioError` when no draw is feasible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from uam_fc.config import ConfigError

from ..distributions import Const, Dist, parse_value

__all__ = ["ScenarioError"]


class ScenarioError(ValueError):
    """No feasible scenario in :data:`~.base.MAX_ATTEMPTS` draws of one generator for one run."""


class _Infeasible(Exception):
    """One draw was infeasible: draw again (internal)."""


_REQUIRED = object()


@dataclass(frozen=True)
class _Spec:
    """One generator parameter. ``kind``: ``number`` (float), ``int``, ``vec3`` (3
    numbers, each a value or a distribution), ``enum`` (a string of ``choices``), ``axis``
    (``random`` or a fixed non-zero 3-vector), ``any`` (passed through unvalidated).
    ``lo``/``hi`` bound numbers (``lo_open``/``hi_open``: strict); ``nullable``: null allowed."""

    kind: str = "number"
    default: Any = _REQUIRED
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    nullable: bool = False
    choices: tuple = ()
    scalar_or_vec3: bool = False  # number kind that may also be given as a list of 3

    def in_range(self, v: float) -> bool:
        if not math.isfinite(v):
            return False
        if v < self.lo or (self.lo_open and v == self.lo):
            return False
        return not (v > self.hi or (self.hi_open and v == self.hi))

    def range_text(self) -> str:
        lo = "" if self.lo == -math.inf else f"{'>' if self.lo_open else '>='} {self.lo:g}"
        hi = "" if self.hi == math.inf else f"{'<' if self.hi_open else '<='} {self.hi:g}"
        return " and ".join(p for p in (lo, hi) if p) or "finite"


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class _Params:
    """The validated parameters of one generator: ``values[name]`` is a :class:`Const`, a
    :class:`Dist`, or for ``vec3`` a tuple of three of them."""

    def __init__(self, specs: dict[str, _Spec], params: Any, source: str, key: str, extra: tuple = ()):
        self.source, self.key, self.specs = source, key, specs
        if params is None:
            params = {}
        if not isinstance(params, dict):
            raise ConfigError(f"{source}: {key}: must be a mapping of parameters, got {type(params).__name__}")
        unknown = sorted(str(k) for k in params if k not in specs)
        if unknown:
            raise ConfigError(
                f"{source}: {key}: unknown parameter(s): {', '.join(unknown)} (known: {', '.join((*specs, *extra))})"
            )
        self.given = tuple(k for k in specs if k in params)
        self.values: dict[str, Any] = {}
        for name, spec in specs.items():
            if name in params:
                self.values[name] = self._parse(name, spec, params[name])
            elif spec.default is _REQUIRED:
                raise ConfigError(f"{source}: {key}.{name}: missing parameter")
            elif spec.default is not None or spec.nullable:
                self.values[name] = self._parse(name, spec, spec.default) if spec.default is not None else Const(None)

    def fail(self, name: str, msg: str):
        raise ConfigError(f"{self.source}: {self.key}.{name}: {msg}")

    def _parse(self, name: str, spec: _Spec, value: Any):
        if spec.kind == "vec3" or (spec.scalar_or_vec3 and isinstance(value, list)):
            if not isinstance(value, list) or len(value) != 3:
                self.fail(name, f"must be a list of 3 values or distributions, got {value!r}")
            item = _Spec("number", lo=spec.lo, hi=spec.hi, lo_open=spec.lo_open, hi_open=spec.hi_open)
            return tuple(self._parse_one(f"{name}[{i}]", item, v) for i, v in enumerate(value))
        if spec.kind == "axis":
            if value == "random":
                return Const("random")
            v = self._fixed_vector(name, value)
            return Const(v)
        return self._parse_one(name, spec, value)

    def _fixed_vector(self, name: str, value: Any) -> list:
        if not (isinstance(value, list) and len(value) == 3 and all(_is_num(x) and math.isfinite(x) for x in value)):
            self.fail(name, f"must be random or a fixed vector of 3 numbers, got {value!r}")
        if not math.hypot(*value) > 1e-9:
            self.fail(name, f"must be a non-zero vector, got {value!r}")
        return [float(x) for x in value]

    def _parse_one(self, name: str, spec: _Spec, value: Any):
        d = parse_value(value, self.source, f"{self.key}.{name}")
        if isinstance(d, Dist) and d.kind == "grid":
            self.fail(
                name,
                "{grid: ...} is not allowed inside a generator; put the grid directly under vary: "
                "(a key path) or draw the parameter",
            )
        if spec.kind == "any":
            return d
        if isinstance(d, Const):
            self._check_const(name, spec, d.value)
            return d
        if d.kind == "choice":
            for v in d.args:
                self._check_const(name, spec, v)
            return d
        if spec.kind == "enum":
            self.fail(name, f"must be one of {', '.join(spec.choices)} or {{choice: [...]}} of them, got {value!r}")
        if spec.kind == "int" and d.kind != "integers":
            self.fail(name, f"must be an integer or {{integers: [a, b]}} / {{choice: [...]}}, got {value!r}")
        if d.kind in ("uniform", "loguniform", "integers"):
            for v in d.args:  # the support's ends: a draw at an open end is redrawn
                if not (spec.lo <= v <= spec.hi):
                    self.fail(name, f"{{{d.kind}: {list(d.args)}}} reaches outside the range ({spec.range_text()})")
        # normal: unbounded; draws outside the range are redrawn (then ScenarioError)
        return d

    def _check_const(self, name: str, spec: _Spec, v: Any) -> None:
        if v is None:
            if not spec.nullable:
                self.fail(name, "must not be null")
            return
        if spec.kind == "enum":
            if v not in spec.choices:
                self.fail(name, f"must be one of {', '.join(spec.choices)}, got {v!r}")
            return
        if spec.kind == "int":
            if isinstance(v, bool) or not isinstance(v, int):
                self.fail(name, f"must be an integer, got {v!r}")
        elif not _is_num(v):
            self.fail(name, f"must be a number, got {v!r}")
        if not spec.in_range(float(v)):
            self.fail(name, f"must be {spec.range_text()}, got {v!r}")

    # -- drawing -------------------------------------------------------------------
    def has(self, name: str) -> bool:
        return name in self.values

    def draw(self, name: str, rng: np.random.Generator) -> Any:
        """One draw of ``name`` (a list of 3 for a vec3); :class:`_Infeasible` when it falls
        outside the parameter's range (an unbounded distribution)."""
        spec, v = self.specs[name], self.values[name]
        if isinstance(v, tuple):
            item = _Spec("number", lo=spec.lo, hi=spec.hi, lo_open=spec.lo_open, hi_open=spec.hi_open)
            return [self._checked(f"{name}[{i}]", item, x.sample(rng)) for i, x in enumerate(v)]
        return self._checked(name, spec, v.sample(rng))

    def _checked(self, name: str, spec: _Spec, x: Any) -> Any:
        if spec.kind in ("any", "enum", "axis") or x is None:
            return x
        if not spec.in_range(float(x)):
            raise _Infeasible(f"{name} = {x!r} drawn outside its range ({spec.range_text()})")
        return int(x) if spec.kind == "int" else float(x)
