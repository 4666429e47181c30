"""Admittance gains cut while the contact force chatters.

The force loop's gain is the admittance gain times the surface's stiffness, so gains tuned on
a soft surface make the loop ring at the arm rate's Nyquist frequency on a stiff one: the
measured force then steps up and down on alternate arm ticks and the tool bounces. Chatter is
a low-passed (0.1 s) share of ticks whose force step reverses the previous one by more than
``contact.chatter_force`` each; while it is above :data:`CHATTER_ON` the gain scale falls by
:data:`FALL_RATE` per second (it halves in ~0.05 s, down to ``contact.gain_scale_min``),
otherwise it recovers by :data:`RECOVER_RATE` per second. Without chatter the scale stays 1:
the admittance is exactly the tuned one.

Pure: the caller passes the measured force and the tick's length.
"""

from __future__ import annotations

__all__ = ["ChatterScale", "CHATTER_ON", "FALL_RATE", "RECOVER_RATE"]

CHATTER_ON = 0.3  # share of reversing ticks above which the gains fall
FALL_RATE = 15.0  # 1/s
RECOVER_RATE = 0.1  # 1/s
_WINDOW_S = 0.1  # s, low-pass of the share


class ChatterScale:
    """``update(force_n, ok, dt, chatter_force, scale_min) -> scale`` each pressed arm tick,
    ``pause()`` on ticks without a plane, ``reset()`` for a new contact step."""

    __slots__ = ("scale", "chatter", "_f_prev", "_df_prev")

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.scale = 1.0
        self.chatter = 0.0
        self.pause()

    def pause(self) -> None:
        """No force step to compare with on the next tick (not pressing, or a bad reading)."""
        self._f_prev = None
        self._df_prev = 0.0

    def update(self, force_n: float, ok: bool, dt: float, chatter_force: float, scale_min: float) -> float:
        if chatter_force <= 0.0 or not ok or self._f_prev is None:
            if ok:
                self._f_prev, self._df_prev = force_n, 0.0
            else:
                self.pause()
            return self.scale
        df = force_n - self._f_prev
        reversal = 1.0 if df * self._df_prev < -chatter_force * chatter_force else 0.0
        self._f_prev, self._df_prev = force_n, df
        self.chatter += min(1.0, dt / _WINDOW_S) * (reversal - self.chatter)
        if self.chatter > CHATTER_ON:
            self.scale = max(scale_min, self.scale * (1.0 - FALL_RATE * dt))
        elif self.scale < 1.0:
            self.scale = min(1.0, self.scale + RECOVER_RATE * dt)
        return self.scale
