"""The value checks of the world's dataclasses and the error they raise.

Each check takes the value and its name in messages (``contact_plane.stiffness``) and returns
the value as the dataclass keeps it (a float, a read-only array), or raises
:class:`WorldError` naming it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["WorldError", "finite_vec3"]


class WorldError(ValueError):
    """An invalid world value (a dataclass built with a bad field)."""


def finite_vec3(value: Any, name: str) -> np.ndarray:
    """``value`` as a read-only float (3,) array; :class:`WorldError` naming ``name`` if it
    is not 3 finite numbers."""
    a = np.array(value, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise WorldError(f"{name}: must be 3 finite numbers, got {value!r}")
    a.setflags(write=False)
    return a


def _nonneg(value: Any, name: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise WorldError(f"{name}: must be a finite number, got {value!r}")
    if value < 0.0 or (positive and value == 0.0):
        raise WorldError(f"{name}: must be {'>' if positive else '>='} 0, got {value}")
    return float(value)


def _scale(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0.0):
        raise WorldError(f"{name}: must be a finite number > 0, got {value!r}")
    return float(value)


def _scales(value: Any, n: int, name: str) -> tuple:
    """``value`` as ``n`` scale factors (> 0, finite); a single number means all ``n``."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = (value,) * n
    try:
        values = tuple(np.asarray(value, dtype=float).reshape(-1).tolist())
    except (TypeError, ValueError):
        values = ()
    if len(values) != n:
        raise WorldError(f"{name}: must be {n} numbers > 0, got {value!r}")
    return tuple(_scale(v, f"{name}[{i}]") for i, v in enumerate(values))
