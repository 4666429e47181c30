#!/usr/bin/env python3
"""Project entry points that need nothing but python3 >= 3.11 and pip.

    python3 dev.py sitl [ARGS...]         fly a mission (default: mission 1) and print where the results are
    python3 dev.py test [ARGS...]         run the whole test suite in .venv, installed from requirements.lock:
                                          first the tests off the wall clock on every core, then the
                                          wall-clock ones alone (ARGS go to pytest in both phases)
    python3 dev.py bench [ARGS...]        run the benchmarks in bench/
    python3 dev.py lint                   ruff: the lint rules and the format of pyproject.toml, whole tree
    python3 dev.py test --latest [ARGS]   maintainers: the suite against the newest releases (.venv-latest)
    python3 dev.py lock                   maintainers: resolve the newest releases anew and rewrite requirements.lock

``sitl``, ``test``, ``bench`` and ``lint`` build ``.venv`` beside this file from the committed lock
(exact versions of every package, transitive ones, pip and the build backend included)
on first use, and build it anew from scratch whenever ``pyproject.toml`` or the lock
changes, so what runs is what the lock names, whatever day it is. ``pyproject.toml``
keeps compatible ranges for those who ``pip install`` the package into their own
environment. Refresh the lock with ``test --latest`` (does the suite pass on the newest
releases?), then ``lock``, then ``test``.

``test`` runs pytest twice. Phase 1: every test not marked ``wallclock`` (pyproject.toml),
in parallel with pytest-xdist, one worker a core. Phase 2: the ``wallclock`` tests (flights
over real sockets, real-time loops, ground stations, child processes with deadlines), one
at a time, so that what they measure is not the other tests' load. It fails if either
phase fails. ARGS go to both phases: a ``-m EXPR`` of yours is joined to each phase's own
(``-m slow`` runs ``(slow) and not wallclock``, then ``(slow) and wallclock``), a ``-n N``
replaces phase 1's worker count, and a phase that selects no test is not a failure as long
as the other ran some. The closing line adds the two phases up.

Before pytest, ``test`` also builds the wheel of this tree (with ``.venv``'s pinned build
backend) and installs it into ``.venv-wheel``: a venv with the base dependencies only, at the
lock's versions (no extras), as a user gets it from ``pip install uam-fc``.
``tests/test_wheel.py`` flies it; ``.venv-wheel``'s dependencies are installed when it is
missing or ``pyproject.toml`` or the lock changed (about a minute), the wheel on every run
(a few seconds), so it is never the time of the suite.
"""

from __future__ import annotations

import datetime
import hashlib
import os
import platform
import shlex
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
LATEST_VENV = ROOT / ".venv-latest"
#: The built wheel without extras, for tests/test_wheel.py (its env var names it to the tests).
WHEEL_VENV = ROOT / ".venv-wheel"
WHEEL_VENV_ENV = "UAM_FC_WHEEL_VENV"
LOCK = ROOT / "requirements.lock"
STAMP_NAME = ".uam-fc-installed"
#: MAVProxy (tests/test_gcs_mavproxy.py) is installed without its GUI dependencies
#: (wxPython, opencv, ...); the ones it needs headless are in the ``test`` extra.
NO_DEPS = ("MAVProxy",)
#: What the build of our own editable install needs; pinned in the lock like the rest.
BUILD = ("pip", "setuptools", "wheel")
#: The marker of the tests that measure or depend on the wall clock (pyproject.toml).
WALLCLOCK = "wallclock"
#: pytest's exit codes that stop the run: interrupted, internal error, usage error.
PYTEST_STOP = (2, 3, 4)
PYTEST_NO_TESTS = 5


def _stamp() -> str:
    h = hashlib.sha256((ROOT / "pyproject.toml").read_bytes())
    h.update(LOCK.read_bytes() if LOCK.exists() else b"no lock")
    return h.hexdigest()


def _pip(py: Path, *args: str) -> None:
    subprocess.check_call([str(py), "-m", "pip", "install", "-q", *args], cwd=ROOT)


def _install(venv: Path, constraints: Path | None) -> Path:
    """Create ``venv`` from scratch and install uam-fc with its ``test`` extra into it.

    With ``constraints`` every package, pip and the build backend included, is taken at
    the version the file names (``pip -c``); without, the newest releases are taken.
    """
    if venv.exists():
        shutil.rmtree(venv)
    subprocess.check_call([sys.executable, "-m", "venv", str(venv)])
    py = venv / "bin" / "python"
    pin = ["-c", str(constraints)] if constraints else ["--upgrade"]
    _pip(py, *pin, *BUILD)
    # No build isolation: the build backend is the pinned one just installed, not
    # whatever the registry serves today.
    _pip(py, *pin, "--no-build-isolation", "-e", f"{ROOT}[test]")
    _pip(py, *pin, "--no-deps", *NO_DEPS)
    return py


