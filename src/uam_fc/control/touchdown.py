"""The touchdown law: how fast the tool may meet a surface, and where it must slow down.

A tool moving at ``v`` into a surface of stiffness ``k`` raises the normal force at ``k v``
newtons per second from the instant it touches. The controller learns of the touch only once
its detection signal crosses the threshold ``F_th``, and the tool stops only some time after
that, so the force at the stop (the touchdown peak) is

    F_peak = F_th + k v tau_stop,
    tau_stop = touch_latency + touch_filter_tau + persist + 1 / arm_hz + servo_lag

with ``touch_latency`` the wrist sample's age when it reaches the controller plus its sample
period (the sensing suite's delays, in the controller's configuration), ``touch_filter_tau``
the detection low-pass (its lag on a ramp), ``persist`` how long the signal must stay above the
threshold (:data:`uam_fc.control.contact_admittance.TOUCH_PERSIST_S`), ``1 / arm_hz`` the wait for the next arm command
and ``servo_lag`` how long the tool keeps moving after its reference stops. Asking
``F_peak <= F_max`` on the stiffest surface allowed, ``k_max``, gives the touch speed

    v_t = (F_max - F_th) / (k_max tau_stop),   F_max = min(peak_ratio F, guard limit)

(capped at the mission's approach speed; a margin ``F_max - F_th`` below a tenth of
``F_max`` is taken as that tenth: a commanded force at the threshold cannot be met softly).

The touch speed is slow (a few mm/s on 20 kN/m), so the tool approaches fast until it may
be touching: the surface is where the mission says, but the tool is only known to within its
position estimate's error. The slow part starts ``band`` above the commanded plane,

    band = touch_sigmas * position_noise + v_fast / odometry_rate

(a few standard deviations of one position fix, plus the distance the fast approach covers
between two fixes). Pure functions of floats; see docs/contact-touchdown.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .contact_admittance import TOUCH_PERSIST_S
from .contact_guard import force_limit

__all__ = ["TouchdownModel", "stop_delay", "touch_speed", "touch_band"]

_MIN_MARGIN = 0.1  # fraction of the peak bound kept as the margin when the threshold eats it


def stop_delay(
    touch_latency_s: float, filter_tau_s: float, arm_hz: float, servo_lag_s: float, persist_s: float = 0.0
) -> float:
    """``tau_stop`` (s): from the touch to a stopped tool (see the module docstring)."""
    parts = (touch_latency_s, filter_tau_s, servo_lag_s, persist_s)
    return sum(max(0.0, x) for x in parts) + 1.0 / max(arm_hz, 1e-9)


def touch_speed(
    force_n: float, threshold_n: float, peak_ratio: float, max_force: float, k_max: float, tau_stop_s: float
) -> float:
    """``v_t`` (m/s): the fastest approach whose touchdown peak on a surface of stiffness
    ``k_max`` (N/m) stays under ``min(peak_ratio F, guard limit)`` (``max_force``: the guard's
    ``contact.max_force``, 0 for its rule), with detection at ``threshold_n`` and the tool
    stopped ``tau_stop_s`` after that. Infinite when the stiffness bound or the delay is 0."""
    bound = min(peak_ratio * max(force_n, 0.0), force_limit(force_n, max_force))
    margin = max(bound - threshold_n, _MIN_MARGIN * bound)
    if k_max <= 0.0 or tau_stop_s <= 0.0:
        return math.inf
    return margin / (k_max * tau_stop_s)


def touch_band(position_noise_m: float, odometry_rate_hz: float, sigmas: float, v_fast: float) -> float:
    """``band`` (m): above the commanded plane, the tool may already touch it (see above)."""
    return max(0.0, sigmas * position_noise_m) + max(0.0, v_fast) / max(odometry_rate_hz, 1e-9)


@dataclass(frozen=True, slots=True)
class TouchdownModel:
    """What the controller's configuration says about a touchdown, for the mission sequencer:
    :meth:`approach` gives a contact step's slow band and touch speed."""

    tau_stop_s: float
    threshold_n: float
    peak_ratio: float
    max_force: float
    position_noise_m: float
    odometry_rate_hz: float
    sigmas: float

    @classmethod
    def from_params(cls, cp) -> TouchdownModel:
        """From :class:`~uam_fc.control.params.ControllerParams`."""
        c = cp.contact
        return cls(
            stop_delay(c.touch_latency, c.touch_filter_tau, cp.rates.arm_hz, c.servo_lag, TOUCH_PERSIST_S),
            float(c.contact_threshold),
            float(c.touch_peak),
            float(c.max_force),
            float(cp.nav.position_noise),
            float(cp.nav.odometry_rate),
            float(c.touch_sigmas),
        )

    def approach(self, force_n: float, v_fast: float, k_max: float) -> tuple[float, float]:
        """``(band_m, v_touch)`` of a step commanding ``force_n`` N, approaching at ``v_fast``
        m/s, on surfaces up to ``k_max`` N/m. ``v_touch`` never exceeds ``v_fast``."""
        v_t = touch_speed(force_n, self.threshold_n, self.peak_ratio, self.max_force, k_max, self.tau_stop_s)
        v_t = min(v_fast, v_t)
        if v_t >= v_fast:
            return 0.0, v_fast
        return touch_band(self.position_noise_m, self.odometry_rate_hz, self.sigmas, v_fast), v_t
