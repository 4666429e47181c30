"""The friction's yaw moment predicted from the measured friction, and what the controller does.

With the estimate ``mu`` (:mod:`uam_fc.control.friction_estimate`), the commanded normal force
``F``, the tool's horizontal lever about the CoM ``r`` (NED, tool minus CoM) and the path's
direction of travel ``t`` (unit, in the plane), the contact's yaw moment on the vehicle is

    M = F m,   m = (r x n)_z - mu (r x t)_z = (r_x n_y - r_y n_x) - mu (r_x t_y - r_y t_x)

(``n`` the plane normal; the same law as :func:`uam_fc.contact_plan.contact_yaw_demand`, here
with the friction measured in flight). ``M`` is proportional to ``F``, and only ``F``, ``mu``
and the lever's component across the direction of travel enter: the path's speed does not.
Coulomb friction is the same at any sliding speed, so slowing the path does not lower ``M``;
only a stopped tool (static friction, which the arm does not load) has none. So, per arm tick:

* **force**: the normal force that keeps ``|M|`` within ``share`` x the yaw authority ``A`` is
  ``F_fit = share A / |m|``; the commanded force is scaled down towards it (never below
  ``force_min`` x the mission's force, never above it), at :data:`DOWN_RATE` per second down
  and :data:`UP_RATE` up, so the force loop follows without a step;
* **path clock**: while the moment at the force applied now is above ``share A`` (the force has
  not come down yet) the path slows, linearly to a stop at ``A`` (:attr:`rate`): the stopped tool
  sees only static friction, the force comes down, the path resumes;
* **infeasible**: when even ``force_min`` x the force gives ``|M| > A`` for longer than
  ``trip_s``, the path cannot be flown on this surface (:attr:`infeasible`): the guard ends it
  (reason ``friction_exceeds_yaw_authority``) before the mixer saturates.

The estimate needs the tool to slide; a path whose first motion already needs more yaw than
the vehicle has stalls before it does (the mixer saturates, the path clock stops, the tool
sticks). So the moment per newton is also taken from the **measured** contact force itself,
``|(r x f)_z| / f_n`` (its peak, decaying over :data:`MEASURED_TAU_S`), which a held tool carries too,
and the larger of the two counts for the force scale. The estimate predicts once it has
:data:`USE_CONFIDENCE` (sliding time over the estimator's ``confidence_s``: a tool that slides
into a yaw limit stops again at once), and only with :data:`MIN_CONFIDENCE` can it declare the
path infeasible, and only the estimate slows the path (a held tool's moment must not keep it
held). ``share`` 0 switches the adaptation off (the moment is still predicted and logged). The
direction of travel is the last commanded one while the path is stopped.

Pure: floats in and out.
"""

from __future__ import annotations

import math

__all__ = ["FrictionYaw", "DOWN_RATE", "UP_RATE", "MIN_CONFIDENCE", "USE_CONFIDENCE"]

DOWN_RATE = 4.0  # 1/s, the force scale's fastest fall (from 1 to 0.5 in 0.125 s)
UP_RATE = 0.5  # 1/s, its fastest recovery
MIN_CONFIDENCE = 0.3  # of the estimate, before it may end the path
USE_CONFIDENCE = 0.1  # of the estimate, before it predicts (0.1 s of sliding: 10 samples at 100 Hz)
MEASURED_TAU_S = 2.0  # s, decay of the measured moment per newton's peak
_MIN_SPEED = 1e-3  # m/s, a commanded velocity below this has no direction


class FrictionYaw:
    """See the module docstring. ``update(...)`` every arm tick of a pressed step,
    ``reset()`` at a new step. Read: ``moment_nm`` (predicted ``|M|`` at the mission's force),
    ``scale`` (of the commanded force), ``rate`` (path clock cap, 0..1), ``infeasible``,
    ``need_nm`` (``|M|`` at the lowest allowed force, the figure a trip reports)."""

    def __init__(self, authority_nm: float, share: float, force_min: float, trip_s: float) -> None:
        self.authority_nm = float(authority_nm)
        self.set_params(share, force_min, trip_s)
        self.reset()

    def set_params(self, share: float, force_min: float, trip_s: float) -> None:
        self.share, self.force_min, self.trip_s = float(share), float(force_min), float(trip_s)

    def reset(self) -> None:
        self.moment_nm = 0.0
        self.need_nm = 0.0
        self.scale = 1.0
        self.rate = 1.0
        self.infeasible = False
        self._t_over = 0.0
        self._t_dir = None
        self._m_meas = 0.0

    def update(
        self, mu: float, confidence: float, force_n: float, r_ned, n_ned, v_cmd_ned, dt: float, m_meas: float = 0.0
    ) -> float:
        """One arm tick; returns the force scale. ``mu``, ``confidence``: the estimate;
        ``force_n`` the mission's commanded normal force; ``r_ned`` the tool minus the CoM (m);
        ``n_ned`` the plane's unit normal; ``v_cmd_ned`` the path's commanded tool velocity
        (None or slower than 1 mm/s: the direction of the last tick that had one); ``m_meas``
        the measured contact force's yaw moment per newton of normal force (N m / N, >= 0)."""
        mm = self._m_meas  # peak-held: rises at once, decays over MEASURED_TAU_S
        self._m_meas = m_meas if m_meas > mm else mm + min(1.0, dt / MEASURED_TAU_S) * (m_meas - mm)
        if v_cmd_ned is not None:
            vx, vy, vz = v_cmd_ned
            k = vx * n_ned[0] + vy * n_ned[1] + vz * n_ned[2]
            tx, ty, tz = vx - k * n_ned[0], vy - k * n_ned[1], vz - k * n_ned[2]
            s = math.sqrt(tx * tx + ty * ty + tz * tz)
            if s > _MIN_SPEED:
                self._t_dir = (tx / s, ty / s)
        A = self.authority_nm
        known = math.isfinite(mu) and confidence >= USE_CONFIDENCE and self._t_dir is not None
        m = 0.0
        if known:
            rx, ry = r_ned[0], r_ned[1]
            tx, ty = self._t_dir
            m = abs((rx * n_ned[1] - ry * n_ned[0]) - mu * (rx * ty - ry * tx))
        self.moment_nm = force_n * m
        self.need_nm = self.force_min * self.moment_nm
        m_pred, m = m, max(m, self._m_meas)
        if self.share <= 0.0 or not force_n > 0.0 or not m > 0.0:
            self._relax(dt)
            return self.scale
        target = min(1.0, max(self.force_min, self.share * A / (m * force_n)))
        if target < self.scale:
            self.scale = max(target, self.scale - DOWN_RATE * dt)
        else:
            self.scale = min(target, self.scale + UP_RATE * dt)
        now = self.scale * force_n * m_pred
        lo = self.share * A
        self.rate = 1.0 if now <= lo else (max(0.0, (A - now) / (A - lo)) if A > lo else 0.0)
        sure = known and confidence >= MIN_CONFIDENCE
        self._t_over = self._t_over + dt if sure and self.need_nm > A else 0.0
        self.infeasible = self._t_over > self.trip_s
        return self.scale

    def _relax(self, dt: float) -> None:
        self.scale = min(1.0, self.scale + UP_RATE * dt)
        self.rate = 1.0
        self._t_over = 0.0
