"""The ``.tlog`` writer: MAVLink frames as captured, for MAVProxy and ``mavlogdump.py``."""

from __future__ import annotations

import math
import struct
import time

from .base import LinkError

__all__ = ["TlogWriter"]


class TlogWriter:
    """Writes MAVLink frames in the ``.tlog`` format: each frame prefixed with its capture
    time as an 8-byte big-endian count of microseconds since the UNIX epoch.

    The stamps come from ``time.monotonic_ns()`` offset by one wall-clock reading taken
    at open, so they never run backwards within a file and still read as dates in
    MAVProxy / ``mavlogdump.py``. Flushed at most every ``FLUSH_PERIOD_S`` (and at close), so a
    crash loses at most that much and a lockstep tick costs no write system call.
    """

    def __init__(self, path) -> None:
        try:
            self._f = open(path, "wb")
        except OSError as exc:
            raise LinkError(f"cannot open tlog {path!s}: {exc}") from None
        self.path = path
        self._offset_ns = time.time_ns() - time.monotonic_ns()
        self._pack = struct.Struct(">Q").pack
        self._flushed = -math.inf  # the first batch is written at once

    def write(self, frame: bytes) -> None:
        self._f.write(self._pack((time.monotonic_ns() + self._offset_ns) // 1000) + frame)

    FLUSH_PERIOD_S = 0.5

    def flush(self) -> None:
        now = time.monotonic()
        if now - self._flushed >= self.FLUSH_PERIOD_S:
            self._f.flush()
            self._flushed = now

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()