def ensure_venv() -> Path:
    """``.venv`` as the lock names it, (re)built from scratch when it is missing or stale."""
    if sys.version_info < (3, 11):  # noqa: UP036 - dev.py runs on whatever python3 the user has
        sys.exit("uam-fc needs Python >= 3.11")
    if not LOCK.exists():
        sys.exit(f"dev.py: {LOCK.name} is missing; `python3 dev.py lock` writes it")
    py, stamp, want = VENV / "bin" / "python", VENV / STAMP_NAME, _stamp()
    if py.exists() and stamp.exists() and stamp.read_text().strip() == want:
        return py
    why = "creating" if not VENV.exists() else "pyproject.toml or the lock changed: rebuilding"
    print(f"dev.py: {why} .venv from {LOCK.name}", flush=True)
    py = _install(VENV, LOCK)
    stamp.write_text(want)
    return py


def ensure_wheel_venv(py: Path) -> Path:
    """``.venv-wheel``: this tree's wheel, built now with ``py``'s pip and setuptools, in a venv
    holding only the base dependencies at the lock's versions (created anew when missing or
    stale). Returns its python."""
    wpy, stamp, want = WHEEL_VENV / "bin" / "python", WHEEL_VENV / STAMP_NAME, _stamp()
    # setuptools builds in build/ and reuses what an earlier build left there: a module since
    # deleted from the tree would still go into the wheel
    shutil.rmtree(ROOT / "build", ignore_errors=True)
    with tempfile.TemporaryDirectory(prefix="uam-fc-wheel-") as tmp:
        subprocess.check_call(
            [str(py), "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", tmp, str(ROOT)], cwd=ROOT
        )
        (wheel,) = Path(tmp).glob("uam_fc-*.whl")
        if not (wpy.exists() and stamp.exists() and stamp.read_text().strip() == want):
            print(f"dev.py: creating {WHEEL_VENV.name}: the wheel, its base dependencies from {LOCK.name}", flush=True)
            if WHEEL_VENV.exists():
                shutil.rmtree(WHEEL_VENV)
            subprocess.check_call([sys.executable, "-m", "venv", str(WHEEL_VENV)])
            _pip(wpy, "-c", str(LOCK), str(wheel))  # no extras: numpy, pymavlink, filterpy, zenoh, PyYAML
            stamp.write_text(want)
        else:
            _pip(wpy, "--no-deps", "--force-reinstall", str(wheel))
    return wpy


def _freeze(py: Path) -> list[str]:
    out = subprocess.check_output([str(py), "-m", "pip", "freeze", "--all", "--exclude-editable"], cwd=ROOT, text=True)
    return sorted((ln.strip() for ln in out.splitlines() if ln.strip() and not ln.startswith("#")), key=str.lower)


def write_lock() -> int:
    """Resolve the newest releases in a scratch venv and write them to the lock."""
    old = set(LOCK.read_text().splitlines()) if LOCK.exists() else set()
    with tempfile.TemporaryDirectory(prefix="uam-fc-lock-") as tmp:
        print("dev.py: resolving the newest releases in a scratch venv", flush=True)
        pins = _freeze(_install(Path(tmp) / "venv", None))
    bad = [p for p in pins if "==" not in p]
    if bad:
        print(f"dev.py: cannot lock packages that are not pinned releases: {bad}", file=sys.stderr)
        return 1
    header = [
        "# Exact versions of everything `python3 dev.py test` installs into .venv: the `test` extra,",
        "# its transitive dependencies, MAVProxy (--no-deps), pip and the build backend.",
        "# pip constraints format. Regenerate with `python3 dev.py lock`; do not edit by hand.",
        f"# Resolved {datetime.date.today().isoformat()} with Python {platform.python_version()} "
        f"on {sys.platform} {platform.machine()}.",
    ]
    LOCK.write_text("\n".join(header + pins) + "\n")
    added = sorted(set(pins) - old, key=str.lower)
    print(
        f"dev.py: wrote {LOCK.name}: {len(pins)} packages, {len(added)} new or changed"
        + (": " + ", ".join(added) if added else ""),
        flush=True,
    )
    return 0


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _split_test_args(args: list[str]) -> tuple[str | None, list[str], list[str], bool]:
    """``(-m expression or None, the other args, those without -n/--numprocesses, whether
    a -n was given)`` of the ``test`` command's arguments."""
    marks, rest, serial, workers = None, [], [], False
    it = iter(args)
    for a in it:
        if a == "-m":
            marks = next(it, "")
        elif a.startswith("-m") and not a.startswith("-m="):
            marks = a[2:]
        elif a in ("-n", "--numprocesses"):
            rest += [a, next(it, "")]
            workers = True
        elif a.startswith("--numprocesses=") or (a[:2] == "-n" and (a[2:].isdigit() or a[2:] in ("auto", "logical"))):
            rest.append(a)
            workers = True
        else:
            rest.append(a)
            serial.append(a)
    return marks, rest, serial, workers


