"""The value rules of the world's dataclasses and the error they raise.

The dataclasses are where every value rule of the world is checked, whether they are
built in code or by the loader. A broken rule raises :class:`WorldError` naming the field
and saying what the value must be, in the words the loader's messages use
(``must be > 0.0, got -1.0``), so the loader can report it at the file's key without a
check of its own. Each helper takes the value, the dataclass's name in messages
(``contact_plane``) and the field (``stiffness``, or an element: ``size[1]``), and returns
the value as the dataclass keeps it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["WorldError", "finite_vec3", "invalid", "number", "flag", "choice", "positive_scales"]

#: ``WorldError.value`` of a rule whose message quotes no value
NO_VALUE = object()


class WorldError(ValueError):
    """An invalid world value (a dataclass built with a bad field).

    ``field``: the field (or element, ``size[1]``, or entry, ``changes[1].t_s``) a rule
    names, ``None`` for a rule of the whole object; ``rule``: what the value must be
    (``"must be > 0.0"``), ``None`` for an error raised without one; ``value``: the value
    that broke it (:data:`NO_VALUE` when the message quotes none). See :meth:`reason`.
    """

    def __init__(self, message: str, *, field: str | None = None, rule: str | None = None, value: Any = NO_VALUE):
        super().__init__(message)
        self.field, self.rule, self.value = field, rule, value

    def reason(self, value: Any = NO_VALUE) -> str:
        """What is wrong, without the field: ``"<rule>, got <value>"``. ``value``: the value to
        quote instead of the one checked (the file's, before the loader converted its unit)."""
        if self.value is NO_VALUE:
            return self.rule
        return f"{self.rule}, got {self.value if value is NO_VALUE else value}"


def invalid(where: str, field: str | None, rule: str, value: Any = NO_VALUE) -> WorldError:
    """The :class:`WorldError` of ``where.field`` breaking ``rule`` (``value``: the value to quote)."""
    err = WorldError("", field=field, rule=rule, value=value)
    err.args = (f"{where}.{field}: {err.reason()}" if field is not None else f"{where}: {err.reason()}",)
    return err


def number(value: Any, where: str, field: str, *, gt=None, ge=None, lt=None, le=None) -> float:
    """``value`` as a float: a finite number (not a bool) within the bounds, checked in the
    order ``gt``, ``ge``, ``lt``, ``le``; else :class:`WorldError`."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise invalid(where, field, f"must be a finite number, got {value!r}")
    v = float(value)
    for bound, op, holds in (
        (gt, ">", v > gt if gt is not None else True),
        (ge, ">=", v >= ge if ge is not None else True),
        (lt, "<", v < lt if lt is not None else True),
        (le, "<=", v <= le if le is not None else True),
    ):
        if not holds:
            raise invalid(where, field, f"must be {op} {bound}", v)
    return v


def flag(value: Any, where: str, field: str) -> bool:
    """``value`` if it is a bool; else :class:`WorldError`."""
    if not isinstance(value, bool):
        raise invalid(where, field, f"must be true or false, got {value!r}")
    return value


def choice(value: Any, where: str, field: str, choices: tuple) -> str:
    """``value`` if it is one of ``choices``; else :class:`WorldError`."""
    if not isinstance(value, str) or value not in choices:
        raise invalid(where, field, f"must be one of {', '.join(choices)}; got {value!r}")
    return value


def finite_vec3(value: Any, name: str) -> np.ndarray:
    """``value`` as a read-only float (3,) array; :class:`WorldError` naming ``name`` if it
    is not 3 finite numbers."""
    a = np.array(value, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise WorldError(f"{name}: must be 3 finite numbers, got {value!r}")
    a.setflags(write=False)
    return a


def positive_scales(value: Any, n: int, where: str, field: str) -> tuple:
    """``value`` as ``n`` scale factors (finite, > 0); a single number means all ``n``. A bad
    element names ``field[i]``."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = (value,) * n
    try:
        values = tuple(np.asarray(value, dtype=float).reshape(-1).tolist())
    except (TypeError, ValueError):
        values = ()
    if len(values) != n:
        raise invalid(where, field, f"must be {n} numbers > 0, got {value!r}")
    return tuple(number(v, where, f"{field}[{i}]", gt=0.0) for i, v in enumerate(values))
