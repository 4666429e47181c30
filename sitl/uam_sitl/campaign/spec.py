"""A campaign file, loaded once into a frozen :class:`CampaignSpec` and validated at load.

Format: ``docs/campaigns.md``. Every error is a :class:`~uam_fc.config.ConfigError` naming
the campaign file and the key path (``campaigns/x.yaml: vary.world.wind.gust_std: ...``).
Files a campaign names (``base``, ``plant``, ``controller``, a variant's) are relative to the
campaign file. The generators' parameters are checked here too; whether a drawn scenario is
a valid mission is checked when the run's documents are built (:mod:`.scenario`), and a bad
one fails at load of the whole campaign, before anything flies.
"""

from __future__ import annotations

import hashlib
import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uam_fc.config import ConfigError, Reader, load_yaml
from uam_fc.control.ablation import ABLATIONS as PRESETS

from .distributions import Const, Dist, format_key_path, parse_key_path, parse_value
from .generators import GENERATORS, ORDER
from .summary import parse_criterion

__all__ = ["CampaignSpec", "Variant", "VaryKey", "load_campaign", "parse_keep", "TRANSPORTS", "DEFAULT_TIME_LIMIT_S"]

TRANSPORTS = ("inproc", "mavlink")
DEFAULT_TIME_LIMIT_S = 600.0


@dataclass(frozen=True)
class VaryKey:
    """One ``vary:`` key path and its value (a constant, a distribution or a grid)."""

    text: str
    parts: tuple
    value: Const | Dist


@dataclass(frozen=True)
class Variant:
    """One cell of the ``matrix:`` (axis values crossed); ``name`` is the axis values joined
    with ``/`` ("" without a matrix). ``None`` fields keep the campaign's own setting."""

    name: str
    base: Path | None = None
    plant: Path | None = None
    controller: Path | None = None
    ablation: str | None = None
    transport: str | None = None
    sets: tuple = ()  # ((text, parts, value), ...)
    controller_overlays: tuple = ()  # partial controller files merged after the campaign's


@dataclass(frozen=True)
class CampaignSpec:
    file: Path
    text_sha: str
    name: str
    description: str
    base: Path
    runs: int
    seed: int
    transport: str
    engine: str
    controller: Path | None
    plant: Path | None
    ablation: str | None
    time_limit_s: float
    rank_by: str | None
    keep: tuple  # ("worst", K) | ("all", 0) | ("none", 0)
    vary: tuple  # VaryKey, random or constant
    grid: tuple  # VaryKey whose value is a grid
    generators: tuple  # (name, Generator) in application order
    variants: tuple  # Variant, at least one
    criteria: tuple  # Criterion
    controller_overlays: tuple = ()  # partial controller files merged over the controller file, in order

    @property
    def n_grid(self) -> int:
        n = 1
        for g in self.grid:
            n *= len(g.value.args)
        return n

    @property
    def n_total(self) -> int:
        return len(self.variants) * self.n_grid * self.runs

    def locate(self, run: int) -> tuple[int, int, int]:
        """``(variant, grid point, draw index)`` of a run id: runs are numbered variant by
        variant, grid point by grid point, draw by draw."""
        if not 0 <= run < self.n_total:
            raise IndexError(f"run {run} is not in 0..{self.n_total - 1}")
        v, rest = divmod(run, self.n_grid * self.runs)
        g, i = divmod(rest, self.runs)
        return v, g, i

    def grid_values(self, g: int) -> list[tuple[VaryKey, Any]]:
        """The grid keys' values at grid point ``g`` (the last key varies fastest)."""
        sizes = [len(k.value.args) for k in self.grid]
        point = list(itertools.product(*(range(n) for n in sizes)))[g] if sizes else ()
        return [(k, k.value.args[j]) for k, j in zip(self.grid, point)]


def _overlays(r: Reader, base_dir: Path) -> tuple:
    """``controller_overlays``: a list of partial controller files (relative to the campaign
    file), merged in order over the controller file; each must exist."""
    raw = r.raw("controller_overlays", None)
    if raw is None:
        return ()
    if not isinstance(raw, list):
        r.fail(f"must be a list of file names, got {type(raw).__name__}", "controller_overlays")
    sub = Reader({str(i): v for i, v in enumerate(raw)}, r.source, r.key_path("controller_overlays"))
    return tuple(_path_key(sub, str(i), base_dir) for i in range(len(raw)))


def _path_key(r: Reader, key: str, base_dir: Path) -> Path | None:
    """An optional file key relative to ``base_dir``; the file must exist."""
    value = r.raw(key, None)
    if value is None:
        return None
    if not isinstance(value, str) or not value:
        r.fail(f"must be a file name, got {value!r}", key)
    p = Path(value)
    p = (p if p.is_absolute() else base_dir / p).resolve()
    if not p.is_file():
        r.fail(f"file not found: {p}", key)
    return p


def _ablation(r: Reader, key: str) -> str | None:
    value = r.raw(key, None)
    if value is None:
        return None
    if value not in PRESETS:
        r.fail(f"must be one of {', '.join(PRESETS)}; got {value!r}", key)
    return value


def _keep(r: Reader) -> tuple:
    text = r.raw("keep", "worst:5")
    if text in ("all", "none"):
        return (text, 0)
    if isinstance(text, str) and text.startswith("worst:") and text[6:].isdigit():
        return ("worst", int(text[6:]))
    r.fail(f"must be worst:K, all or none; got {text!r}", "keep")


def parse_keep(text: str, source: str = "--keep") -> tuple:
    return _keep(Reader({"keep": text}, source))


