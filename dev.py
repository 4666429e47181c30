#!/usr/bin/env python3
"""Project entry points that need nothing but python3 >= 3.11 and pip.

    python3 dev.py sitl [ARGS...]   fly a mission (default: mission 1) and print where the results are
    python3 dev.py test [ARGS...]   run the whole test suite
    python3 dev.py bench            run the benchmarks in bench/

Each creates ``.venv`` beside this file on first use and refreshes it when
``pyproject.toml`` changes, then runs the command inside it.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
PY = VENV / "bin" / "python"
STAMP = VENV / ".uam-fc-installed"


def ensure_venv() -> None:
    if sys.version_info < (3, 11):
        sys.exit("uam-fc needs Python >= 3.11")
    want = hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()
    if PY.exists() and STAMP.exists() and STAMP.read_text().strip() == want:
        return
    if not PY.exists():
        print("dev.py: creating .venv", flush=True)
        subprocess.check_call([sys.executable, "-m", "venv", str(VENV)])
    print("dev.py: installing uam-fc and its test dependencies into .venv", flush=True)
    subprocess.check_call([str(PY), "-m", "pip", "install", "-q", "--upgrade", "pip"])
    subprocess.check_call([str(PY), "-m", "pip", "install", "-q", "-e", f"{ROOT}[test]"])
    # MAVProxy (tests/test_gcs_mavproxy.py) without its GUI dependencies (wxPython, opencv, ...);
    # the ones it needs headless are in the test extra.
    subprocess.check_call([str(PY), "-m", "pip", "install", "-q", "--no-deps", "MAVProxy"])
    STAMP.write_text(want)


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in ("sitl", "test", "bench"):
        print(__doc__)
        return 2
    ensure_venv()
    cmd, rest = argv[0], argv[1:]
    env = dict(os.environ)
    if cmd == "test":
        return subprocess.call([str(PY), "-m", "pytest", *rest], cwd=ROOT, env=env)
    if cmd == "bench":
        rc = 0
        for script in sorted((ROOT / "bench").glob("bench_*.py")):
            print(f"== {script.name}", flush=True)
            rc |= subprocess.call([str(PY), str(script), *rest], cwd=ROOT, env=env)
        return rc
    return subprocess.call([str(VENV / "bin" / "uam-sitl"), *(rest or ["config/missions/mission1.yaml"])], cwd=ROOT, env=env)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
