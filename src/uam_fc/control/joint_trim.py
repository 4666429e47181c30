"""Joint trim: closes the arm's joint loop on the measured angles, so the servos' sag does not
move the tool.

The arm's servos are position servos with a finite stiffness (``servos.kp`` N m/rad): under
the arm's weight, a payload or the contact force they settle off their setpoint, by about
0.01 rad for 0.12 N m, and the tool with them (2.5 mm at 0.25 m). The IK cannot see it: it
sends the angles that put the tool on target. The trim adds to every joint command the
integral of what the servo missed::

    trim_i += rate * dt * (q_sp_i - q_meas_i),   |trim_i| <= max

with ``q_sp`` the joint setpoint the arm loop intended when the measurement was taken (its
last one) and ``q_meas`` the measured angle; the command sent is ``q_sp + trim``. While the
tool presses on a surface the force loop owns the normal: the flight controller then takes
the normal part out of the miss first (``J^-1 (I - n n^T) J (q_sp - q_meas)``), so only the
in-plane sag is integrated and the two loops do not fight along the normal. The IK and
the rate limits work on ``q_sp`` alone, untrimmed. ``rate`` (1/s) sets how fast a sag is
taken out (time constant ``1 / rate``); it must stay well below the servo's own bandwidth
(tens of Hz here). ``rate = 0`` turns the trim off. Only a joint whose miss is below :data:`MISS_MAX_RAD`
integrates: a larger miss is a servo still moving towards a new setpoint, or one that is
stalled, not a sag, and integrating it would wind the trim up.

Pure: no I/O, clocks or globals; floats in, floats out.
"""

from __future__ import annotations

__all__ = ["JointTrim", "MISS_MAX_RAD"]

MISS_MAX_RAD = 0.05  # rad: a larger miss is not a sag (see the module docstring)


class JointTrim:
    """Per-joint integral trim of the servo setpoints (see the module docstring)."""

    def __init__(self, rate: float, max_rad: float, n: int = 3):
        self.n = n
        self.set_params(rate, max_rad)
        self.reset()

    def set_params(self, rate: float, max_rad: float) -> None:
        if not (rate >= 0.0 and max_rad >= 0.0):
            raise ValueError(f"joint trim: rate and max must be >= 0, got {rate!r}, {max_rad!r}")
        self.rate, self.max_rad = float(rate), float(max_rad)
        if self.rate == 0.0:
            self.reset()

    def reset(self) -> None:
        self.trim = [0.0] * self.n

    def update(self, miss_rad, dt: float) -> list:
        """Integrate one arm tick of ``dt`` s: ``miss_rad`` what the servos missed,
        ``q_sp - q_meas`` per joint (rad; the caller may first take out a direction it leaves
        to another loop). Returns the trim (rad)."""
        k, lim = self.rate * dt, self.max_rad
        if k == 0.0:
            return self.trim
        m = MISS_MAX_RAD
        self.trim = [t if not -m <= e <= m else min(max(t + k * e, -lim), lim) for t, e in zip(self.trim, miss_rad)]
        return self.trim

    def apply(self, q_sp) -> list:
        """The command for the setpoint ``q_sp``: ``q_sp + trim``."""
        return [s + t for s, t in zip(q_sp, self.trim)]
