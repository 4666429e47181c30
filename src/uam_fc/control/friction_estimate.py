"""Online estimate of the surface's Coulomb friction from the wrist force while the tool slides.

The wrist sensor reads the whole contact force on the tool, ``f`` (NED, the surface's push on
the tool). Against the plane's unit normal ``n`` (out of the surface) it splits into the normal
force ``f_n = f . n`` and the tangential part ``f_t = f - f_n n``. While the tool slides along
the plane in the unit direction ``t``, Coulomb friction is ``-mu f_n t``, so one sample of the
coefficient is the tangential force against the motion over the normal force:

    mu_k = -(f_t . t) / f_n

A sample counts only while the tool **slides**: the tool is pressed (``f_n`` above
``min_force_n``), the path commands an in-plane speed of at least ``min_speed`` and the tool's
measured in-plane velocity (the low-passed difference of its position) goes along the command
at at least half that speed. A tool held by static friction (the stick of stick-slip) carries
any tangential force up to the static limit, in any direction; its samples say nothing about
the sliding coefficient and are left out. The samples that count pass through a running median
(:data:`WINDOW` samples: the slip bursts of stick-slip and single outliers do not move it),
whose output is low-passed with ``tau_s``. ``confidence`` (0..1) is the time spent sliding over
``confidence_s``; ``std`` the spread of the samples about the estimate (exponentially
weighted).

Pure: floats in, floats out; the caller passes ``dt``.
"""

from __future__ import annotations

import math

__all__ = ["FrictionEstimator", "WINDOW", "MU_MAX"]

WINDOW = 25  # sliding samples in the running median (0.25 s at the 100 Hz arm loop)
MU_MAX = 3.0  # a sample beyond this (a force spike against a tiny normal force) is clipped
VEL_TAU_S = 0.05  # s, low-pass of the tool's differenced position


class FrictionEstimator:
    """See the module docstring. ``update(...)`` every arm tick; ``reset()`` at a new step.

    Read: ``mu`` (NaN until the first sliding sample), ``confidence`` (0..1), ``std``,
    ``sliding`` (this tick's sample counted), ``samples`` (sliding samples so far), ``t_sliding_s``.
    """

    def __init__(
        self, min_speed: float = 0.02, min_force_n: float = 0.5, tau_s: float = 0.5, confidence_s: float = 1.0
    ) -> None:
        self.min_speed = float(min_speed)
        self.min_force_n = float(min_force_n)
        self.tau_s = max(float(tau_s), 1e-6)
        self.confidence_s = max(float(confidence_s), 1e-6)
        self.reset()

    def reset(self) -> None:
        self.mu = math.nan
        self.std = math.nan
        self._var = 0.0
        self.samples = 0
        self.t_sliding_s = 0.0
        self.sliding = False
        self._window: list[float] = []
        self._p_prev = None
        self._v = (0.0, 0.0, 0.0)

    @property
    def confidence(self) -> float:
        return min(1.0, self.t_sliding_s / self.confidence_s)

    def update(self, p_tool_ned, v_cmd_ned, f_ned, n_ned, pressing: bool, dt: float) -> float:
        """One tick: ``p_tool_ned`` the tool's estimated position (m), ``v_cmd_ned`` the path's
        commanded tool velocity (m/s; None: none), ``f_ned`` the contact force on the tool (N),
        ``n_ned`` the plane's unit normal (None: no plane), ``pressing`` a contact setpoint is
        commanded. Returns the estimate ``mu`` (NaN before any sliding sample)."""
        self.sliding = False
        px, py, pz = p_tool_ned
        prev = self._p_prev
        self._p_prev = (px, py, pz)
        if prev is None or not dt > 0.0:
            return self.mu
        a = min(1.0, dt / VEL_TAU_S)
        v = self._v
        v = self._v = (
            v[0] + a * ((px - prev[0]) / dt - v[0]),
            v[1] + a * ((py - prev[1]) / dt - v[1]),
            v[2] + a * ((pz - prev[2]) / dt - v[2]),
        )
        if not pressing or n_ned is None or v_cmd_ned is None:
            return self.mu
        nx, ny, nz = n_ned
        fx, fy, fz = f_ned
        f_n = fx * nx + fy * ny + fz * nz
        if not f_n >= self.min_force_n:  # NaN fails too
            return self.mu
        cx, cy, cz = v_cmd_ned
        k = cx * nx + cy * ny + cz * nz
        cx, cy, cz = cx - k * nx, cy - k * ny, cz - k * nz
        speed_cmd = math.sqrt(cx * cx + cy * cy + cz * cz)
        if speed_cmd < self.min_speed:
            return self.mu
        tx, ty, tz = cx / speed_cmd, cy / speed_cmd, cz / speed_cmd
        if v[0] * tx + v[1] * ty + v[2] * tz < 0.5 * speed_cmd:  # held back: sticking
            return self.mu
        # the normal part of f drops out of the dot product with the in-plane t
        mu_k = -(fx * tx + fy * ty + fz * tz) / f_n
        if not math.isfinite(mu_k):
            return self.mu
        mu_k = min(max(mu_k, 0.0), MU_MAX)
        w = self._window
        w.append(mu_k)
        if len(w) > WINDOW:
            del w[0]
        s = sorted(w)
        m = len(s) // 2
        med = s[m] if len(s) % 2 else 0.5 * (s[m - 1] + s[m])
        self.sliding = True
        self.samples += 1
        self.t_sliding_s += dt
        if self.samples == 1:
            self.mu = med
        else:
            b = min(1.0, dt / self.tau_s)
            self.mu += b * (med - self.mu)
            self._var += b * ((mu_k - self.mu) ** 2 - self._var)
        self.std = math.sqrt(self._var)
        return self.mu
