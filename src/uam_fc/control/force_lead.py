"""Phase lead on the known external force the position law feeds forward.

A force the controller measures (the wrist force through the arm feedforward) enters the
position law (Eq. 7) at once, but the vehicle can only answer it by tilting, and the
attitude loop turns the thrust towards the new desired attitude with a lag of about
``2 zeta / omega_n`` (0.10 s for the default attitude gains with the arm: 13.2 rad/s,
damping 0.66). A 2 N step at the tool is therefore felt almost unopposed for that long and
moves the vehicle ~2 cm although the law knew the force from the first tick.

This module adds a lead to the force the law acts on: for ``f`` the measured wrist force
(in NED; the rest of the feedforward, the arm's RNEA reaction, is smooth and is not led),::

    f_lp  = low-pass(f, tau)                  first order, time constant tau
    lead  = T (f - f_lp) / tau                = T s f / (1 + tau s)

and the law commands ``f + lead``, i.e. ``f (1 + (T + tau) s) / (1 + tau s)``: on a step
the commanded tilt overshoots by ``T / tau`` times the step and decays back with ``tau``,
so the tilt the attitude loop delivers reaches the needed value sooner. ``T`` should be
about the attitude loop's lag. The lead only changes the command: the I&I estimator is
still told the true ``f`` (its error equation holds for whatever command is applied), so the
estimate does not learn the lead as a force.

The lead amplifies what changes fast in ``f`` by up to ``1 + T / tau`` (sensor noise that
gets through the wrist force's own low-pass); :meth:`ForceLead.update` also caps the lead's
norm at ``lead_max`` N so one bad sample cannot tip the vehicle. The controller adds no lead
while the tool presses or touches: a contact force swings with the contact's own dynamics
(stick-slip, the admittance), and led into the tilt it shakes the contact.

Pure: no I/O, clocks or globals; ``dt`` comes from the caller. Floats in, floats out.
"""

from __future__ import annotations

import math

__all__ = ["ForceLead"]


class ForceLead:
    """``lead_s`` s: the lead time ``T`` (0: no lead); ``tau_s`` s (> 0): the low-pass time
    constant; ``lead_max`` N (> 0): cap on the lead's norm."""

    __slots__ = ("lead_s", "tau_s", "lead_max", "_f_lp")

    def __init__(self, lead_s: float, tau_s: float, lead_max: float):
        self.set_params(lead_s, tau_s, lead_max)
        self.reset()

    def set_params(self, lead_s: float, tau_s: float, lead_max: float) -> None:
        lead_s, tau_s, lead_max = float(lead_s), float(tau_s), float(lead_max)
        if not (math.isfinite(lead_s) and lead_s >= 0.0):
            raise ValueError(f"lead_s must be finite and >= 0 s, got {lead_s}")
        if not (math.isfinite(tau_s) and tau_s > 0.0):
            raise ValueError(f"tau_s must be finite and > 0 s, got {tau_s}")
        if not (math.isfinite(lead_max) and lead_max > 0.0):
            raise ValueError(f"lead_max must be finite and > 0 N, got {lead_max}")
        self.lead_s, self.tau_s, self.lead_max = lead_s, tau_s, lead_max

    def reset(self) -> None:
        """Forget the low-pass state: the next :meth:`update` starts from its input (no lead)."""
        self._f_lp = None

    def update(self, f_ned, dt: float) -> tuple[float, float, float]:
        """The lead (N, NED, a 3-tuple) to add to the force ``f_ned`` (3 floats, N) the law
        feeds forward this tick; ``dt`` s since the last call. A non-finite input or ``dt``
        resets the filter and gives no lead."""
        fx, fy, fz = f_ned
        if not (math.isfinite(fx + fy + fz) and dt > 0.0 and math.isfinite(dt)):
            self._f_lp = None
            return (0.0, 0.0, 0.0)
        lp = self._f_lp
        if lp is None:
            self._f_lp = [fx, fy, fz]
            return (0.0, 0.0, 0.0)
        tau = self.tau_s
        a = dt / (tau + dt)  # backward Euler: stable and monotone for any dt
        lp[0] += a * (fx - lp[0])
        lp[1] += a * (fy - lp[1])
        lp[2] += a * (fz - lp[2])
        if self.lead_s == 0.0:
            return (0.0, 0.0, 0.0)
        k = self.lead_s / tau
        lx, ly, lz = k * (fx - lp[0]), k * (fy - lp[1]), k * (fz - lp[2])
        n2 = lx * lx + ly * ly + lz * lz
        m = self.lead_max
        if n2 > m * m:
            s = m / math.sqrt(n2)
            lx, ly, lz = lx * s, ly * s, lz * s
        return (lx, ly, lz)