def _counts(junit: Path) -> dict | None:
    """``{passed, failed, skipped}`` of a pytest JUnit XML report, or None without one."""
    try:
        root = ET.parse(junit).getroot()
    except (OSError, ET.ParseError):
        return None
    suites = [root] if root.tag == "testsuite" else list(root.iter("testsuite"))
    n = {k: sum(int(s.get(k, 0)) for s in suites) for k in ("tests", "failures", "errors", "skipped")}
    failed = n["failures"] + n["errors"]
    return {"passed": n["tests"] - failed - n["skipped"], "failed": failed, "skipped": n["skipped"]}


def run_tests(py: Path, args: list[str], env: dict) -> int:
    """The suite in its two phases (see the module docstring); pytest's exit code for both."""
    marks, rest, serial, own_workers = _split_test_args(args)
    join = (lambda m: f"({marks}) and {m}") if marks else (lambda m: m)
    cores = _cores()
    parallel = [] if own_workers else (["-n", str(cores), "--dist", "worksteal"] if cores > 1 else [])
    report = not any(a.startswith("--junitxml") or a.startswith("--junit-xml") for a in args)
    workers = "your -n" if own_workers else f"{cores} workers" if parallel else "one process"
    phases = [
        (f"phase 1 of 2: the tests off the wall clock, {workers}", [*parallel, "-m", join(f"not {WALLCLOCK}"), *rest]),
        ("phase 2 of 2: the wall-clock tests, one at a time", ["-m", join(WALLCLOCK), *serial]),
    ]
    codes, totals = [], []
    with tempfile.TemporaryDirectory(prefix="uam-fc-test-") as tmp:
        for k, (what, pytest_args) in enumerate(phases, 1):
            junit = Path(tmp) / f"phase{k}.xml"
            extra = [f"--junitxml={junit}"] if report else []
            print(f"dev.py test: {what}: pytest {shlex.join(pytest_args)}", flush=True)
            rc = subprocess.call([str(py), "-m", "pytest", *extra, *pytest_args], cwd=ROOT, env=env)
            codes.append(rc)
            totals.append(_counts(junit) if report else None)
            if rc in PYTEST_STOP:
                break
    words = {0: "passed", 1: "failed", 2: "interrupted", 3: "internal error", 4: "usage error", 5: "no test selected"}
    print(
        "dev.py test: " + ", ".join(f"phase {k} {words.get(rc, f'exit {rc}')}" for k, rc in enumerate(codes, 1)),
        flush=True,
    )
    if report and len(codes) == len(phases) and all(totals):
        total = {k: sum(t[k] for t in totals) for k in ("passed", "failed", "skipped")}
        print(f"total: {total['passed']} passed, {total['failed']} failed, {total['skipped']} skipped", flush=True)
    bad = [rc for rc in codes if rc not in (0, PYTEST_NO_TESTS)]
    if bad:
        return bad[0]
    if len(codes) < len(phases):
        return 1
    return 0 if 0 in codes else PYTEST_NO_TESTS


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in ("sitl", "test", "bench", "lint", "lock"):
        print(__doc__)
        return 2
    cmd, rest = argv[0], argv[1:]
    if cmd == "lock":
        return write_lock()
    env = dict(os.environ)
    if cmd == "test" and "--latest" in rest:
        rest = [a for a in rest if a != "--latest"]
        print("dev.py: installing the newest releases into .venv-latest (not the lock)", flush=True)
        py = _install(LATEST_VENV, None)
        env["UAM_FC_UNLOCKED"] = "1"  # tests/test_lock.py: this run is off the lock on purpose
        return run_tests(py, rest, env)
    py = ensure_venv()
    if cmd == "test":
        env[WHEEL_VENV_ENV] = str(ensure_wheel_venv(py).parent.parent)
        return run_tests(py, rest, env)
    if cmd == "lint":  # both checks, both reported, whatever the first finds
        ruff = str(VENV / "bin" / "ruff")
        rc = subprocess.call([ruff, "check", *rest, "."], cwd=ROOT, env=env)
        return rc | subprocess.call([ruff, "format", "--check", *rest, "."], cwd=ROOT, env=env)
    if cmd == "bench":
        rc = 0
        for script in sorted((ROOT / "bench").glob("bench_*.py")):
            print(f"== {script.name}", flush=True)
            rc |= subprocess.call([str(py), str(script), *rest], cwd=ROOT, env=env)
        return rc
    return subprocess.call(
        [str(VENV / "bin" / "uam-sitl"), *(rest or ["config/missions/mission1.yaml"])], cwd=ROOT, env=env
    )


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
