"""``uam-fc --ulog PATH``: the onboard loop's ticks streamed into a ULog file.

:class:`OnboardUlog` opens the file and a :class:`~uam_fc.ulog.FlightUlog` on it for one
:class:`~uam_fc.onboard.loop.Onboard`, which calls :meth:`OnboardUlog.tick` after each tick's
commands went out (its cost stays off the state-to-actuator path). The commander's mode is
the flight mode, the failsafe its flag, the loop's events become logged strings, and
parameters a ground station sets are logged as changes at the tick they take effect. The
file is flushed once a second of controller time, so a killed process leaves a log that
opens up to about its last second.
"""

from __future__ import annotations

import struct
from pathlib import Path

from ..ulog import FlightUlog, controller_param_values
from .version import git_commit

__all__ = ["OnboardUlog"]

_BUFFER = 64 * 1024
_WARN = ("timeout", "lost", "failsafe")  # events worth a warning level


class OnboardUlog:
    """Streams ``onboard``'s ticks into the ULog at ``path``; sets ``onboard.ulog``."""

    def __init__(self, onboard, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.file = open(self.path, "wb", buffering=_BUFFER)  # noqa: SIM115 (closed by close())
        try:
            info = {"sys_toolchain": "python"}
            if onboard.plan is not None:
                info["mission"] = onboard.plan.name
            self.recorder = FlightUlog(
                self.file,
                onboard.cp,
                gravity=float(onboard.vp.gravity),
                ver_sw=git_commit(),
                ver_hw=onboard.vp.name,
                info=info,
            )
        except BaseException:
            self.file.close()
            raise
        self._events = 0
        self._cp = onboard.cp
        self._params = dict(controller_param_values(onboard.cp))
        self.errors = 0  # ticks whose record failed
        self._closed = False
        onboard.ulog = self

    def tick(self, onboard, t: float, sp, out, imu) -> None:
        """One tick of ``onboard`` at controller time ``t``."""
        cm = onboard.commander
        try:
            self.recorder.record(t, onboard.fc, out, sp, imu, mode=cm.mode.value, failsafe=onboard.failsafe.active)
        except (struct.error, TypeError, ValueError, OverflowError):  # a value the log cannot hold
            self.errors += 1  # the flight goes on; the tick's remaining topics are not logged
        if onboard.cp is not self._cp:  # the ground station set parameters: their changes, at this time
            self._cp = onboard.cp
            for name, v in controller_param_values(onboard.cp):
                if self._params.get(name) != v:
                    self._params[name] = v
                    self.recorder.writer.param(name, v)
        events = onboard.events
        while self._events < len(events):
            e = events[self._events]
            self._events += 1
            level = "warning" if any(w in e.event for w in _WARN) else "info"
            self.recorder.message(e.t_s, f"{e.event}: {e.detail}" if e.detail else e.event, level)

    def close(self) -> None:
        """Flush and close the file (once)."""
        if self._closed:
            return
        self._closed = True
        try:
            self.recorder.close()
        finally:
            self.file.close()
