"""The land detector and the vertical descent it ends (LAND, a failsafe's Descend).

Landed: armed, in a descending mode, vertical speed below :data:`LANDED_SPEED` for
:data:`LANDED_TIME` s while the reference is more than :data:`LANDED_REF_GAP` below the
estimate (the vehicle is pushing on the ground). Pure: the caller passes the time.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .commander_types import NavInput
from .messages import PositionSetpoint

__all__ = ["LandDetector", "Descent", "LANDED_SPEED", "LANDED_REF_GAP", "LANDED_TIME"]

LANDED_SPEED = 0.1  # m/s, estimated vertical speed below which the vehicle may be landed
LANDED_REF_GAP = 0.3  # m, the descent reference is this far below the estimate
LANDED_TIME = 1.0  # s, both for this long: landed
_LAND_RAMP = 1.0  # s, the descent speed ramps up over this
_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


class LandDetector:
    """Landed once the vertical speed stays below ``LANDED_SPEED`` for ``LANDED_TIME`` s
    while the reference is more than ``LANDED_REF_GAP`` below the estimate."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self._since: float | None = None
        self.landed = False

    def update(self, t_s: float, z_est: float, vz_est: float, z_ref: float) -> bool:
        if self.landed:
            return True
        if abs(vz_est) < LANDED_SPEED and z_ref - z_est > LANDED_REF_GAP:
            if self._since is None:
                self._since = t_s
            elif t_s - self._since >= LANDED_TIME:
                self.landed = True
        else:
            self._since = None
        return self.landed


@dataclass(slots=True)
class Descent:
    """Vertical descent at ``speed`` from ``z0`` at ``t0`` holding ``p_xy`` and ``yaw``, or
    (``follow_xy``) with the horizontal estimate as the horizontal setpoint. ``kind``: the
    reference's step type ("": the mode's)."""

    t0: float
    z0: float
    x: float
    y: float
    yaw: float
    speed: float
    detector: LandDetector = field(default_factory=LandDetector)
    t_landed: float | None = None
    follow_xy: bool = False
    kind: str = ""

    def setpoint(self, t: float, nav: NavInput) -> PositionSetpoint:
        tau = t - self.t0
        if tau < _LAND_RAMP:  # quintic ramp of the speed 0 -> speed
            s = tau / _LAND_RAMP
            vz = self.speed * (10 * s**3 - 15 * s**4 + 6 * s**5)
            dz = self.speed * _LAND_RAMP * (2.5 * s**4 - 3.0 * s**5 + s**6)
        else:
            vz = self.speed
            dz = self.speed * (_LAND_RAMP * 0.5 + (tau - _LAND_RAMP))
        if self.follow_xy:
            p, v = nav.p_ned, nav.v_ned
            return PositionSetpoint(np.array((p[0], p[1], self.z0 + dz)), np.array((v[0], v[1], vz)), _ZERO3, self.yaw)
        return PositionSetpoint(np.array((self.x, self.y, self.z0 + dz)), np.array((0.0, 0.0, vz)), _ZERO3, self.yaw)
