"""What runs is what the lock names: the installed distributions against ``requirements.lock``.

``python3 dev.py test`` builds ``.venv`` from the lock; these tests fail when the
environment running them has drifted from it (a package at another version, one the lock
does not name, or one it names missing), and when ``pyproject.toml``'s ranges no longer
admit what the lock pins. ``python3 dev.py test --latest`` runs off the lock on purpose
and sets ``UAM_FC_UNLOCKED=1``, which skips the comparison with the installed set.
"""

from __future__ import annotations

import importlib.metadata as md
import os
import re
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement

from helpers import REPO

LOCK = REPO / "requirements.lock"
OWN = "uam-fc"


def canonical(name: str) -> str:
    """PEP 503 normalised project name (``PyYAML`` -> ``pyyaml``, ``eclipse_zenoh`` -> ``eclipse-zenoh``)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def parse_lock(text: str) -> dict[str, str]:
    """``{canonical name: exact version}`` from the lock; any line but ``name==version`` or a comment is an error."""
    pins: dict[str, str] = {}
    for n, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        m = re.fullmatch(r"([A-Za-z0-9][A-Za-z0-9._-]*)==([A-Za-z0-9.+!_-]+)", line)
        if m is None:
            raise ValueError(f"{LOCK.name}:{n}: not an exact pin: {line!r}")
        name = canonical(m.group(1))
        if name in pins:
            raise ValueError(f"{LOCK.name}:{n}: {name} pinned twice")
        pins[name] = m.group(2)
    return pins


def installed() -> dict[str, str]:
    """``{canonical name: version}`` of every distribution installed in the running interpreter's
    environment. Copies a package vendors for itself are left out: importing setuptools puts its
    ``_vendor`` folder (with the dist-info of its own jaraco, zipp, packaging ...) on
    ``sys.path``, and those are setuptools' files, not installed distributions."""
    return {
        canonical(d.metadata["Name"]): d.version
        for d in md.distributions()
        if "_vendor" not in Path(str(getattr(d, "_path", ""))).parts  # where a PathDistribution lives
    }


def test_parse_lock_rejects_ranges_and_duplicates():
    assert parse_lock("# c\nPyYAML==6.0.2\n\nnumpy==2.0.0\n") == {"pyyaml": "6.0.2", "numpy": "2.0.0"}
    with pytest.raises(ValueError, match="not an exact pin"):
        parse_lock("numpy>=2\n")
    with pytest.raises(ValueError, match="pinned twice"):
        parse_lock("numpy==2.0.0\nNumPy==2.0.1\n")


@pytest.mark.skipif(
    os.environ.get("UAM_FC_UNLOCKED") == "1",
    reason="dev.py test --latest runs the newest releases, off the lock on purpose",
)
def test_installed_versions_are_the_locked_ones():
    locked = parse_lock(LOCK.read_text())
    have = installed()
    have.pop(OWN, None)
    wrong = {n: f"installed {have[n]}, lock {v}" for n, v in locked.items() if n in have and have[n] != v}
    missing = sorted(set(locked) - set(have))
    unlocked = sorted(f"{n}=={have[n]}" for n in set(have) - set(locked))
    assert not wrong and not missing and not unlocked, (
        f"the environment is not the lock's (rebuild it with `python3 dev.py test`): "
        f"other versions {wrong}, missing {missing}, not in the lock {unlocked}"
    )


def test_pyproject_ranges_admit_the_locked_versions():
    pyproject = tomllib.loads((REPO / "pyproject.toml").read_text())
    project = pyproject["project"]
    locked = parse_lock(LOCK.read_text())
    specs = project["dependencies"] + project["optional-dependencies"]["test"] + pyproject["build-system"]["requires"]
    for req in map(Requirement, specs):
        name = canonical(req.name)
        assert name in locked, f"{req} is required by pyproject.toml but not in {LOCK.name}"
        assert req.specifier.contains(locked[name], prereleases=True), (
            f"{LOCK.name} pins {name}=={locked[name]}, outside pyproject.toml's {req}"
        )
