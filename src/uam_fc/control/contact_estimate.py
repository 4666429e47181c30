"""Sensorless contact force: the tool's normal force from the disturbance estimates.

With ``features.wrist_sensor`` off the wrist force sensor is not read, and the force the
surface applies at the tool is inferred from what the two estimators see of it. A force
``f`` (NED, N) at the tool point ``r`` (NED, m, relative to the vehicle CoM) acts on the
vehicle as the force ``f`` and the torque ``r x f`` about its CoM, so

* the I&I estimate ``d_hat`` (:mod:`uam_fc.control.position`) sees ``f``, but late: its
  error obeys ``z_dot = -k z`` with ``k = estimator_rate`` (1.5 1/s: a 0.67 s lag), i.e.
  ``d_hat = k / (s + k) f`` exactly (for the linear estimate, whatever the control does);
* the Kalman-filter torque ``tau_hat`` (:mod:`uam_fc.control.torque_kf`) sees ``r x f``
  within a few tens of milliseconds, but not the part of ``f`` along ``r``, and it also
  sees every other torque: the arm's weight (without the RNEA feedforward) and friction at
  the tool.

Both also carry slowly varying offsets (the arm's weight, model errors), removed by a
*tare*: the value they had in free air.

Equations (one :meth:`ContactForceEstimator.update` per arm-loop tick, explicit Euler)::

    free    = no contact is commanded and none is detected (the caller's flag)
    d0_dot  = k (d_hat - d0)      while free, else held            force tare
    t0_dot  = k (tau_hat - t0)    always with the force estimate;  torque low-pass
                                  while free only without it       (then a tare)
    dd = d_hat - d0,  dt = tau_hat - t0

    with the plane normal n (unit, out of the surface; the contact force is F n):
        F = n . dd + dt . (r x n) / |r x n|^2          (torque term only if |r x n| >= min_lever)
    without a normal (approaching, no plane commanded yet):
        f = dd + (dt x r) / |r|^2,   F = |f|

The torque term uses ``r x (F n) = tau``: ``F = tau . (r x n) / |r x n|^2``; without a
normal only the part of ``f`` perpendicular to ``r`` is seen, ``(tau x r) / |r|^2``.

With both estimates the torque low-pass ``t0`` runs at the I&I rate ``k`` all the time, so
the torque term is the high-pass ``s / (s + k)`` of the contact torque while the force term
is the low-pass ``k / (s + k)`` of the contact force that I&I itself applies: for a force
along ``n`` the two add up to ``F`` at every frequency (a complementary filter). The sum
responds as fast as the torque estimate, and its steady state is the I&I force, which is
blind to torques: friction at the tool (whose moment ``r x f_t`` leaks into the torque
term) and the arm's weight only give transients that decay at the rate ``k``. With the
torque estimate alone, the torque tare is held from the detection on and friction leaks in
fully; with the force estimate alone the estimate lags by ``1 / k``; with neither it is 0.

Deviations and limits: the estimate is as good as the model behind ``d_hat`` and
``tau_hat``: a tool force the position law's mass model cannot tell from the arm's own
inertial reaction (fast arm motion without the RNEA feedforward) shows up in it. The tare
assumes the free-air offsets hold through the contact (the arm posture changes little
while pressing).

Pure: no I/O, clocks, globals or logging.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ContactEstimateStatus", "ContactForceEstimator"]


@dataclass(frozen=True, slots=True)
class ContactEstimateStatus:
    """Internals after the last update (NED, SI): the tares ``d0_ned`` (N) and ``t0_ned``
    (N m); the two terms of the estimate ``from_force_n`` and ``from_torque_n`` (N, along
    the normal, or of the vector estimate's norm without one); ``force_n`` their sum (the
    returned estimate); ``lever_limited``: the torque term was dropped (``|r x n|`` too
    small); ``free``: the tares followed the estimates this tick."""

    d0_ned: tuple
    t0_ned: tuple
    from_force_n: float
    from_torque_n: float
    force_n: float
    lever_limited: bool
    free: bool


class ContactForceEstimator:
    """See the module docstring.

    ``rate`` 1/s: the I&I estimator rate ``k`` (``position.estimator_rate``);
    ``use_force`` / ``use_torque``: which estimates exist (``features.force_estimator`` /
    ``features.torque_estimator``); ``min_lever`` m: smallest ``|r x n|`` for the torque
    term.
    """

    def __init__(self, rate: float, *, use_force: bool = True, use_torque: bool = True, min_lever: float = 0.03):
        self.set_params(rate, use_force=use_force, use_torque=use_torque, min_lever=min_lever)
        self.reset()

    def set_params(self, rate: float, *, use_force: bool, use_torque: bool, min_lever: float = 0.03) -> None:
        rate, min_lever = float(rate), float(min_lever)
        if not (math.isfinite(rate) and rate > 0.0):
            raise ValueError(f"rate must be finite and > 0 1/s, got {rate}")
        if not (math.isfinite(min_lever) and min_lever > 0.0):
            raise ValueError(f"min_lever must be finite and > 0 m, got {min_lever}")
        self.rate, self.min_lever = rate, min_lever
        self.use_force, self.use_torque = bool(use_force), bool(use_torque)

    def reset(self) -> None:
        """Forget the tares: the next update takes its estimates as free-air values."""
        self._d0 = None
        self._t0 = None
        self._status = ContactEstimateStatus((0.0,) * 3, (0.0,) * 3, 0.0, 0.0, 0.0, False, True)

    def status(self) -> ContactEstimateStatus:
        return self._status

    def update(self, d_hat_ned, tau_hat_ned, r_tool_ned, normal_ned, *, free: bool, dt: float) -> float:
        """The contact force estimate (N): along ``normal_ned`` (unit, out of the surface)
        if given, else the norm of the force vector estimate.

        ``d_hat_ned`` (3,) N: the I&I force estimate; ``tau_hat_ned`` (3,) N m: the
        Kalman-filter torque estimate rotated to NED; ``r_tool_ned`` (3,) m: the tool point
        relative to the vehicle CoM; ``free``: nothing is pressed now (the tares may follow
        the estimates); ``dt`` s: time since the last update. Sequences of 3 floats.
        """
        dx, dy, dz = d_hat_ned
        tx, ty, tz = tau_hat_ned
        k = min(1.0, self.rate * float(dt))
        d0, t0 = self._d0, self._t0
        if d0 is None:
            d0, t0 = (dx, dy, dz), (tx, ty, tz)
        if free:
            d0 = (d0[0] + k * (dx - d0[0]), d0[1] + k * (dy - d0[1]), d0[2] + k * (dz - d0[2]))
        if free or self.use_force:
            t0 = (t0[0] + k * (tx - t0[0]), t0[1] + k * (ty - t0[1]), t0[2] + k * (tz - t0[2]))
        self._d0, self._t0 = d0, t0
        ddx, ddy, ddz = (dx - d0[0], dy - d0[1], dz - d0[2]) if self.use_force else (0.0, 0.0, 0.0)
        dtx, dty, dtz = (tx - t0[0], ty - t0[1], tz - t0[2]) if self.use_torque else (0.0, 0.0, 0.0)
        rx, ry, rz = r_tool_ned
        lever_limited = False
        if normal_ned is not None:
            nx, ny, nz = normal_ned
            f_force = nx * ddx + ny * ddy + nz * ddz
            # r x n, and F = dtau . (r x n) / |r x n|^2
            cx, cy, cz = ry * nz - rz * ny, rz * nx - rx * nz, rx * ny - ry * nx
            c2 = cx * cx + cy * cy + cz * cz
            if c2 >= self.min_lever * self.min_lever:
                f_torque = (dtx * cx + dty * cy + dtz * cz) / c2
            else:
                f_torque = 0.0
                lever_limited = self.use_torque
            force = f_force + f_torque
        else:
            r2 = rx * rx + ry * ry + rz * rz
            if r2 >= self.min_lever * self.min_lever:
                # (dtau x r) / |r|^2: the part of the tool force perpendicular to r
                px = (dty * rz - dtz * ry) / r2
                py = (dtz * rx - dtx * rz) / r2
                pz = (dtx * ry - dty * rx) / r2
            else:
                px = py = pz = 0.0
                lever_limited = self.use_torque
            f_force = math.sqrt(ddx * ddx + ddy * ddy + ddz * ddz)
            f_torque = math.sqrt(px * px + py * py + pz * pz)
            fx, fy, fz = ddx + px, ddy + py, ddz + pz
            force = math.sqrt(fx * fx + fy * fy + fz * fz)
        self._status = ContactEstimateStatus(d0, t0, f_force, f_torque, force, lever_limited, bool(free))
        return force
