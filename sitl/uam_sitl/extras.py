"""What the command lines need beyond the base install, said in one line when it is missing.

The base install (numpy, pymavlink, filterpy, eclipse-zenoh, PyYAML) runs ``uam-fc`` and the
RK4 plant. MuJoCo and matplotlib come with the ``sim`` extra; the campaign runner's Parquet
store (pyarrow) and Dask with the ``campaign`` extra. A command that lacks one names it
(``pip install 'uam-fc[sim]'``) and exits 2 instead of ending in a traceback; where a
fallback exists - the RK4 engine for MuJoCo, no figures without matplotlib - it flies and
says so.
"""

from __future__ import annotations

import importlib

__all__ = ["MissingExtra", "available", "require", "resolve_engine", "EXTRA_OF"]

#: The extra that brings each optional module.
EXTRA_OF = {"mujoco": "sim", "matplotlib": "sim", "pyarrow": "campaign", "dask": "campaign", "distributed": "campaign"}


class MissingExtra(RuntimeError):
    """An optional module a command needs is not installed; the message is one line that
    names the extra to install."""


def available(module: str) -> bool:
    """Whether ``module`` imports (a broken install counts as missing)."""
    try:
        importlib.import_module(module)
    except ImportError:
        return False
    return True


def require(module: str, what: str) -> None:
    """Raise :class:`MissingExtra` when ``module`` is missing: ``what`` needs it."""
    if not available(module):
        extra = EXTRA_OF.get(module, "test")
        raise MissingExtra(f"{what} needs {module}, which is not installed: pip install 'uam-fc[{extra}]'")


def resolve_engine(engine: str | None, who: str) -> tuple[str, str | None]:
    """``(engine, note)``: the engine asked for, or with none asked for MuJoCo when it is
    installed and else RK4 with a one-line ``note`` saying so. An engine asked for by name that
    is missing raises :class:`MissingExtra`."""
    if engine is None:
        if available("mujoco"):
            return "mujoco", None
        return "rk4", (
            f"{who}: MuJoCo is not installed (pip install 'uam-fc[sim]'): flying the RK4 engine "
            "on the same coupled model"
        )
    if engine == "mujoco":
        require("mujoco", f"{who} --engine mujoco")
    return engine, None
