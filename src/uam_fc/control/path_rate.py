"""How fast the sequencer may trace a pressed path, from the mixer's yaw headroom.

A tool pressed on a surface drags friction along the path; its yaw moment about the CoM
eats the mixer's yaw authority. The rate is ``h_f / yaw_slow_headroom`` clipped to 0..1,
with ``h_f`` the headroom low-passed over 50 ms (one bad tick does not stop the path): at
full speed while at least that share of the yaw authority is left, slower as it runs out,
stopped at the limit. ``yaw_slow_headroom`` 0: always full speed.
"""

from __future__ import annotations

__all__ = ["PathRate", "HEADROOM_TAU_S"]

HEADROOM_TAU_S = 0.05  # s, the headroom's low-pass


class PathRate:
    """See the module docstring; ``update(headroom, dt)`` every inner tick."""

    def __init__(self, slow_headroom: float) -> None:
        self.slow_headroom = slow_headroom
        self.reset()

    def reset(self) -> None:
        self.headroom = 1.0  # of the last mix
        self._filt = 1.0
        self.rate = 1.0

    def update(self, headroom: float, dt: float) -> float:
        self.headroom = headroom
        self._filt += min(1.0, dt / HEADROOM_TAU_S) * (headroom - self._filt)
        slow = self.slow_headroom
        self.rate = min(1.0, max(0.0, self._filt / slow)) if slow > 0.0 else 1.0
        return self.rate
