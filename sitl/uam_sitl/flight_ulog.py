"""``flight.ulg`` of a SITL run: the controller's topics and the plant's truth in one ULog.

:func:`open_flight_ulog` opens the file in the run's folder and starts a
:class:`~uam_fc.ulog.FlightUlog` on it, with the mission, the seed and the software version
(the git commit of this tree, when it is a git checkout) as info messages. The in-process
runner records into it tick by tick; :func:`append_truth` adds the plant's truth topics to a
file the onboard process wrote (``uam-fc --ulog``), from the plant's log after the flight.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uam_fc.onboard.version import git_commit
from uam_fc.ulog import FlightUlog

__all__ = ["FLIGHT_ULOG", "OpenUlog", "open_flight_ulog", "append_truth", "record_tick", "finish_ulog"]

FLIGHT_ULOG = "flight.ulg"
_BUFFER = 64 * 1024  # the file's write buffer: at most this much waits between flushes


class OpenUlog:
    """A :class:`FlightUlog` with the file it writes; :meth:`close` flushes and closes both."""

    def __init__(self, path: Path, recorder_args: dict) -> None:
        self.path = path
        self.file = open(path, "wb", buffering=_BUFFER)  # noqa: SIM115 (closed by close())
        try:
            self.recorder = FlightUlog(self.file, **recorder_args)
        except BaseException:
            self.file.close()
            raise

    def close(self) -> None:
        try:
            self.recorder.close()
        finally:
            self.file.close()


def open_flight_ulog(out_dir: Path, cp, vp, *, mission: str, seed: int, path: Path | None = None) -> OpenUlog:
    """Open ``out_dir/flight.ulg`` (or ``path``) and write its definitions."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    info = {"mission": str(mission), "seed": int(seed), "sys_toolchain": "python"}
    return OpenUlog(
        Path(path) if path is not None else out_dir / FLIGHT_ULOG,
        dict(params=cp, gravity=float(vp.gravity), ver_sw=git_commit(), ver_hw=vp.name, info=info),
    )


def append_truth(path: Path, plant_log: dict, slow_hz: float = 100.0) -> int:
    """Append the plant's truth topics (``*_groundtruth``) to the ULog at ``path`` that a
    :class:`FlightUlog` wrote: their subscriptions are in the file (every topic is
    subscribed at the start), so their data messages follow the controller's. ``plant_log``:
    the plant's columns (``t``, ``p_ned``, ``v_ned``, ``q_wxyz``, ``omega_frd``, ``ee_ned``,
    ``contact_force_n``, ``in_contact``). Returns the rows written."""
    t = np.asarray(plant_log["t"], dtype=float)
    if t.size == 0:
        return 0
    cols = ("p_ned", "v_ned", "q_wxyz", "omega_frd", "ee_ned", "contact_force_n", "in_contact")
    data = {k: np.asarray(plant_log[k]) for k in cols}
    n = 0
    with open(path, "ab", buffering=_BUFFER) as f:
        rec = FlightUlog.truth_appender(f, slow_hz)
        for i in range(t.size):
            n += rec.record_truth(float(t[i]), {k: v[i] for k, v in data.items()})
        rec.close()
    return n


_STEP_MODE = {"takeoff": "takeoff", "land": "land"}


def record_tick(rec: FlightUlog, t: float, fc, out, sp, imu, ref, phase: str | None) -> str | None:
    """One in-process controller tick into the ULog, the sequencer's step as the flight mode
    and each new phase as a logged string; returns the phase now."""
    rec.record(t, fc, out, sp, imu, mode=_STEP_MODE.get(ref.step_type, "mission"))
    if ref.phase != phase:
        rec.message(t, f"step {ref.step_index} ({ref.step_type}): {ref.phase}")
    return ref.phase


def finish_ulog(ulog: OpenUlog, t: float, status) -> None:
    """The sequencer's warnings and failures as logged strings, then the file closed."""
    try:
        for w in status.warnings:
            ulog.recorder.message(t, f"sequencer: {w}", "warning")
        for f in status.failures:
            ulog.recorder.message(t, f"sequencer failure: {f.to_dict()}", "error")
    finally:
        ulog.close()
