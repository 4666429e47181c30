"""The measured friction in the arm loop: the estimate, its yaw moment, and what it changes.

Joins :class:`~uam_fc.control.friction_estimate.FrictionEstimator` (the Coulomb coefficient
from the wrist force while the tool slides) and :class:`~uam_fc.control.friction_yaw.FrictionYaw`
(the yaw moment it predicts, the force scale and path-clock cap that keep it within the share of
the yaw authority, and when the path cannot be flown) for the flight controller: per arm tick of
a pressed step it takes the tick's setpoints and measurements, returns the normal force to
command, caps the path clock (:attr:`rate`) and trips the contact guard with
``friction_exceeds_yaw_authority`` when the path is infeasible. A new contact step starts a new
estimate (each step may press another surface).

Pure: the caller passes the time and the measurements.
"""

from __future__ import annotations

import math

from ..vectors import dot3
from .friction_estimate import FrictionEstimator
from .friction_yaw import FrictionYaw

__all__ = ["FrictionWatch", "TRIP_REASON"]

TRIP_REASON = "friction_exceeds_yaw_authority"


class FrictionWatch:
    """See the module docstring. ``follow_task(task)`` every arm tick, ``press(...)`` (or
    ``update(...)``) on the ticks a plane is pressed. Read: ``mu`` (NaN before any sliding sample), ``confidence``,
    ``moment_nm`` (predicted at the mission's force), ``scale``, ``rate``."""

    def __init__(self, params, authority_nm: float) -> None:
        """``params``: the controller's ``contact`` section; ``authority_nm`` the mixer's yaw
        torque at hover (:func:`uam_fc.contact_plan.yaw_authority_nm`)."""
        self.estimator = FrictionEstimator()
        self.yaw = FrictionYaw(authority_nm, 0.0, 1.0, 1.0)
        self.set_params(params)
        self.step = None

    def set_params(self, params) -> None:
        self.estimator.min_speed = float(params.friction_min_speed)
        self.estimator.min_force_n = float(params.contact_threshold)
        self.yaw.set_params(params.friction_yaw_share, params.friction_force_min, params.friction_trip_s)

    def reset(self) -> None:
        self.estimator.reset()
        self.yaw.reset()

    def follow_task(self, task) -> None:
        """A new contact step (or none) starts afresh."""
        step = None if task is None else task.step
        if step != self.step:
            self.step = step
            self.reset()

    @property
    def mu(self) -> float:
        return self.estimator.mu

    @property
    def confidence(self) -> float:
        return self.estimator.confidence

    @property
    def moment_nm(self) -> float:
        return self.yaw.moment_nm

    @property
    def scale(self) -> float:
        return self.yaw.scale

    @property
    def rate(self) -> float:
        return self.yaw.rate

    def press(self, t_s: float, sp, n_ned, f_ned, tool_ned, com_ned, admittance, dt: float, wrist: bool) -> float:
        """:meth:`update` from the controller's tick: ``sp`` its :class:`~uam_fc.controller_io.
        Setpoints` (a plane and a tool target commanded), ``admittance`` its contact admittance
        (the guard and the depth). Without the wrist sensor there is no tangential force to
        measure: the mission's force unchanged."""
        force_n = float(sp.contact.force_n)
        if not wrist:
            return force_n
        v = sp.ee.v_ned
        v_cmd = (float(v[0]), float(v[1]), float(v[2]))
        return self.update(
            t_s, force_n, n_ned, v_cmd, f_ned, tool_ned, com_ned, admittance.guard, admittance.depth_m, dt
        )

    def update(self, t_s: float, force_cmd_n: float, n_ned, v_cmd_ned, f_ned, tool_ned, com_ned, guard, depth_m, dt):
        """One pressed arm tick: ``force_cmd_n`` the mission's normal force, ``n_ned`` the plane
        normal, ``v_cmd_ned`` the commanded tool velocity, ``f_ned`` the wrist's contact force,
        ``tool_ned`` and ``com_ned`` the tool's and the vehicle's estimated positions, ``guard``
        the contact guard (tripped here when the path is infeasible), ``depth_m`` the
        admittance's push. Returns the normal force to command."""
        est = self.estimator
        mu = est.update(tool_ned, v_cmd_ned, f_ned, n_ned, True, dt)
        r = (tool_ned[0] - com_ned[0], tool_ned[1] - com_ned[1])
        y = self.yaw
        f_n = dot3(f_ned, n_ned)
        m_meas = abs(r[0] * f_ned[1] - r[1] * f_ned[0]) / f_n if f_n > est.min_force_n else 0.0
        scale = y.update(
            mu, est.confidence, force_cmd_n, r, n_ned, v_cmd_ned, dt, m_meas if math.isfinite(m_meas) else 0.0
        )
        if y.infeasible and guard.armed and not guard.tripped and math.isfinite(mu):
            f_low = y.force_min * force_cmd_n
            guard.trip(
                t_s,
                TRIP_REASON,
                force_cmd_n * scale,
                depth_m,
                f"measured friction {mu:.2f}: {y.need_nm:.3f} N m of yaw at {f_low:.2f} N against "
                f"{y.authority_nm:.3f} N m available",
            )
        return force_cmd_n * scale
