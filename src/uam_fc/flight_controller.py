"""The flight controller: estimators, the thesis' two loops, arm and contact control, mixer.

``FlightController.update`` is called once per base tick (the inner-loop rate). It is
pure: it sees only the samples and setpoints it is given and their timestamps, so the same
object runs in-process, in SITL over MAVLink/Zenoh and on a companion computer.

Per base tick (inner loop, default 500 Hz):
  navigation filter (IMU predict, odometry correct) -> torque Kalman filter (gyro) ->
  attitude law Eqs. 5-6 with the estimated (and, optionally, model-predicted) arm torque ->
  mixer -> motor commands.
On every base tick that brings a wrist sample (the sensor's rate, default 500 Hz):
  the wrist force compensated and low-passed, contact detection on the way in and the
  guard's force check (:meth:`ContactAdmittance.sense`; docs/contact-touchdown.md).
Every ``inner/outer`` ticks (outer loop, default 100 Hz):
  RNEA arm-reaction feedforward -> position law Eq. 7 with the I&I force estimate (or, with
  ``features.force_estimator`` off, the PID baseline of ``features.position_integrator``
  or the plain PD law) -> thrust and desired quaternion.
Every ``inner/arm`` ticks (arm loop, default 100 Hz):
  end-effector target (NED) -> contact admittance along the plane normal with the contact
  guard (:mod:`uam_fc.control.contact_admittance`; on the wrist force, or with
  ``features.wrist_sensor`` off on the force estimated from the disturbance estimates) ->
  IK through the filtered vehicle pose, rate-limited joint setpoints and the joint trim
  (:mod:`uam_fc.control.arm_setpoint`).

The controller only wires these laws; what goes in and out is in :mod:`uam_fc.controller_io`:
every tick returns a :class:`ControlOutput` whose :class:`ControllerFeedback` is all the
rooms around it read between ticks.

``uam_fc.control.ablation`` names the feature combinations the ablation flies.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .config import VehicleParams
from .contact_plan import yaw_authority_nm
from .control.arm_feedforward import arm_wrench
from .control.arm_sample import screen_arm_sample
from .control.arm_setpoint import ArmSetpoint
from .control.attitude import AttitudeController
from .control.contact_admittance import ContactAdmittance
from .control.contact_estimate import ContactForceEstimator
from .control.friction_watch import FrictionWatch
from .control.param_table import rule_violation
from .control.params import ControllerParams
from .control.path_rate import PathRate
from .control.position import PositionController, thrust_acceleration
from .control.position_pid import PositionPidController
from .control.torque_kf import TorqueKalmanFilter
from .control.wrist_ft import WristFt
from .controller_io import ControllerFeedback, ControlOutput, FlightStatus, Setpoints
from .geometry import quat_from_euler, quat_rotate, rotmat9
from .messages import ActuatorCommand, ArmCommand, ArmState, ImuSample, PositionSetpoint, VehicleState
from .model.arm import Arm
from .model.mixer import Mixer
from .nav import NavFilter
from .vectors import dot3, finite_floats, floats, mtv, mv, norm3, rotate
from .wrist_force_tick import WristForceTick

__all__ = ["FlightController", "Setpoints", "ControlOutput", "ControllerFeedback", "FlightStatus"]

_ZERO3 = (0.0, 0.0, 0.0)
_new_tuple = tuple.__new__


class FlightController(WristForceTick):
    """See the module docstring. Construct once; call :meth:`update` every base tick.

    Hot-path note (docs/conventions.md, the hot-path rule): inside a tick the 3-vectors,
    quaternions and rotation matrices are plain Python floats (:mod:`uam_fc.vectors`), the
    navigation state is read straight from :class:`NavFilter`'s float fields, and numpy
    arrays and message objects are built only where they leave the controller (the
    returned commands, :meth:`status`, and the estimator states the log reads).

    :attr:`feedback` is the :class:`ControllerFeedback` of the last tick (the one its
    :class:`ControlOutput` carried), for readers between ticks.
    """

    def __init__(self, vehicle: VehicleParams, params: ControllerParams):
        self.vehicle = vehicle
        self.params = params
        self.arm_model = Arm(vehicle.arm)
        self.mixer = Mixer(vehicle)
        feats = params.features
        # The position law carries the whole vehicle's mass, arm included; the arm feedforward
        # adds only what a rigid point mass at the CoM would not do (see _arm_feedforward).
        position = dataclasses.replace(params.position, mass=vehicle.total_mass)
        self.position = PositionController(position)
        self.position_pid = PositionPidController(position)
        self.contact_estimator = ContactForceEstimator(
            params.position.estimator_rate, use_force=feats.force_estimator, use_torque=feats.torque_estimator
        )
        self.attitude = AttitudeController(params.attitude)
        self.admittance = ContactAdmittance(params.contact)
        self.arm_setpoint = ArmSetpoint(self.arm_model, params.arm)
        self.path_rate = PathRate(params.contact.yaw_slow_headroom)
        self.friction = FrictionWatch(params.contact, yaw_authority_nm(vehicle))  # measured, while sliding
        self.torque_kf = TorqueKalmanFilter(params.torque_kf, np.asarray(vehicle.inertia))
        self.nav = NavFilter(params.nav, vehicle.gravity, 1.0 / params.rates.inner_hz)
        self.wrist_ft = WristFt(params.wrist_ft, vehicle.arm.wrist, self.arm_model)
        self.outer_div = max(1, round(params.rates.inner_hz / params.rates.outer_hz))
        self.arm_div = max(1, round(params.rates.inner_hz / params.rates.arm_hz))
        self.dt_nominal = 1.0 / params.rates.inner_hz
        self._thrust_max_pos = max(float(params.position.thrust_max), 1e-9)
        # Constants of the tick, unpacked once.
        self._dt_min, self._dt_max = params.rates.dt_min, params.rates.dt_max
        self._set_features(feats)
        self._arm_mass = float(vehicle.arm.mass)
        # Vehicle offset from an end-effector-only target: the comfortable tool point in NED.
        pa = params.arm
        self._comfort_ned = quat_rotate(quat_from_euler(0.0, 0.0, pa.yaw), pa.comfort_frd)
        self.reset()

    def new_flight(self) -> None:
        """At arming: the next take-off starts the estimators from scratch (as the first does),
        from the ground the vehicle stands on now; navigation and arm state are kept."""
        self.position.reset()
        self.position_pid.reset()
        self.contact_estimator.reset()
        self.attitude.reset()
        self.torque_kf.reset()
        self.airborne = False
        self._z_ground = self.nav.p_ned[2] if self.nav.initialized else None
        self.tau_hat_frd = [0.0, 0.0, 0.0]
        self.d_hat_ned = np.zeros(3)

    def set_params(self, cp: ControllerParams) -> None:
        """Hot-apply new gains, limits and feature switches from the next :meth:`update` on.

        Nothing is reset: the estimates, the navigation filter, the arm and contact state and
        the tick counters carry on. The loop rates, the torque-KF ``backend`` and the
        navigation ``odometry_rate`` stay as constructed (``reboot_required`` in
        :data:`uam_fc.gcs.params.PARAM_TABLE`); :attr:`params` afterwards holds what is in
        effect. A new position law (``force_estimator``/``position_integrator``) starts from
        zero, a new ``wrist_sensor`` setting from new tares. Call it between two
        :meth:`update` calls; invalid parameters raise ``ValueError`` before anything changes.
        """
        if not isinstance(cp, ControllerParams):
            raise TypeError(f"cp must be ControllerParams, got {type(cp).__name__}")
        old = self.params
        rates = dataclasses.replace(old.rates, dt_min=cp.rates.dt_min, dt_max=cp.rates.dt_max)
        broken = rule_violation("rates", rates)  # dt_min < dt_max, the declared cross-rule
        if broken is not None:
            raise ValueError(f"rates.{broken}")
        feats = cp.features
        # Every check (the dataclasses validate in __post_init__) before anything changes.
        position = dataclasses.replace(cp.position, mass=self.vehicle.total_mass)
        torque_kf = dataclasses.replace(cp.torque_kf, backend=old.torque_kf.backend)
        nav = dataclasses.replace(cp.nav, odometry_rate=old.nav.odometry_rate, history_s=old.nav.history_s)
        pa = cp.arm
        comfort_ned = quat_rotate(quat_from_euler(0.0, 0.0, pa.yaw), pa.comfort_frd)
        self.nav.set_params(nav)  # the only one that computes something that could fail
        self.position.set_params(position)
        self.position_pid.set_params(position)
        self.contact_estimator.set_params(
            position.estimator_rate, use_force=feats.force_estimator, use_torque=feats.torque_estimator
        )
        self.attitude.set_params(cp.attitude)
        self.admittance.set_params(cp.contact)
        self.path_rate.slow_headroom = cp.contact.yaw_slow_headroom
        self.friction.set_params(cp.contact)
        self.arm_setpoint.set_params(cp.arm)
        self.torque_kf.set_params(torque_kf)
        self.wrist_ft.set_params(cp.wrist_ft)
        self.params = dataclasses.replace(cp, rates=rates, torque_kf=torque_kf, nav=nav)
        self._dt_min, self._dt_max = rates.dt_min, rates.dt_max
        use_pid, wrist = self._use_pid, self._wrist
        self._set_features(feats)
        if self._use_pid != use_pid:  # the other law takes over: its state starts from zero
            self.position.reset()
            self.position_pid.reset()
        if self._wrist != wrist:  # the other contact-force source starts afresh (new tares)
            self.contact_estimator.reset()
            self.wrist_ft.reset()
            self._f_est_filt = 0.0
            self._f_tip_filt = [0.0, 0.0, 0.0]
            self.f_tip_frd_filt = np.zeros(3)
        self._comfort_ned = comfort_ned
        self._thrust_max_pos = max(float(position.thrust_max), 1e-9)

    def _set_features(self, feats) -> None:
        self._ff = feats.arm_feedforward
        self._wrist = feats.wrist_sensor
        self._contact_ff = feats.contact_feedforward and feats.wrist_sensor  # no sensor: no input
        self._use_kf = feats.torque_estimator
        # The I&I estimate is an integrator on r itself: with it on, the PID's is not used.
        self._use_pid = feats.position_integrator and not feats.force_estimator
        self._airborne_height = feats.airborne_height

    # ------------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the state of a new controller (what :meth:`new_flight` keeps included)."""
        self.position.reset()
        self.position_pid.reset()
        self.contact_estimator.reset()
        self.attitude.reset()
        self.torque_kf.reset()
        self.nav.reset()
        self.wrist_ft.reset()
        self.admittance.reset()
        self.arm_setpoint.reset()
        self._force_bad = False  # the newest wrist force sample is non-finite or stuck
        self._pressing = False  # a contact setpoint was commanded at the last arm tick
        self.path_rate.reset()
        self.friction.reset()
        self._yaw_limited = False
        self._rp_limited = False
        self.tick = 0
        self._t_last = None
        self.t_outer = None
        self.thrust_n = 0.0
        self._q_d_wxyz = np.array((1.0, 0.0, 0.0, 0.0))
        self._q_d_floats = [1.0, 0.0, 0.0, 0.0]
        self._torque_cmd_frd = [0.0, 0.0, 0.0]
        self.tau_hat_frd = [0.0, 0.0, 0.0]
        self.tau_ff_frd = [0.0, 0.0, 0.0]
        self.f_ff_ned = _ZERO3
        self.d_hat_ned = np.zeros(3)
        self.arm_state: ArmState | None = None
        self._f_tip_filt = [0.0, 0.0, 0.0]  # low-passed wrist force, FRD (floats)
        self._f_touch = [0.0, 0.0, 0.0]  # the touch signal: wrist force lightly low-passed, FRD
        self._t_force = None  # time of the last wrist sample the force tick took
        self.f_tip_frd_filt = np.zeros(3)  # the same as an array, for readers outside the tick
        self._f_est_filt = 0.0  # low-passed sensorless contact force estimate, N
        self.airborne = False
        self.omega_meas = None
        self.rejected_samples = 0
        self.control_faults = 0
        self._motors = [0.0] * self.mixer.n
        self._z_ground = None
        self.p_ref_ned = np.zeros(3)
        self._ee_ref_ned = None
        self._ee_est_ned = _ZERO3
        self._mixer_saturated = False
        self._tilt_limited = False
        self._thrust_limited = False
        self.specific_force_frd = [0.0, 0.0, -self.vehicle.gravity]
        self._thrusts = [0.0] * self.mixer.n
        self.feedback = self._feedback()

    # ------------------------------------------------------------------------------
    def update(
        self,
        t_s: float,
        setpoints: Setpoints,
        odometry: VehicleState | None = None,
        imu: ImuSample | None = None,
        arm: ArmState | None = None,
    ) -> ControlOutput:
        """One base tick. ``odometry``, ``imu``, ``arm``: samples that arrived since the last
        tick (None if none). Returns motor commands, arm setpoints when the arm loop ran, and
        the status."""
        dt = self.dt_nominal if self._t_last is None else t_s - self._t_last
        dt = min(max(dt, self._dt_min), self._dt_max)
        self._t_last = t_s
        nav = self.nav
        if imu is not None:
            w, f = finite_floats(imu.omega_frd, 3), finite_floats(imu.specific_force_frd, 3)
            if w is None or f is None:
                self.rejected_samples += 1
            else:
                nav.predict_floats(imu.t_s, w, f)
                # the rate and specific force with the estimated biases taken out
                sf, ba = self.specific_force_frd, nav.accel_bias_frd
                self.specific_force_frd = [
                    sf[0] + 0.2 * (f[0] - ba[0] - sf[0]),
                    sf[1] + 0.2 * (f[1] - ba[1] - sf[1]),
                    sf[2] + 0.2 * (f[2] - ba[2] - sf[2]),
                ]
                self.omega_meas = nav.omega_frd if nav.initialized else w
        if odometry is not None:
            o = odometry
            p, v = finite_floats(o.p_ned, 3), finite_floats(o.v_ned, 3)
            q, w = finite_floats(o.q_wxyz, 4), finite_floats(o.omega_frd, 3)
            if p is None or v is None or q is None or w is None:
                self.rejected_samples += 1
            else:
                nav.correct_floats(o.t_s, p, v, q, w, t_s)
        if arm is not None:  # joints checked, the wrist force judged (control.arm_sample)
            self.arm_state, self._force_bad, bad = screen_arm_sample(
                arm, self.arm_state, self._pressing, self._force_bad
            )
            self.rejected_samples += bad
        if not nav.initialized:
            return self._output(t_s, None, setpoints)
        # The filtered state as floats: p_ned, v_ned (3-lists), q_wxyz (4-tuple), omega_frd.
        est = (nav.p_ned, nav.v_ned, nav.q_wxyz, nav.omega_frd)
        z = est[0][2]
        if self._z_ground is None:
            self._z_ground = z
        if not self.airborne and self._z_ground - z > self._airborne_height:
            # Take-off: estimators start from scratch (no ground reaction in their memory).
            self.airborne = True
            self.torque_kf.reset()
        if self.omega_meas is None:
            self.omega_meas = list(est[3])
        arm_cmd = None
        tick = self.tick
        try:
            if tick % self.outer_div == 0:
                dt_outer = self.outer_div * self.dt_nominal
                if self.t_outer is not None:
                    dt_outer = min(max(t_s - self.t_outer, self._dt_min), 10 * dt_outer)
                self.t_outer = t_s
                self._outer(est, setpoints, dt_outer)
            if arm is not None and self._wrist and self.arm_state is not None:
                self._force_tick(t_s, est, setpoints)  # every wrist sample: filter, detect, guard
            if tick % self.arm_div == 0:
                arm_cmd = self._arm_loop(t_s, est, setpoints, self.arm_div * dt)
            self._inner(est, self.omega_meas, dt)
        except ValueError:
            # A non-finite intermediate (it should not happen): keep the last good command.
            self.control_faults += 1
        self.tick = tick + 1
        return self._output(t_s, arm_cmd, setpoints)

    def setpoints_due(self) -> bool:
        """Whether the next :meth:`update` runs a loop that reads the setpoints (outer or
        arm); on other ticks the caller may pass the previous ``Setpoints`` unchanged."""
        return self.tick % self.outer_div == 0 or self.tick % self.arm_div == 0

    @property
    def in_contact(self) -> bool:
        """The wrist force (without the wrist sensor: its estimate) says the tool touches
        something (as of the last arm-loop run)."""
        return self.admittance.in_contact

    @property
    def contact_force_meas_n(self) -> float:
        """The normal force the last arm-loop run judged (filtered; N)."""
        return self.admittance.force_n

    @property
    def force_reading_bad(self) -> bool:
        """The newest wrist force sample was non-finite or frozen (the last good one is held)."""
        return self._force_bad

    @property
    def q_sp(self) -> list | None:
        """The last joint setpoint before the trim (floats; None before the first)."""
        return self.arm_setpoint.q_sp

    @property
    def q_d_wxyz(self) -> list:
        """The desired attitude of the last outer-loop run, the attitude law's target (floats)."""
        return self._q_d_floats

    @property
    def ee_ref_ned(self):
        """The tool reference (NED) of the last arm-loop run; None without a world-fixed one."""
        return self._ee_ref_ned

    # ------------------------------------------------------------------------------
    def _arm_feedforward(self, est) -> None:
        """The arm's wrench on the vehicle (:mod:`uam_fc.control.arm_feedforward`), or none."""
        a = self.arm_state
        if not self._ff or a is None:
            self.tau_ff_frd = [0.0, 0.0, 0.0]
            self.f_ff_ned = _ZERO3
            return
        self.tau_ff_frd, self.f_ff_ned = arm_wrench(
            self.arm_model,
            self._arm_mass,
            a.q,
            a.qdot,
            self.arm_setpoint.qddot_ref,
            est[3],
            est[2],
            self.specific_force_frd,
            self._f_tip_filt if self._contact_ff else None,
            self._pressing,
        )

    def _vehicle_reference(self, est, sp: Setpoints) -> PositionSetpoint:
        if sp.vehicle is not None:
            return sp.vehicle
        if sp.ee is not None:
            # Put the vehicle where the arm reaches the target in its comfortable posture.
            return PositionSetpoint(
                np.asarray(sp.ee.p_ned) - self._comfort_ned, np.asarray(sp.ee.v_ned), np.zeros(3), self.params.arm.yaw
            )
        return PositionSetpoint(np.array(est[0]), np.zeros(3), np.zeros(3), 0.0)

    def _outer(self, est, sp: Setpoints, dt: float) -> None:
        self._arm_feedforward(est)
        ref = self._vehicle_reference(est, sp)
        self.p_ref_ned = np.asarray(ref.p_ned, dtype=float)
        args = (est[0], est[1], ref.p_ned, ref.v_ned, ref.a_ned, ref.yaw, dt)
        f_ff = self.f_ff_ned if self._ff else None
        flying = self.airborne and sp.armed
        if self._use_pid:
            res = self.position_pid.update(*args, f_ff_ned=f_ff, integrate=flying)
        else:
            est_on = self.params.features.force_estimator and flying
            pp = self.position.params  # estimator_thrust: the rotors' thrust along the measured attitude
            a_thr = thrust_acceleration(est[2], sum(self._thrusts), pp.mass) if pp.estimator_thrust else None
            # the wrist force is led in the law; not while touching (contact dynamics, stick-slip)
            f_tip = rotate(est[2], *self._f_tip_filt) if f_ff is not None and self._contact_ff else None
            res = self.position.update(
                *args,
                f_ff_ned=f_ff,
                estimate=est_on,
                a_thrust_ned=a_thr,
                f_lead_src_ned=f_tip,
                # free air: no plane pressed and no touch on a world-fixed tool target (a force on a
                # body-fixed tool, as in a hold, is a disturbance to reject, not a contact)
                free=not (self._pressing or (sp.ee is not None and self.admittance.in_contact)),
            )
        self.thrust_n = float(res.thrust_n)
        self._q_d_wxyz = np.asarray(res.q_d_wxyz, dtype=float)
        self._q_d_floats = self._q_d_wxyz.tolist()
        self.d_hat_ned = np.asarray(res.d_hat_ned, dtype=float)
        self._tilt_limited = bool(res.tilt_limited)
        self._thrust_limited = bool(res.thrust_limited)

    def _inner(self, est, omega_meas, dt: float) -> None:
        ff = self._ff
        if self._use_kf and self.airborne:
            self.tau_hat_frd = self.torque_kf.update_floats(
                omega_meas, self._torque_cmd_frd, dt, self.tau_ff_frd if ff else None
            )
        else:
            self.tau_hat_frd = [0.0, 0.0, 0.0]
        tau_total = self.tau_hat_frd
        if ff:
            t = self.tau_ff_frd
            tau_total = [tau_total[0] + t[0], tau_total[1] + t[1], tau_total[2] + t[2]]
        tx, ty, tz = self.attitude.update_floats(est[2], omega_meas, self._q_d_floats, tau_total)
        mixer = self.mixer
        f, achieved, yaw_lim, thrust_lim, rp_lim, headroom = mixer.mix_floats(self.thrust_n, tx, ty, tz)
        self._mixer_saturated = rp_lim or yaw_lim or thrust_lim
        self._yaw_limited, self._rp_limited = yaw_lim, rp_lim
        self.path_rate.update(headroom, dt)
        self._thrusts = f
        self._motors = mixer.thrusts_to_commands(f)
        # The KF's input is the torque the rotors will actually produce.
        self._torque_cmd_frd = [achieved[1], achieved[2], achieved[3]]

    def _arm_loop(self, t_s: float, est, sp: Setpoints, dt: float) -> ArmCommand | None:
        """The arm loop: the contact force, the tool estimate, the admittance
        (:mod:`uam_fc.control.contact_admittance`) and the joint setpoints
        (:mod:`uam_fc.control.arm_setpoint`)."""
        a = self.arm_state
        if a is None:
            return None
        p, v, q = est[0], est[1], est[2]
        R = rotmat9(*q)
        adm = self.admittance
        ff = self._f_tip_filt if self._wrist else self._contact_force(t_s, a, est, R, sp, dt)
        tx, ty, tz = mv(R, *self.arm_model.forward_kinematics_tuple(a.q))
        self._ee_est_ned = (p[0] + tx, p[1] + ty, p[2] + tz)
        if not self._wrist:
            self._sensorless_force(sp, R, (tx, ty, tz), dt)
        adm.follow_task(sp.task)
        self.friction.follow_task(sp.task)
        self._pressing = sp.ee is not None and sp.contact is not None
        force_bad = self._wrist and self._force_bad
        target_frd = None
        v_target_frd = _ZERO3
        self._ee_ref_ned = None
        if sp.ee is not None:
            p_ee = floats(sp.ee.p_ned)
            self._ee_ref_ned = np.array(p_ee)
            watch = (self._ee_est_ned, q, self._yaw_limited, self._rp_limited)
            if sp.contact is not None:
                n = floats(sp.contact.normal_ned)
                f_ned = mv(R, *ff)
                f_n = dot3(f_ned, n) if self._wrist else self._f_est_filt
                f_cmd = self.friction.press(t_s, sp, n, f_ned, self._ee_est_ned, p, adm, dt, self._wrist)
                p_ee = adm.press(t_s, p_ee, n, f_n, f_cmd, force_bad, dt, watch)
            else:  # no plane commanded (e.g. approaching one): contact is any wrist force
                f_n = norm3(ff) if self._wrist else self._f_est_filt
                p_ee = adm.approach(t_s, p_ee, f_n, force_bad, watch)
            target_frd = mtv(R, p_ee[0] - p[0], p_ee[1] - p[1], p_ee[2] - p[2])
            ve = floats(sp.ee.v_ned)
            v_target_frd = mtv(R, ve[0] - v[0], ve[1] - v[1], ve[2] - v[2])
        elif sp.arm_frd is not None:
            target_frd = floats(sp.arm_frd)
            if sp.arm_v_frd is not None:
                v_target_frd = floats(sp.arm_v_frd)
            adm.release()
        normal = sp.contact.normal_ned if sp.contact is not None else None
        q_cmd, qdot = self.arm_setpoint.update(target_frd, v_target_frd, a.q, a.t_s, R, normal, dt)
        return ArmCommand(t_s, np.array(q_cmd), np.array(qdot))

    def _sensorless_force(self, sp: Setpoints, R, tool_frd: tuple, dt: float) -> None:
        """Without the wrist sensor: the contact force from the disturbance estimates,
        low-passed as the wrist force would be (along the plane normal once a plane is
        commanded)."""
        plane = sp.contact if sp.ee is not None else None
        f_est = self.contact_estimator.update(
            self.d_hat_ned.tolist(),
            mv(R, *self.tau_hat_frd),
            tool_frd,
            None if plane is None else floats(plane.normal_ned),
            free=sp.contact is None and not self.admittance.in_contact,
            dt=dt,
        )
        alpha = min(1.0, dt / max(self.params.contact.force_filter_tau, 1e-6))
        self._f_est_filt += alpha * (f_est - self._f_est_filt)

    # ------------------------------------------------------------------------------
    def _output(self, t_s: float, arm_cmd: ArmCommand | None, sp: Setpoints) -> ControlOutput:
        armed = bool(sp.armed) and self.nav.initialized
        motors = np.array(self._motors) if armed else np.zeros(self.mixer.n)
        fb = self.feedback = self._feedback()
        return ControlOutput(ActuatorCommand(t_s, motors, armed), arm_cmd, fb)

    def _feedback(self) -> ControllerFeedback:
        """The feedback of the tick just run. Built every tick, so made the cheap way: the
        tuple directly (a NamedTuple's own constructor costs twice as much)."""
        adm = self.admittance
        guard = adm.guard
        reason = guard.reason
        pr = self.path_rate
        return _new_tuple(
            ControllerFeedback,
            (
                self._t_last or 0.0,
                self.airborne,
                adm.in_contact,
                adm.force_n,
                self._ee_est_ned,
                min(pr.rate, self.friction.rate),
                reason,
                guard.abort if reason else None,
                guard.limit_n,
                adm.chatter.scale,
                pr.headroom,
                self._yaw_limited,
                self.attitude.yaw_given_up,
                self._mixer_saturated,
                self.arm_setpoint.ik_limited,
                self.thrust_n / self._thrust_max_pos,
                self.friction.mu,
                self.friction.moment_nm,
                self.friction.scale,
            ),
        )

    def status(self) -> FlightStatus:
        """Internals for logs and telemetry, built on demand (not on the control path)."""
        nav = self.nav
        return FlightStatus(
            t_s=float(self._t_last or 0.0),
            airborne=self.airborne,
            thrust_n=self.thrust_n,
            q_d_wxyz=np.array(self._q_d_wxyz, dtype=float),
            torque_cmd_frd=np.array(self._torque_cmd_frd, dtype=float),
            tau_hat_frd=np.array(self.tau_hat_frd, dtype=float),
            tau_ff_frd=np.array(self.tau_ff_frd, dtype=float),
            d_hat_ned=np.array(self.d_hat_ned, dtype=float),
            f_ff_ned=np.array(self.f_ff_ned, dtype=float),
            p_ref_ned=np.array(self.p_ref_ned, dtype=float),
            ee_ref_ned=None if self._ee_ref_ned is None else np.array(self._ee_ref_ned, dtype=float),
            ee_est_ned=np.array(self._ee_est_ned, dtype=float),
            contact_force_meas_n=self.admittance.force_n,
            in_contact=self.admittance.in_contact,
            q_sp=np.zeros(3) if self.q_sp is None else np.array(self.q_sp, dtype=float),
            mixer_saturated=self._mixer_saturated,
            tilt_limited=self._tilt_limited,
            thrust_limited=self._thrust_limited,
            ik_limited=self.arm_setpoint.ik_limited,
            nav_p_ned=np.array(nav.p_ned),
            nav_q_wxyz=np.array(nav.q_wxyz),
            nav_gyro_bias_frd=np.array(nav.gyro_bias_frd),
            nav_accel_bias_frd=np.array(nav.accel_bias_frd),
            odometry_age_s=nav.odometry_age_s(nav.t_s),  # on the samples' clock (real time: not t_s)
            nav_lost=self.airborne and nav.lost(nav.t_s),
            nav_dropped=nav.dropped_old + nav.dropped_future,
            rejected_samples=self.rejected_samples,
            control_faults=self.control_faults,
        )
