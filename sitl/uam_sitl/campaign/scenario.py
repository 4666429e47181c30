"""The scenario of one run: the campaign's draws applied to its mission, world and controller.

:func:`build_tasks` turns a :class:`~.spec.CampaignSpec` into one :class:`RunTask` per run
id, each holding the complete documents the run flies (the mission file's ``mission:`` and
``world:`` sections and the controller file), so a worker anywhere needs nothing but the
task. Everything here is pure and deterministic: the same campaign file gives the same
tasks on any machine.

Draws: every ``vary:`` key and every generator has its own random stream,
``numpy.random.default_rng(SeedSequence([seed, index, crc32(name)]))``, so run ``index`` of a
campaign draws the same values whatever else the campaign varies, on every grid point and
in every variant (paired comparisons), and adding a key does not change the others'
draws. The plant seed of draw ``index`` is ``seed + index`` (report seeds from 10000 on).

Order: generators (in :data:`~.generators.ORDER`), then ``vary:`` key paths, then the grid
point's values, then the variant's ``set:`` values; a later one wins on the same key.
"""

from __future__ import annotations

import copy
import hashlib
import json
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uam_fc.config import ConfigError, default_vehicle_path, load_vehicle, load_yaml
from uam_fc.control.params import controller_document, controller_from_dict, default_controller_path
from uam_fc.mission import mission_from_dict

from ..world import world_from_document
from .distributions import set_path
from .generators import GenContext, ScenarioError
from .spec import CampaignSpec, Variant

__all__ = ["RunTask", "build_tasks", "base_documents", "rng_for"]


@dataclass(frozen=True)
class RunTask:
    """Everything one run needs. ``mission_doc``: ``{"mission": ..., "world": ...}`` with
    absolute file paths; ``controller_doc``: the controller file's mapping."""

    run: int
    index: int
    grid: int
    variant: str
    seed: int
    mission_doc: dict
    controller_doc: dict
    ablation: str | None
    transport: str
    engine: str
    time_limit_s: float
    sampled: dict  # "vary.<name>" -> drawn value
    scenario_sha: str
    out_dir: str | None = None  # keep the run's outputs here (None: a temporary folder)
    figures: bool = False
    campaign: str = ""
    meta: dict = field(default_factory=dict)


def rng_for(seed: int, index: int, name: str) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index), zlib.crc32(name.encode())]))


def _absolute(value: Any, base_dir: Path) -> Any:
    if isinstance(value, str) and not Path(value).is_absolute():
        return str((base_dir / value).resolve())
    return value


def base_documents(spec: CampaignSpec, variant: Variant) -> tuple[dict, dict, Path]:
    """The variant's mission document (plant overlay merged into ``world:`` at its top
    level, file paths made absolute) and controller document, before any draw."""
    base = variant.base or spec.base
    data = load_yaml(base)
    if not isinstance(data, dict):
        raise ConfigError(f"{base}: must be a mapping with mission: and world:")
    doc = {"mission": copy.deepcopy(data.get("mission")), "world": copy.deepcopy(data.get("world") or {})}
    if isinstance(doc["mission"], dict) and "vehicle" in doc["mission"]:
        doc["mission"]["vehicle"] = _absolute(doc["mission"]["vehicle"], base.parent)
    if isinstance(doc["world"], dict) and "vehicle" in doc["world"]:
        doc["world"]["vehicle"] = _absolute(doc["world"]["vehicle"], base.parent)
    plant = variant.plant or spec.plant
    if plant is not None:
        over = load_yaml(plant)
        world = over.get("world") if isinstance(over, dict) else None
        if not isinstance(world, dict) or set(over) != {"world"}:
            raise ConfigError(f"{plant}: a plant overlay holds only a world: mapping")
        for k, v in copy.deepcopy(world).items():
            doc["world"][k] = _absolute(v, plant.parent) if k == "vehicle" else v
    cpath = variant.controller or spec.controller or default_controller_path()
    overlays = tuple(spec.controller_overlays) + tuple(variant.controller_overlays)
    if overlays:  # merged (each checked on its own, then whole) before any set: or draw
        cdoc = copy.deepcopy(controller_document(cpath, overlays)[0])
    else:
        cdoc = load_yaml(cpath) or {}
    if not isinstance(cdoc, dict):
        raise ConfigError(f"{cpath}: must be a mapping")
    return doc, cdoc, base


