"""Input checking shared by the control laws' hot paths."""

from __future__ import annotations

import numpy as np


def as_floats(v, n: int, name: str) -> list[float]:
    """Python floats of a length-``n`` vector (numpy ``tolist`` is the cheap path).

    Raises ``ValueError`` naming ``name`` for a wrong length or non-numbers; finiteness is
    the caller's business.
    """
    t = type(v)
    if t is list or t is tuple:
        # the control tick's usual input (lists/tuples of floats): map(float) is the cheapest copy
        if len(v) == n:
            try:
                return [*map(float, v)]
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be {n} numbers, got {v!r}") from None
    elif t is np.ndarray:
        if v.shape != (n,):
            raise ValueError(f"{name} must have shape ({n},), got {v.shape}")
        return v.tolist()
    try:
        out = [float(x) for x in v]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {n} numbers, got {v!r}") from None
    if len(out) != n:
        raise ValueError(f"{name} must be {n} numbers, got {v!r}")
    return out