def _vary(r: Reader, source: str) -> tuple[list, list, list]:
    raw = r.raw("vary", None) or {}
    if not isinstance(raw, dict):
        r.fail(f"must be a mapping of key paths or generators to values, got {type(raw).__name__}", "vary")
    vary, grid, gens = [], [], {}
    for key, value in raw.items():
        where = f"vary.{key}"
        if isinstance(key, str) and "." not in key and "[" not in key:
            if key not in GENERATORS:
                raise ConfigError(
                    f"{source}: {where}: not a key path (mission.*, world.*, controller.*) and not a "
                    f"generator ({', '.join(ORDER)})"
                )
            gens[key] = GENERATORS[key](value, source, where)
            continue
        parts = parse_key_path(key, source, where)
        v = parse_value(value, source, where)
        (grid if isinstance(v, Dist) and v.kind == "grid" else vary).append(VaryKey(format_key_path(parts), parts, v))
    generators = [(name, gens[name]) for name in ORDER if name in gens]
    return vary, grid, generators


def _variant(vr: Reader, base_dir: Path, source: str) -> dict:
    out = {
        "base": _path_key(vr, "base", base_dir),
        "plant": _path_key(vr, "plant", base_dir),
        "controller": _path_key(vr, "controller", base_dir),
        "controller_overlays": _overlays(vr, base_dir),
        "ablation": _ablation(vr, "ablation"),
        "transport": vr.str("transport", None, choices=TRANSPORTS) if vr.has("transport") else None,
    }
    sets = []
    raw = vr.raw("set", None) or {}
    if not isinstance(raw, dict):
        vr.fail("must be a mapping of key paths to values", "set")
    for key, value in raw.items():
        where = f"{vr.key_path('set')}.{key}"
        parts = parse_key_path(key, source, where)
        v = parse_value(value, source, where)
        if not isinstance(v, Const):
            raise ConfigError(f"{source}: {where}: a variant sets constants; put distributions under vary:")
        sets.append((format_key_path(parts), parts, v.value))
    out["sets"] = tuple(sets)
    vr.done()
    return out


def _matrix(r: Reader, base_dir: Path, source: str) -> tuple:
    raw = r.raw("matrix", None)
    if raw is None:
        return (Variant(""),)
    if not isinstance(raw, dict) or not raw:
        r.fail("must be a mapping of axis names to {variant name: settings}", "matrix")
    axes = []
    for axis, cells in raw.items():
        where = f"matrix.{axis}"
        if not isinstance(cells, dict) or not cells:
            raise ConfigError(f"{source}: {where}: must be a mapping of variant names to settings")
        parsed = []
        for cname, settings in cells.items():
            if not isinstance(cname, str) or "/" in cname or not cname:
                raise ConfigError(f"{source}: {where}: variant names are non-empty strings without '/', got {cname!r}")
            parsed.append((cname, _variant(Reader(settings or {}, source, f"{where}.{cname}"), base_dir, source)))
        axes.append((axis, parsed))
    variants = []
    for combo in itertools.product(*(cells for _, cells in axes)):
        merged: dict = {
            "base": None,
            "plant": None,
            "controller": None,
            "ablation": None,
            "transport": None,
            "sets": (),
            "controller_overlays": (),
        }
        for (axis, _), (cname, cell) in zip(axes, combo):
            for k, v in cell.items():
                if k in ("sets", "controller_overlays"):
                    merged[k] += v
                elif v is not None:
                    if merged[k] is not None:
                        raise ConfigError(f"{source}: matrix.{axis}.{cname}.{k}: set by two axes of the matrix")
                    merged[k] = v
        variants.append(Variant("/".join(c for c, _ in combo), **merged))
    return tuple(variants)


def load_campaign(path: str | Path) -> CampaignSpec:
    """Read and validate a campaign file (see the module doc)."""
    path = Path(path).resolve()
    source = str(path)
    data = load_yaml(path)
    r = Reader(data, source)
    base_dir = path.parent
    name = r.str("name", path.stem)
    description = r.str("description", "")
    base = _path_key(r, "base", base_dir)
    if base is None:
        r.fail("missing key", "base")
    runs = r.int("runs", ge=1)
    seed = r.int("seed", 0, ge=0)
    transport = r.str("transport", "inproc", choices=TRANSPORTS)
    engine = r.str("engine", "mujoco", choices=("mujoco", "rk4"))
    controller = _path_key(r, "controller", base_dir)
    controller_overlays = _overlays(r, base_dir)
    plant = _path_key(r, "plant", base_dir)
    ablation = _ablation(r, "ablation")
    time_limit_s = r.float("time_limit_s", DEFAULT_TIME_LIMIT_S, gt=0.0)
    rank_by = r.str("rank_by", None) if r.has("rank_by") else None
    keep = _keep(r)
    vary, grid, generators = _vary(r, source)
    variants = _matrix(r, base_dir, source)
    raw_pass = r.raw("pass", None) or []
    if not isinstance(raw_pass, list):
        r.fail("must be a list of criteria such as 'success_rate >= 0.98'", "pass")
    criteria = tuple(parse_criterion(c, source, f"pass[{i}]") for i, c in enumerate(raw_pass))
    r.done()
    return CampaignSpec(
        file=path,
        text_sha=hashlib.sha256(path.read_bytes()).hexdigest(),
        name=name,
        description=description,
        base=base,
        runs=runs,
        seed=seed,
        transport=transport,
        engine=engine,
        controller=controller,
        plant=plant,
        ablation=ablation,
        time_limit_s=time_limit_s,
        rank_by=rank_by,
        keep=keep,
        vary=tuple(vary),
        grid=tuple(grid),
        generators=tuple(generators),
        variants=variants,
        criteria=criteria,
        controller_overlays=controller_overlays,
    )