def _sha(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


def _plain(v: Any) -> Any:
    """A drawn value as plain YAML/JSON data (numpy scalars to Python)."""
    if isinstance(v, np.generic):
        return v.item()
    return v


def build_tasks(spec: CampaignSpec, runs=None, *, validate: bool = True) -> list[RunTask]:
    """The tasks of ``runs`` (run ids; all by default). With ``validate`` every run's
    documents are checked as the run will load them; the first bad one raises a
    ConfigError naming the run, its draws and the key."""
    runs = range(spec.n_total) if runs is None else runs
    cache: dict[int, tuple] = {}
    tasks = []
    for run in runs:
        v, g, i = spec.locate(run)
        variant = spec.variants[v]
        if v not in cache:
            doc0, cdoc0, base = base_documents(spec, variant)
            vehicle_file = (doc0.get("mission") or {}).get("vehicle") or default_vehicle_path()
            cache[v] = (doc0, cdoc0, base, GenContext(vehicle=load_vehicle(vehicle_file), source=str(spec.file)))
        doc0, cdoc0, base, ctx = cache[v]
        doc = copy.deepcopy(doc0)
        doc["controller"] = copy.deepcopy(cdoc0)
        sampled: dict[str, Any] = {}
        seed = spec.seed + i
        try:
            for name, gen in spec.generators:
                for k, val in gen.apply(rng_for(spec.seed, i, name), doc, ctx).items():
                    sampled[f"vary.{name}.{k}"] = _plain(val)
            for key in spec.vary:
                val = _plain(key.value.sample(rng_for(spec.seed, i, key.text)))
                set_path(doc, key.parts, val)
                if key.value.random:
                    sampled[f"vary.{key.text}"] = val
            for key, val in spec.grid_values(g):
                set_path(doc, key.parts, _plain(val))
                sampled[f"vary.{key.text}"] = _plain(val)
            for _text, parts, val in variant.sets:
                set_path(doc, parts, copy.deepcopy(val))
        except (KeyError, ScenarioError) as exc:
            raise ConfigError(f"{spec.file}: run {run} (draw {i}): {exc}") from None
        if isinstance(doc["world"], dict):
            doc["world"]["seed"] = seed
        cdoc = doc.pop("controller")
        mission_doc = {"mission": doc["mission"], "world": doc["world"]}
        ablation = variant.ablation or spec.ablation
        transport = variant.transport or spec.transport
        if validate:
            where = f"{spec.file} run {run}"
            try:
                mission_from_dict(copy.deepcopy(mission_doc), where, base.parent)
                world_from_document(copy.deepcopy(mission_doc), where)
                controller_from_dict(copy.deepcopy(cdoc), where + " (controller)")
            except ConfigError as exc:
                raise ConfigError(f"{exc}; draws: {json.dumps(sampled, default=str)}") from None
        key = {
            "mission": mission_doc,
            "controller": cdoc,
            "ablation": ablation,
            "transport": transport,
            "engine": spec.engine,
            "seed": seed,
        }
        tasks.append(
            RunTask(
                run=run,
                index=i,
                grid=g,
                variant=variant.name,
                seed=seed,
                mission_doc=mission_doc,
                controller_doc=cdoc,
                ablation=ablation,
                transport=transport,
                engine=spec.engine,
                time_limit_s=spec.time_limit_s,
                sampled=sampled,
                scenario_sha=_sha(key),
                campaign=spec.name,
            )
        )
    return tasks
