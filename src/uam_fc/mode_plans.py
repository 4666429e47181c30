"""The references of the commander's automatic modes, as mission plans the sequencer flies.

* TAKEOFF: a min-jerk climb to ``altitude`` above home at ``climb_speed``; with a yaw, a turn
  to it at the top.
* RTL: climb to ``max(current, rtl_alt)`` above home, fly home at ``cruise_speed``, hold 1 s
  (then the commander lands).

Pure functions of the commander's parameters and the vehicle's position and yaw.
"""

from __future__ import annotations

import numpy as np

from .control.params import CommanderParams
from .mission import GotoStep, HoldStep, MissionPlan, TakeoffStep

__all__ = ["takeoff_plan", "rtl_plan"]


def takeoff_plan(cp: CommanderParams, p_ned, home_z: float, altitude: float, yaw: float | None) -> MissionPlan:
    """Climb from ``p_ned`` to ``altitude`` above ``home_z``; then turn to ``yaw`` if given."""
    climb = altitude + (p_ned[2] - home_z)  # altitude is above home; p may be off home
    steps = [TakeoffStep(max(climb, 0.1), cp.climb_speed, None, cp.accel, 0.1, 10.0)]
    if yaw is not None:
        top = np.array((p_ned[0], p_ned[1], p_ned[2] - climb))
        steps.append(GotoStep(top, float(yaw), None, None, cp.accel, cp.yaw_rate, None, 10.0))
    return MissionPlan("takeoff", "", "ground", None, tuple(steps))


def rtl_plan(cp: CommanderParams, p_ned, home_ned) -> MissionPlan:
    """Up to the return altitude above ``home_ned`` (never down), home, a short hold."""
    hx, hy, hz = home_ned
    z_rtl = min(float(p_ned[2]), hz - cp.rtl_alt)
    steps = (
        GotoStep(
            np.array((p_ned[0], p_ned[1], z_rtl)),
            None,
            cp.climb_speed,
            None,
            cp.accel,
            cp.yaw_rate,
            cp.acceptance_radius,
            30.0,
        ),
        GotoStep(
            np.array((hx, hy, z_rtl)), None, cp.cruise_speed, None, cp.accel, cp.yaw_rate, cp.acceptance_radius, 120.0
        ),
        HoldStep(1.0),
    )
    return MissionPlan("return", "", "air", None, steps)
