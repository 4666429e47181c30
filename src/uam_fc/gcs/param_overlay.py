"""Changed parameters kept across restarts: an overlay file shaped like ``controller.yaml``.

:func:`save_overlay` writes only what differs from the base file; :func:`load_overlay` merges
it back through the same loader, so an overlay obeys every rule of the base file.
:func:`controller_to_dict` is the ``controller.yaml`` form of a configuration both use, and
the store's last check of a new value.
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import yaml

from ..config import ConfigError, load_yaml
from ..control.param_table import param
from ..control.params import ControllerParams, controller_from_dict

if TYPE_CHECKING:
    from .param_store import ParamStore

__all__ = ["controller_to_dict", "save_overlay", "load_overlay", "deg_for"]


def deg_for(rad: float) -> float:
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
            d[p.yaml_key] = deg_for(float(x)) if p.deg else _plain(x)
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
