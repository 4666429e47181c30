"""The redraw base class of the generators and what a generator may know besides the documents.

:meth:`Generator.apply` draws, throws away an infeasible draw and draws again from the same
stream (at most :data:`MAX_ATTEMPTS` times, then :class:`~.params.ScenarioError`), and
changes the run's documents only on success. The helpers at the end turn YAML data into
numbers and arrays and back.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from uam_fc.config import ConfigError, VehicleParams

from .params import ScenarioError, _Infeasible, _Params, _Spec

__all__ = ["GenContext", "Generator", "MAX_ATTEMPTS"]

#: Draws of one generator per run before :class:`ScenarioError`.
MAX_ATTEMPTS = 100


@dataclass(frozen=True)
class GenContext:
    """What a generator may know besides the documents: ``vehicle``, the controller's vehicle
    (the mission's vehicle file), and ``source``, the campaign file (for messages)."""

    vehicle: VehicleParams
    source: str


class Generator:
    """A derived generator: validated parameters at load, a consistent draw per run.

    ``params``: the mapping under ``vary.<name>``; ``source``: the campaign file; ``key``:
    ``"vary.<name>"`` for messages. Subclasses declare ``SPECS`` and implement ``_draw``.
    """

    name: ClassVar[str]
    SPECS: ClassVar[dict[str, _Spec]]
    EXTRA: ClassVar[tuple] = ()  # parameters a subclass reads itself

    def __init__(self, params: Any, source: str, key: str):
        self.source, self.key = source, key
        self.p = _Params(self.SPECS, params, source, key, self.EXTRA)
        self._check()

    def _check(self) -> None:
        """Cross-parameter checks at load (override)."""

    def fail(self, msg: str, param: str | None = None):
        where = self.key if param is None else f"{self.key}.{param}"
        raise ConfigError(f"{self.source}: {where}: {msg}")

    def apply(self, rng: np.random.Generator, doc: dict, ctx: GenContext) -> dict[str, Any]:
        """Draw, mutate ``doc`` consistently, return the drawn values by short name.

        Deterministic for a given ``rng`` state. An infeasible draw is thrown away and drawn
        again from ``rng`` (at most :data:`MAX_ATTEMPTS` times, then :class:`ScenarioError`);
        ``doc`` changes only on success. A base document the generator cannot work on (no
        ``ee_path`` step for ``surface``, ...) raises :class:`~uam_fc.config.ConfigError`.
        """
        last = None
        for _ in range(MAX_ATTEMPTS):
            trial = copy.deepcopy(doc)
            try:
                drawn = self._draw(rng, trial, ctx)
            except _Infeasible as exc:
                last = exc
                continue
            for k in list(doc):
                if k not in trial:
                    del doc[k]
            doc.update(trial)
            return drawn
        raise ScenarioError(
            f"{self.source}: {self.key}: no feasible scenario in {MAX_ATTEMPTS} draws; the last: {last}"
        )

    def _draw(self, rng: np.random.Generator, doc: dict, ctx: GenContext) -> dict[str, Any]:
        raise NotImplementedError

    # -- helpers -------------------------------------------------------------------
    def _world(self, doc: dict) -> dict:
        w = doc.get("world")
        if w is None:
            w = doc["world"] = {}
        if not isinstance(w, dict):
            self.fail(f"the run's world: must be a mapping, got {type(w).__name__}")
        return w

    def _world_section(self, doc: dict, key: str) -> tuple[dict, dict]:
        """The run's ``world:`` and a copy of its mapping ``key`` (empty when absent), to
        write back once the draw succeeded."""
        world = self._world(doc)
        sec = world.get(key)
        return world, dict(sec) if isinstance(sec, dict) else {}

    def _steps(self, doc: dict) -> list:
        m = doc.get("mission")
        steps = m.get("steps") if isinstance(m, dict) else None
        if not isinstance(steps, list):
            self.fail("the base mission has no mission.steps list")
        return steps


def _num(x: Any) -> float:
    return float(x)


def _vec(x: Any) -> np.ndarray:
    return np.asarray([float(v) for v in x], dtype=float)


def _list(v: np.ndarray) -> list:
    return [float(x) + 0.0 for x in v]
