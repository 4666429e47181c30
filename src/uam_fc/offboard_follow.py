"""OFFBOARD mode's reference from the newest external setpoint (PX4's offboard control).

A setpoint may carry a position, a velocity, an acceleration, a yaw or a yaw rate, each
optional. Without a position the velocity moves a position reference along (integrated per
update); without a yaw the yaw rate turns the last yaw. Fresh means received within
``offboard_timeout`` of wall time: a lockstep simulation running fast must not trip it.
"""

from __future__ import annotations

import math

import numpy as np

from .commander_types import OffboardSetpoint
from .vectors import wrap_angle

__all__ = ["OffboardFollower"]

_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


class OffboardFollower:
    """See the module docstring: :meth:`receive` each setpoint, :meth:`enter` with the
    position the mode starts from, :meth:`step` on every commander update."""

    def __init__(self) -> None:
        self.setpoint: OffboardSetpoint | None = None
        self._wall = -math.inf
        self._p: np.ndarray | None = None
        self._t: float | None = None

    def receive(self, sp: OffboardSetpoint, wall_s: float) -> None:
        self.setpoint = sp
        self._wall = wall_s

    def fresh(self, wall_s: float, timeout_s: float) -> bool:
        return self.setpoint is not None and wall_s - self._wall <= timeout_s

    def enter(self, p_ned: np.ndarray) -> None:
        self._p = p_ned.copy()
        self._t = None

    def step(self, t_s: float, yaw_last: float) -> tuple:
        """``(p_ned, v_ned, a_ned, yaw)`` at ``t_s``; ``yaw_last`` the yaw held so far."""
        o = self.setpoint
        dt = 0.0 if self._t is None else max(t_s - self._t, 0.0)
        self._t = t_s
        if o.p_ned is not None:
            p = np.array(o.p_ned, dtype=float)
        else:  # velocity only: integrate a moving position reference
            if o.v_ned is not None:
                self._p = self._p + np.asarray(o.v_ned, dtype=float) * dt
            p = self._p
        self._p = np.array(p, dtype=float)
        v = np.array(o.v_ned, dtype=float) if o.v_ned is not None else _ZERO3
        a = np.array(o.a_ned, dtype=float) if o.a_ned is not None else _ZERO3
        yaw = yaw_last
        if o.yaw is not None:
            yaw = float(o.yaw)
        elif o.yaw_rate is not None:
            yaw = wrap_angle(yaw + float(o.yaw_rate) * dt)
        return self._p, v, a, yaw
