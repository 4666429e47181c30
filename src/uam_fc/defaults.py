"""Where the default configuration files are: the one place a command looks them up.

The files have one copy, the top-level ``config/`` of the source tree (what a user of the
checkout sees and edits). ``src/uam_fc/_config`` is a link to it, so the package's data
directory ``uam_fc/_config`` is that ``config/`` in a checkout, and the wheel, whose package
discovery follows the link (``pyproject.toml``), carries the same files there. :func:`config_dir`
is therefore one lookup, ``importlib.resources`` of the package, in a checkout and in an
installed wheel alike. A path given on the command line never comes here, and a relative path
inside a file (a mission's ``vehicle:``, a campaign's ``base:``) resolves against the file
that names it: the installed files keep the checkout's layout, so those references hold.

``uam-fc --print-config NAME`` writes one of them to stdout and ``--write-config DIR`` copies
the whole tree (:func:`names`, :func:`read_text`, :func:`write_tree`).
"""

from __future__ import annotations

import functools
import shutil
from importlib import resources
from pathlib import Path

__all__ = ["config_dir", "default_path", "names", "resolve_name", "read_text", "write_tree", "file_or_shipped"]

_MARKERS = ("vehicle.yaml", "controller.yaml", "gcs.yaml")


@functools.cache
def config_dir() -> Path:
    """The directory of the default configuration files (``uam_fc/_config``). Raises
    FileNotFoundError, with a one-line fix, when the install lacks them."""
    cfg = Path(str(resources.files("uam_fc").joinpath("_config"))).resolve()  # the checkout: its config/
    if all((cfg / m).is_file() for m in _MARKERS):
        return cfg
    raise FileNotFoundError(
        f"the default configuration files are missing from {cfg}: reinstall uam-fc "
        "or give the files on the command line"
    )


def default_path(relative: str) -> Path:
    """The default file ``relative`` (``"vehicle.yaml"``, ``"missions/mission1.yaml"``)."""
    return config_dir() / relative


def names() -> dict[str, str]:
    """``{name: relative path}`` of every shipped YAML file: ``vehicle``, ``controller``, ``gcs``,
    ``controller/vio``, ``mission1`` (and ``missions/mission1``), ``plants/nominal``..."""
    root = config_dir()
    out: dict[str, str] = {}
    for p in sorted(root.rglob("*.yaml")):
        rel = p.relative_to(root).as_posix()
        stem = rel[: -len(".yaml")]
        out[stem] = rel
        if stem.startswith("missions/"):
            out.setdefault(stem.split("/", 1)[1], rel)
    return out


def resolve_name(name: str) -> Path:
    """The shipped file called ``name`` (see :func:`names`); ValueError lists the names."""
    table = names()
    rel = table.get(name.removesuffix(".yaml"))
    if rel is None:
        raise ValueError(f"no default configuration called {name!r}; one of: {', '.join(table)}")
    return config_dir() / rel


def read_text(name: str) -> str:
    """The text of the shipped file ``name``, comments included."""
    return resolve_name(name).read_text(encoding="utf-8")


def write_tree(dest: Path) -> list[Path]:
    """Copy every shipped file into ``dest`` (created), keeping the layout so the relative
    references between the files hold; an existing file is not overwritten (FileExistsError
    before anything is written). Returns the files written."""
    root = config_dir()
    dest = Path(dest)
    files = [p for p in sorted(root.rglob("*")) if p.is_file() and p.suffix in (".yaml", ".md")]
    clash = [dest / p.relative_to(root) for p in files if (dest / p.relative_to(root)).exists()]
    if clash:
        raise FileExistsError(f"{clash[0]} exists; not overwriting (choose an empty directory)")
    written = []
    for p in files:
        target = dest / p.relative_to(root)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(p, target)
        written.append(target)
    return written


def file_or_shipped(path: Path | None) -> Path | None:
    """``path`` as given when it exists (or is None); else, when it is a bare name of a shipped
    file (``mission1``, ``mission2``), that file: ``uam-sitl mission1`` works from an install
    without a checkout. Anything else is returned unchanged, for its loader to report."""
    if path is None or Path(path).exists() or len(Path(path).parts) != 1:
        return path
    try:
        return resolve_name(str(path))
    except (ValueError, FileNotFoundError):
        return path
