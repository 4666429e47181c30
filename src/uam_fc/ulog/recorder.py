"""The flight's ULog: :class:`FlightUlog` writes the topics of :mod:`uam_fc.ulog.topics` from
what a controller tick has, as the flight goes.

The onboard loop (``uam-fc --ulog PATH``) and the in-process runner (``uam-sitl``) call
:meth:`FlightUlog.record` once per controller tick with the
:class:`~uam_fc.flight_controller.FlightController`, its
:class:`~uam_fc.controller_io.ControlOutput`, the tick's
:class:`~uam_fc.controller_io.Setpoints` and IMU sample; the recorder writes each topic on
its own grid of the log's clock (the controller's time in microseconds), from the first
tick that writes it: the ``fast`` topics (attitude, rates, motors, IMU) at ``fast_hz``,
the ``slow`` ones at ``slow_hz`` on the outer loop's ticks (where the position setpoint
changes; the instants of ``log.npz``'s rows), ``vehicle_status`` when it changes and
once a second. :meth:`FlightUlog.record_truth`
takes a row of the plant's truth (:func:`uam_sitl.plant_log.plant_log_row`'s columns).
:meth:`FlightUlog.message` writes a logged string (the events, the guard's trips).

The recorder only reads the controller: the navigation filter, the feedback, the estimator
attributes ``fc_log_row`` reads too, and two read-only properties the feedback does not
carry (the attitude setpoint ``q_d_wxyz`` and the tool reference ``ee_ref_ned``). The rate setpoint
is the rate the attitude law steers toward: its sliding variable is
``lambda (omega + rho e)`` with ``e`` the attitude error's vector part, so the reference
rate is ``-rho e`` (the law has no separate rate loop).
"""

from __future__ import annotations

import math
from typing import BinaryIO

import numpy as np

from ..control.contact_guard import REASONS
from .topics import ARMING_STATE, GUARD_STATE, N_MOTOR_CHANNELS, NAV_STATE, TOPICS
from .writer import UlogWriter

__all__ = ["FlightUlog", "controller_param_values"]

_NAN = float("nan")
_NAN3 = (_NAN, _NAN, _NAN)
_NAN_MOTORS = [_NAN] * N_MOTOR_CHANNELS


def controller_param_values(cp) -> list[tuple[str, float | int]]:
    """The controller's parameters by their MAVLink names (``uam_fc.gcs.param_defs``), as
    the ground station sees them: INT32 as ints, FLOAT as floats."""
    from ..gcs.param_store import ParamStore  # the ground-station side, loaded only to log

    store = ParamStore(cp)
    out = []
    for name in store.names():
        v = store.get(name)
        out.append((name, int(v) if store.ptype(name) == "INT32" else float(v)))
    return out


def _us(t_s: float) -> int:
    return int(round(t_s * 1e6))


def _rotate(q, x: float, y: float, z: float) -> tuple:
    """``q`` (w, x, y, z) applied to a vector: body to NED."""
    w, a, b, c = q
    tx, ty, tz = 2.0 * (b * z - c * y), 2.0 * (c * x - a * z), 2.0 * (a * y - b * x)
    return (x + w * tx + b * tz - c * ty, y + w * ty + c * tx - a * tz, z + w * tz + a * ty - b * tx)


def _next(t: int, anchor: int | None, period: int) -> tuple[int, int]:
    """The next time due on the grid ``anchor + k period`` after ``t`` (the grid starts at
    the first ``t``), and the anchor: a grid of its own start, without drift."""
    if anchor is None:
        anchor = t
    return t + period - (t - anchor) % period, anchor


def _heading(q) -> float:
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _f3(v):
    """A 3-vector as the writer takes it: a list or tuple as it is (struct checks its length
    and types), an array as a list of floats, None as NaN."""
    if v is None:
        return _NAN3
    if type(v) is np.ndarray:
        return v.tolist()
    return v


