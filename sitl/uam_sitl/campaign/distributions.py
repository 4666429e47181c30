"""Distributions of a campaign's ``vary:`` values, and key paths into a run's documents.

A value in a campaign file is either a constant or one distribution written as a one-key
mapping::

    {uniform: [a, b]}       a + (b - a) U(0, 1)
    {normal: [mu, sigma]}   mu + sigma N(0, 1)
    {loguniform: [a, b]}    exp(uniform(log a, log b)), 0 < a < b
    {integers: [a, b]}      an integer in a..b, both included
    {choice: [v1, v2, ...]} one of the values, each equally likely
    {grid: [v1, v2, ...]}   every value in turn: the grid is crossed with the random draws

:func:`parse_value` validates one at load (a :class:`~uam_fc.config.ConfigError` naming the
file and key); :meth:`Dist.sample` draws it from a ``numpy.random.Generator``. Draws are
plain Python numbers (or the choice's own value), so they serialise to YAML and JSON
unchanged.

Key paths (``world.disturbances[0].torque_ned[1]``, ``controller.position.k_p``) address one
value in the run's documents (:func:`parse_key_path`, :func:`set_path`, :func:`get_path`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from uam_fc.config import ConfigError

__all__ = ["Dist", "Const", "KINDS", "parse_value", "parse_key_path", "set_path", "get_path", "ROOTS"]

KINDS = ("uniform", "normal", "loguniform", "integers", "choice", "grid")
#: The documents a key path may start in: the mission file's two sections and the
#: controller file.
ROOTS = ("mission", "world", "controller")


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@dataclass(frozen=True)
class Const:
    """A fixed value (any YAML value that is not a distribution)."""

    value: Any
    kind: str = "const"

    def sample(self, rng: np.random.Generator) -> Any:
        return self.value

    @property
    def random(self) -> bool:
        return False


@dataclass(frozen=True)
class Dist:
    """One distribution (see the module doc). ``args``: its two parameters, or its values
    for ``choice`` and ``grid``."""

    kind: str
    args: tuple

    @property
    def random(self) -> bool:
        return self.kind != "grid"

    def sample(self, rng: np.random.Generator) -> Any:
        """One draw; ``grid`` values are not drawn (the campaign enumerates them)."""
        a = self.args
        if self.kind == "uniform":
            return float(a[0] + (a[1] - a[0]) * rng.random())
        if self.kind == "normal":
            return float(a[0] + a[1] * rng.standard_normal())
        if self.kind == "loguniform":
            return float(math.exp(math.log(a[0]) + (math.log(a[1]) - math.log(a[0])) * rng.random()))
        if self.kind == "integers":
            return int(rng.integers(a[0], a[1], endpoint=True))
        if self.kind == "choice":
            return a[int(rng.integers(0, len(a)))]
        raise ValueError(f"{self.kind} values are enumerated, not drawn")


def parse_value(value: Any, source: str, key: str) -> Const | Dist:
    """A constant, or the distribution ``value`` describes; ``source: key:`` in every message."""

    def fail(msg: str):
        raise ConfigError(f"{source}: {key}: {msg}")

    if not (isinstance(value, dict) and len(value) == 1 and next(iter(value)) in KINDS):
        if isinstance(value, dict) and len(value) == 1 and str(next(iter(value))).lower() in KINDS:
            fail(f"distribution names are lower case: {', '.join(KINDS)}")
        return Const(value)
    kind, args = next(iter(value.items()))
    if not isinstance(args, list) or not args:
        fail(f"{{{kind}: ...}} takes a list, got {args!r}")
    if kind in ("choice", "grid"):
        return Dist(kind, tuple(args))
    if len(args) != 2 or not all(_is_number(v) for v in args):
        fail(f"{{{kind}: [a, b]}} takes two finite numbers, got {args!r}")
    a, b = float(args[0]), float(args[1])
    if kind == "uniform" and not a <= b:
        fail(f"uniform: needs a <= b, got {args!r}")
    if kind == "normal" and not b >= 0.0:
        fail(f"normal: the standard deviation must be >= 0, got {b}")
    if kind == "loguniform" and not 0.0 < a <= b:
        fail(f"loguniform: needs 0 < a <= b, got {args!r}")
    if kind == "integers":
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in args) or not a <= b:
            fail(f"integers: needs two integers a <= b, got {args!r}")
        return Dist(kind, (int(args[0]), int(args[1])))
    return Dist(kind, (a, b))


_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")


def parse_key_path(text: Any, source: str, key: str) -> tuple:
    """``"world.disturbances[0].torque_ned[1]"`` -> ``("world", "disturbances", 0,
    "torque_ned", 1)``; the first part must be one of :data:`ROOTS`."""
    if not isinstance(text, str) or not text:
        raise ConfigError(f"{source}: {key}: a key path must be a string such as world.wind.gust_std")
    parts: list = []
    for piece in text.split("."):
        m = _TOKEN.fullmatch(piece)
        if m is None:
            raise ConfigError(
                f"{source}: {key}: bad key path {text!r} at {piece!r} (names separated by '.', list indices as [i])"
            )
        parts.append(m.group(1))
        parts.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    if parts[0] not in ROOTS:
        raise ConfigError(f"{source}: {key}: a key path starts with {', '.join(ROOTS)}; got {text!r}")
    return tuple(parts)


def format_key_path(parts: tuple) -> str:
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


def get_path(doc: dict, parts: tuple) -> Any:
    """The value at ``parts`` in ``doc``; KeyError/IndexError when it is not there."""
    node = doc
    for p in parts:
        node = node[p]
    return node


def set_path(doc: dict, parts: tuple, value: Any) -> None:
    """Set the value at ``parts``, creating missing mappings on the way. A list index must
    exist already (a list is not grown: ``disturbances[3]`` of a two-entry list is an
    error, so a typo cannot add a silent default entry)."""
    node = doc
    for i, p in enumerate(parts[:-1]):
        nxt = parts[i + 1]
        if isinstance(p, int):
            if not isinstance(node, list) or p >= len(node):
                raise KeyError(f"{format_key_path(parts[: i + 1])}: no such list entry")
            node = node[p]
            continue
        if not isinstance(node, dict):
            raise KeyError(f"{format_key_path(parts[: i + 1])}: not a mapping")
        if p not in node or node[p] is None:
            if isinstance(nxt, int):
                raise KeyError(f"{format_key_path(parts[: i + 1])}: no such list")
            node[p] = {}
        node = node[p]
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            raise KeyError(f"{format_key_path(parts)}: no such list entry")
    elif not isinstance(node, dict):
        raise KeyError(f"{format_key_path(parts[:-1])}: not a mapping")
    node[last] = value
