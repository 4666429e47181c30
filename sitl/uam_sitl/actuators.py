"""The plant's actuators: four motors and three arm servos, on commands held between steps.

Commands are zero-order held: :meth:`Motors.accept` / :meth:`Servos.accept` take a new
command and the next :meth:`~Motors.step` uses it, as an ESC or a servo holds its last
setpoint. An invalid command (wrong shape, non-finite) is dropped and counted in
``rejected``. Before the first :class:`~uam_fc.messages.ActuatorCommand` the motors are
disarmed; before the first :class:`~uam_fc.messages.ArmCommand` the servos hold the
initial joint angles.

* **Motors**: first-order speed response ``w += (w_cmd - w) (1 - exp(-dt / tau))`` with
  ``w_cmd = Mixer.command_to_speed(u)`` when armed and ``0`` when disarmed (spin-down);
  thrust ``s_i k_f w^2`` (N) per rotor, ``s_i`` the rotor's thrust scale (1 unless the world
  makes a rotor weaker or stronger than the vehicle file says).
* **Servos** (position control inside the servo, as a Dynamixel does):
  ``tau = clip(kp (q_ref - q) + kd (qdot_sp - qdot), +-max_torque)``; above ``max_speed``
  the part that would accelerate the joint further is cut (``tau = 0`` if it pushes the
  same way). ``q_ref`` is the servo's internal reference: it follows ``q_sp`` at up to
  ``max_speed`` (Dynamixel "profile velocity"; for setpoint streams slower than
  ``max_speed`` it equals ``q_sp`` within a step). Deviation from the bare law: without it
  a large setpoint step gives joint 1 (2.5e-4 kg m^2 with armature) 12 rad/s in a single
  1 ms step at full torque, far past the limit the cut is meant to enforce. ``q_sp`` is
  clipped into the joint limits and ``qdot_sp`` to ``+-max_speed``. Joint limits
  themselves act as a stiff spring-damper beyond the range (the same in both engines).

Both run once per 1 kHz plant step on lists of Python floats (no arrays: a 3- or
4-element numpy operation costs more than the arithmetic). Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from uam_fc.config import VehicleParams
from uam_fc.messages import ActuatorCommand, ArmCommand

__all__ = ["Motors", "Servos", "finite_floats"]

_ZERO4 = (0.0, 0.0, 0.0, 0.0)


def finite_floats(value: Any, n: int) -> list | None:
    """``value`` as a list of ``n`` finite floats, or ``None`` if it is not one."""
    if type(value) is np.ndarray and value.shape == (n,) and value.dtype.kind == "f":
        lst = value.tolist()  # the usual command: a float array (one sum catches inf/NaN)
        if math.isfinite(sum(lst)) or all(math.isfinite(v) for v in lst):
            return lst
        return None
    try:
        lst = value.tolist() if isinstance(value, np.ndarray) else list(value)
        if len(lst) != n:
            return None
        lst = [float(v) for v in lst]
    except (TypeError, ValueError):
        return None
    for v in lst:
        if not math.isfinite(v):
            return None
    return lst


class Motors:
    """Four motors of ``vp.motor`` stepped at ``dt`` (s); ``thrust_scale`` (4 numbers > 0):
    each rotor's thrust relative to ``k_f w^2`` (default: all 1).

    After :meth:`step`: ``speed_rad_s`` (4 floats, rad/s) and ``thrust_n`` (4 floats, N,
    along -z FRD at each rotor). ``armed``: of the last accepted command; ``rejected``:
    commands dropped as invalid since :meth:`reset`.
    """

    def __init__(self, vp: VehicleParams, dt: float, thrust_scale=(1.0, 1.0, 1.0, 1.0)):
        m = vp.motor
        scale = finite_floats(thrust_scale, 4)
        if scale is None or min(scale) <= 0.0:
            raise ValueError(f"thrust_scale must be 4 finite numbers > 0, got {thrust_scale!r}")
        # Per-rotor k_f: with a scale of 1.0 it is k_f itself, so the thrusts are the same bits.
        k_f = float(m.thrust_coefficient)
        self._k_f = tuple(k_f * v for v in scale)
        self._w_min, self._w_span = float(m.min_speed), float(m.max_speed - m.min_speed)
        self._alpha = 1.0 - math.exp(-dt / float(m.time_constant)) if m.time_constant > 0.0 else 1.0
        self.reset()

    def reset(self) -> None:
        """Disarmed, stopped, counters cleared."""
        self.armed = False
        self.speed_rad_s = [0.0, 0.0, 0.0, 0.0]
        self._w_cmd = [0.0, 0.0, 0.0, 0.0]
        self.thrust_n = [0.0, 0.0, 0.0, 0.0]
        self.rejected = 0

    def accept(self, cmd: ActuatorCommand) -> None:
        """Hold ``cmd`` (normalised ``motors`` in [0, 1], clipped; ``armed``) from the next step."""
        u = finite_floats(getattr(cmd, "motors", None), 4)
        if u is None:
            self.rejected += 1
            return
        self.armed = bool(cmd.armed)
        w0, span = self._w_min, self._w_span
        self._w_cmd = [w0 + (0.0 if v < 0.0 else (1.0 if v > 1.0 else v)) * span for v in u]

    def step(self) -> list:
        """Advance the speeds one step; returns the rotor thrusts (4 floats, N)."""
        a, (k0, k1, k2, k3) = self._alpha, self._k_f
        w0, w1, w2, w3 = self.speed_rad_s
        c0, c1, c2, c3 = self._w_cmd if self.armed else _ZERO4
        w0, w1, w2, w3 = w0 + a * (c0 - w0), w1 + a * (c1 - w1), w2 + a * (c2 - w2), w3 + a * (c3 - w3)
        self.speed_rad_s = [w0, w1, w2, w3]
        self.thrust_n = f = [k0 * w0 * w0, k1 * w1 * w1, k2 * w2 * w2, k3 * w3 * w3]
        return f


class Servos:
    """The arm's three servos (``vp.servos``, joint limits of ``vp.arm``) stepped at ``dt`` (s).

    After :meth:`step`: ``tau_nm`` (3 floats, N m, servo torque plus the joint-limit
    spring). ``rejected``: commands dropped as invalid since :meth:`reset`.
    """

    # Joint-limit spring-damper (N m/rad, N m s/rad), stable at 1 ms with the armature.
    K_LIMIT, C_LIMIT = 20.0, 0.1

    def __init__(self, vp: VehicleParams, dt: float):
        s = vp.servos
        self._kp, self._kd = float(s.kp), float(s.kd)
        self._tau_max, self._qdot_max = float(s.max_torque), float(s.max_speed)
        self._dq_max = self._qdot_max * dt
        self._q_min = [float(j.limits[0]) for j in vp.arm.joints]
        self._q_max = [float(j.limits[1]) for j in vp.arm.joints]
        self.reset([0.0, 0.0, 0.0])

    def reset(self, q0_rad) -> None:
        """Hold the joint angles ``q0_rad`` (3, rad; the setpoint clipped into the limits) at rest."""
        self.tau_nm = [0.0, 0.0, 0.0]
        self._q_sp = [min(max(float(v), lo), hi) for v, lo, hi in zip(q0_rad, self._q_min, self._q_max)]
        self._qdot_sp = [0.0, 0.0, 0.0]
        self._q_ref = [float(v) for v in q0_rad]
        self.rejected = 0

    def accept(self, cmd: ArmCommand) -> None:
        """Hold ``cmd`` (``q_sp`` rad, ``qdot_sp`` rad/s) from the next step."""
        q = finite_floats(getattr(cmd, "q_sp", None), 3)
        qdot = finite_floats(getattr(cmd, "qdot_sp", None), 3)
        if q is None or qdot is None:
            self.rejected += 1
            return
        (q0, q1, q2), (lo0, lo1, lo2), (hi0, hi1, hi2) = q, self._q_min, self._q_max
        self._q_sp = [min(max(q0, lo0), hi0), min(max(q1, lo1), hi1), min(max(q2, lo2), hi2)]
        vmax = self._qdot_max
        self._qdot_sp = [min(max(qdot[0], -vmax), vmax), min(max(qdot[1], -vmax), vmax), min(max(qdot[2], -vmax), vmax)]

    def step(self, x: list) -> list:
        """Servo torques (3 floats, N m) at the state ``x`` (the plant's 19 floats: joint
        angles ``x[13:16]`` rad, rates ``x[16:19]`` rad/s); moves ``q_ref`` one step."""
        kp, kd, tmax, qdot_max = self._kp, self._kd, self._tau_max, self._qdot_max
        dq_max = self._dq_max
        k_limit, c_limit = self.K_LIMIT, self.C_LIMIT
        tau, q_ref = [], []
        # per joint, zipped rather than indexed (the same arithmetic, fewer lookups at 1 kHz)
        for q, qdot, qs, qdots, qr, lo, hi in zip(
            x[13:16], x[16:19], self._q_sp, self._qdot_sp, self._q_ref, self._q_min, self._q_max
        ):
            e = qs - qr
            qr = qr + (dq_max if e > dq_max else (-dq_max if e < -dq_max else e))
            q_ref.append(qr)
            ti = kp * (qr - q) + kd * (qdots - qdot)
            ti = tmax if ti > tmax else (-tmax if ti < -tmax else ti)
            if (qdot > qdot_max and ti > 0.0) or (qdot < -qdot_max and ti < 0.0):
                ti = 0.0
            if q > hi:
                ti += -k_limit * (q - hi) - (c_limit * qdot if qdot > 0.0 else 0.0)
            elif q < lo:
                ti += -k_limit * (q - lo) - (c_limit * qdot if qdot < 0.0 else 0.0)
            tau.append(ti)
        self.tau_nm, self._q_ref = tau, q_ref
        return tau