class FlightUlog:
    """Writes a flight's ULog to ``f`` (a binary file object, the caller's to open and close).

    ``params``: the :class:`~uam_fc.control.params.ControllerParams` (logged as ULog
    parameters by their MAVLink names, and the source of the rate setpoint's gains).
    ``gravity``: m/s^2, for the local position's acceleration. ``ver_sw``: the software
    version (a git commit) if known; ``ver_hw``: the vehicle (or plant) name.
    ``info``: further ``{key: str | int | float}`` info messages (the mission, the seed).
    """

    def __init__(
        self,
        f: BinaryIO,
        params,
        *,
        gravity: float = 9.81,
        sys_name: str = "uam-fc",
        ver_sw: str | None = None,
        ver_hw: str = "uam-quadrotor-arm",
        info: dict | None = None,
        fast_hz: float = 250.0,
        slow_hz: float = 100.0,
        start_s: float = 0.0,
        flush_period_s: float = 1.0,
    ) -> None:
        w = self.writer = UlogWriter(f, _us(start_s), flush_period_us=_us(flush_period_s))
        for t in TOPICS:
            w.add_format(t.name, t.fields)
        w.info("sys_name", sys_name)
        w.info("ver_hw", ver_hw)
        if ver_sw:
            w.info("ver_sw", str(ver_sw))
        for k, v in (info or {}).items():
            w.info(k, v)
        for name, v in controller_param_values(params):
            w.param(name, v)
        self.ids = {t.name: w.subscribe(t.name) for t in TOPICS}
        self._g = float(gravity)
        self._rho = tuple(float(r) for r in params.attitude.rho)
        self._grids(fast_hz, slow_hz)

    def _grids(self, fast_hz: float, slow_hz: float) -> None:
        self._fast_us = max(1, _us(1.0 / fast_hz))
        self._slow_us = max(1, _us(1.0 / slow_hz))
        self._next_fast = self._next_slow = self._next_truth = -1
        self._anchor_fast = self._anchor_slow = self._anchor_truth = None
        self._status = None
        self._status_us = -(10**12)
        self._nav_state_us = 0
        self._guard_reason = 0

    @classmethod
    def truth_appender(cls, f: BinaryIO, slow_hz: float = 100.0) -> FlightUlog:
        """A recorder that appends the truth topics (:meth:`record_truth`) to a file a
        FlightUlog wrote, ``f`` open at its end: every topic was subscribed there, in the
        order of :data:`~uam_fc.ulog.topics.TOPICS`, so the message ids are known."""
        self = cls.__new__(cls)
        self.writer = UlogWriter.appending(f, [(t.name, t.fields) for t in TOPICS])
        self.ids = {t.name: i for i, t in enumerate(TOPICS)}
        self._grids(250.0, slow_hz)
        return self

    # -- the controller's tick ----------------------------------------------------------
    def record(self, t_s: float, fc, out, sp=None, imu=None, *, mode: str = "mission", failsafe: bool = False) -> None:
        """One controller tick at ``t_s`` (s): ``fc`` the FlightController after its update,
        ``out`` the ControlOutput it returned, ``sp`` the Setpoints it tracked, ``imu`` the
        IMU sample it took (or None); ``mode`` the commander's mode (``NAV_STATE`` key)."""
        t = _us(t_s)
        w = self.writer
        if t >= self._next_fast:
            self._next_fast, self._anchor_fast = _next(t, self._anchor_fast, self._fast_us)
            self._fast(t, fc, out, imu)
        if t >= self._next_slow and fc.t_outer == t_s:  # on the outer loop's ticks, as log.npz
            self._next_slow, self._anchor_slow = _next(t, self._anchor_slow, self._slow_us)
            self._slow(t, fc, out, sp)
        armed = bool(out.actuators.armed)
        status = (NAV_STATE.get(mode, 3), ARMING_STATE["armed" if armed else "disarmed"], bool(failsafe))
        if status != self._status or t - self._status_us >= 1_000_000:
            if self._status is None or status[0] != self._status[0]:
                self._nav_state_us = t
            self._status, self._status_us = status, t
            w.write(self.ids["vehicle_status"], (t, self._nav_state_us, status[0], status[1], 1, status[2]))
        reason = out.feedback.guard_reason
        if reason != self._guard_reason:
            self._guard_reason = reason
            if reason:
                name = REASONS[reason] if 0 < reason < len(REASONS) else str(reason)
                w.log("warning", t, f"contact guard tripped: {name} (limit {out.feedback.guard_limit_n:.1f} N)")
        if out.arm is not None:
            a = out.arm
            w.write(self.ids["arm_joint_setpoint"], (t, *_f3(a.q_sp), *_f3(a.qdot_sp)))
        w.tick(t)

    def _fast(self, t: int, fc, out, imu) -> None:
        w, ids = self.writer, self.ids
        nav = fc.nav
        ts = _us(nav.t_s) if nav.initialized else t
        q = tuple(nav.q_wxyz)
        w.write(ids["vehicle_attitude"], (t, ts, *q))
        qd = tuple(fc.q_d_wxyz)
        thrust = -float(out.feedback.thrust_fraction)
        w.write(ids["vehicle_attitude_setpoint"], (t, _NAN, *qd, 0.0, 0.0, thrust))
        om = fc.omega_meas
        w.write(ids["vehicle_angular_velocity"], (t, ts, *_f3(om), *_NAN3))
        # the attitude error q_e = conj(q_d) q, the short way; the rate reference -rho e
        dw, dx, dy, dz = qd
        qw, qx, qy, qz = q
        ew = dw * qw + dx * qx + dy * qy + dz * qz
        ex = dw * qx - dx * qw - dy * qz + dz * qy
        ey = dw * qy + dx * qz - dy * qw - dz * qx
        ez = dw * qz - dx * qy + dy * qx - dz * qw
        s = -1.0 if ew < 0.0 else 1.0
        r = self._rho
        w.write(ids["vehicle_rates_setpoint"], (t, -r[0] * s * ex, -r[1] * s * ey, -r[2] * s * ez, 0.0, 0.0, thrust))
        m = out.actuators.motors
        m = (m.tolist() if type(m) is np.ndarray else list(m))[:N_MOTOR_CHANNELS]
        m += _NAN_MOTORS[len(m) :]
        w.write(ids["actuator_motors"], (t, t, 0, *m))
        if imu is not None:
            w.write(
                ids["sensor_combined"],
                (t, *_f3(imu.omega_frd), self._fast_us, 0, *_f3(imu.specific_force_frd), self._fast_us),
            )

    def _slow(self, t: int, fc, out, sp) -> None:
        w, ids = self.writer, self.ids
        nav = fc.nav
        fb = out.feedback
        ok = bool(nav.initialized)
        lost = ok and nav.lost(nav.t_s)
        p, v, q = nav.p_ned, nav.v_ned, nav.q_wxyz
        sf = fc.specific_force_frd
        a = _rotate(q, *sf)
        w.write(
            ids["vehicle_local_position"],
            (
                t,
                _us(nav.t_s) if ok else t,
                *_f3(p),
                *_f3(v),
                a[0],
                a[1],
                a[2] + self._g,
                _heading(q),
                ok,
                ok,
                ok,
                ok,
                ok,
                lost,
            ),
        )
        vsp = sp.vehicle if sp is not None else None
        qd = tuple(fc.q_d_wxyz)
        thr = _rotate(qd, 0.0, 0.0, -float(fb.thrust_fraction))
        w.write(
            ids["vehicle_local_position_setpoint"],
            (
                t,
                *_f3(fc.p_ref_ned),
                *(_f3(vsp.v_ned) if vsp is not None else _NAN3),
                *(_f3(vsp.a_ned) if vsp is not None else _NAN3),
                *thr,
                float(vsp.yaw) if vsp is not None else _NAN,
                _NAN,
            ),
        )
        arm = fc.arm_state
        if arm is not None:
            w.write(ids["arm_joint_state"], (t, _us(arm.t_s), *_f3(arm.q), *_f3(arm.qdot), *_f3(arm.f_tip_frd)))
        ee_ref = fc.ee_ref_ned
        w.write(ids["end_effector"], (t, *_f3(fb.ee_est_ned), *_f3(ee_ref), ee_ref is not None))
        c = sp.contact if sp is not None else None
        w.write(
            ids["contact_force"],
            (
                t,
                float(c.force_n) if c is not None else 0.0,
                float(fb.contact_force_n),
                bool(fb.in_contact),
                c is not None,
            ),
        )
        w.write(
            ids["disturbance_estimate"],
            (t, *_f3(fc.tau_hat_frd), *_f3(fc.d_hat_ned), *_f3(fc.tau_ff_frd), *_f3(fc.f_ff_ned)),
        )
        limit = float(fb.guard_limit_n)
        state = "tripped" if fb.guard_reason else ("watching" if math.isfinite(limit) else "disarmed")
        w.write(ids["contact_guard"], (t, limit, float(fb.chatter_scale), GUARD_STATE[state], int(fb.guard_reason)))

    # -- the plant's truth ----------------------------------------------------------------
    def record_truth(self, t_s: float, row: dict) -> bool:
        """The plant's truth at ``t_s`` (s): ``row`` with ``p_ned``, ``v_ned``, ``q_wxyz``,
        ``omega_frd``, ``ee_ned``, ``contact_force_n``, ``in_contact`` (the plant log's
        columns); written on the ``slow_hz`` grid. Returns whether it wrote."""
        t = _us(t_s)
        if t < self._next_truth:
            return False
        self._next_truth, self._anchor_truth = _next(t, self._anchor_truth, self._slow_us)
        w, ids = self.writer, self.ids
        q = tuple(float(x) for x in row["q_wxyz"])
        w.write(
            ids["vehicle_local_position_groundtruth"],
            (t, t, *_f3(row["p_ned"]), *_f3(row["v_ned"]), *_NAN3, _heading(q), True, True, True, True, True, False),
        )
        w.write(ids["vehicle_attitude_groundtruth"], (t, t, *q))
        w.write(ids["vehicle_angular_velocity_groundtruth"], (t, t, *_f3(row["omega_frd"]), *_NAN3))
        w.write(ids["end_effector_groundtruth"], (t, *_f3(row["ee_ned"])))
        w.write(ids["contact_force_groundtruth"], (t, float(row["contact_force_n"]), bool(row["in_contact"])))
        w.tick(t)
        return True

    # -- strings and the end --------------------------------------------------------------
    def message(self, t_s: float, text: str, level: str = "info") -> None:
        """A logged string at ``t_s`` (an event, a warning), ``level`` as :data:`LOG_LEVELS`."""
        self.writer.log(level, _us(t_s), text)

    def close(self) -> None:
        """Flush what is buffered (the file stays the caller's)."""
        self.writer.close()
