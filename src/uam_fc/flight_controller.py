"""The flight controller: estimators, the thesis' two loops, arm and contact control, mixer.

``FlightController.update`` is called once per base tick (the inner-loop rate). It is
pure: it sees only the samples and setpoints it is given and their timestamps, so the same
object runs in-process, in SITL over MAVLink/Zenoh and on a companion computer.

Per base tick (inner loop, default 500 Hz):
  navigation filter (IMU predict, odometry correct) -> torque Kalman filter (gyro) ->
  attitude law Eqs. 5-6 with the estimated (and, optionally, model-predicted) arm torque ->
  mixer -> motor commands.
Every ``inner/outer`` ticks (outer loop, default 100 Hz):
  RNEA arm-reaction feedforward -> position law Eq. 7 with the I&I force estimate (or, with
  ``features.force_estimator`` off, the PID baseline of ``features.position_integrator``
  or the plain PD law) -> thrust and desired quaternion.
Every ``inner/arm`` ticks (arm loop, default 100 Hz):
  end-effector target (NED) -> contact admittance along the plane normal (on the wrist
  force, or with ``features.wrist_sensor`` off on the force estimated from the disturbance
  estimates) -> IK through the filtered vehicle pose -> rate-limited joint setpoints.

``uam_fc.control.ablation`` names the feature combinations the ablation flies.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .config import VehicleParams
from .control.attitude import AttitudeController
from .control.joint_trim import JointTrim
from .control.contact_estimate import ContactForceEstimator
from .control.chatter import ChatterScale
from .control.contact_guard import ContactGuard, GuardInput
from .control.param_table import rule_violation
from .control.params import ControllerParams
from .control.position import PositionController
from .control.position_pid import PositionPidController
from .control.torque_kf import TorqueKalmanFilter
from .control.wrist_ft import WristFt
from .geometry import quat_from_euler, quat_rotate, rotmat9
from .messages import (
    ActuatorCommand,
    ArmCommand,
    ArmState,
    ContactSetpoint,
    ContactTask,
    EndEffectorSetpoint,
    ImuSample,
    PositionSetpoint,
    VehicleState,
)
from .model.arm import Arm, Unreachable
from .model.mixer import Mixer
from .nav import NavFilter

#: The wrist sensor's tare "step" on the ground before take-off (contact steps count from 0).
GROUND_TARE = -1

__all__ = ["FlightController", "Setpoints", "ControlOutput", "FlightStatus"]


@dataclass(frozen=True, slots=True)
class Setpoints:
    """What the mission asks of the vehicle this tick.

    ``vehicle``: the CoM reference, or None to derive it from the end-effector target so the
    arm stays near its comfortable posture. ``ee``: tool target in NED, or ``arm_frd``: tool
    target relative to the vehicle (FRD), moving at ``arm_v_frd`` (m/s, FRD; None: at rest);
    neither -> hold the arm. ``contact``: press on a plane. ``armed``: motors on.
    ``task``: the contact step the guard watches (:mod:`uam_fc.control.contact_guard`), from
    its approach to its end; None: no guard.
    """

    vehicle: PositionSetpoint | None = None
    ee: EndEffectorSetpoint | None = None
    arm_frd: np.ndarray | None = None
    contact: ContactSetpoint | None = None
    armed: bool = True
    arm_v_frd: np.ndarray | None = None
    task: ContactTask | None = None


@dataclass(frozen=True, slots=True)
class FlightStatus:
    """Internals the runner logs and streams (SI, frames in names)."""

    t_s: float
    airborne: bool
    thrust_n: float
    q_d_wxyz: np.ndarray
    torque_cmd_frd: np.ndarray
    tau_hat_frd: np.ndarray  # Kalman-filter disturbance torque (what the model does not explain)
    tau_ff_frd: np.ndarray  # RNEA-predicted arm torque on the vehicle
    d_hat_ned: np.ndarray  # I&I disturbance force estimate (PID baseline: its integrator force)
    f_ff_ned: np.ndarray  # RNEA-predicted arm force on the vehicle
    p_ref_ned: np.ndarray
    ee_ref_ned: np.ndarray | None
    ee_est_ned: np.ndarray
    contact_force_meas_n: float  # measured (without wrist sensor: estimated) normal force, filtered, N
    in_contact: bool
    q_sp: np.ndarray
    mixer_saturated: bool
    tilt_limited: bool
    thrust_limited: bool
    ik_limited: bool
    nav_p_ned: np.ndarray
    nav_q_wxyz: np.ndarray
    nav_gyro_bias_frd: np.ndarray  # rad/s, estimated
    nav_accel_bias_frd: np.ndarray  # m/s^2, estimated
    odometry_age_s: float  # s from the newest fused odometry measurement to the newest IMU sample
    nav_lost: bool  # in flight, odometry older than nav.dead_reckoning_s
    nav_dropped: int  # odometry samples dropped: older than the history or from the future
    rejected_samples: int  # non-finite odometry/IMU/arm samples dropped
    control_faults: int  # ticks whose command was non-finite (last good command kept)


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """Motor commands every tick; joint setpoints on ticks where the arm loop ran."""

    actuators: ActuatorCommand
    arm: ArmCommand | None


_ZERO3 = (0.0, 0.0, 0.0)


class FlightController:
    """See the module docstring. Construct once; call :meth:`update` every base tick.

    Hot-path note (docs/conventions.md, the hot-path rule): inside a tick the 3-vectors, quaternions and
    rotation matrices are plain Python floats (tuples/lists; matrices row-major 9-tuples),
    the navigation state is read straight from :class:`NavFilter`'s float fields, and numpy
    arrays and message objects are built only where they leave the controller (the
    returned commands, :meth:`status`, and the attributes the runner reads).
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
        self.contact_estimator = ContactForceEstimator(params.position.estimator_rate,
                                                       use_force=feats.force_estimator,
                                                       use_torque=feats.torque_estimator)
        self.attitude = AttitudeController(params.attitude)
        self.joint_trim = JointTrim(params.arm.joint_trim_rate, params.arm.joint_trim_max)
        self.guard = ContactGuard(params.contact)
        self.chatter = ChatterScale()
        self.torque_kf = TorqueKalmanFilter(params.torque_kf, np.asarray(vehicle.inertia))
        self.nav = NavFilter(params.nav, vehicle.gravity, 1.0 / params.rates.inner_hz)
        self.wrist_ft = WristFt(params.wrist_ft, vehicle.arm.wrist, self.arm_model)
        self.outer_div = max(1, round(params.rates.inner_hz / params.rates.outer_hz))
        self.arm_div = max(1, round(params.rates.inner_hz / params.rates.arm_hz))
        self.dt_nominal = 1.0 / params.rates.inner_hz
        # Shoulder (joint-2 axis point) and reach of the planar joints 2-3, for workspace edges.
        _, origins = self.arm_model.frames(np.zeros(3))
        self.shoulder_frd = origins[1]
        self._shoulder = tuple(origins[1].tolist())
        tool = vehicle.arm.tool
        self.reach = float(vehicle.arm.joints[2].a + math.hypot(tool[0], tool[1]))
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
        self.z_ground = self.nav.p_ned[2] if self.nav.initialized else None
        self.tau_hat_frd = [0.0, 0.0, 0.0]
        self.d_hat_ned = np.zeros(3)

    def set_params(self, cp: ControllerParams) -> None:
        """Hot-apply new gains, limits and feature switches from the next :meth:`update` on.

        Nothing is reset: the torque-KF estimate and covariance, the I&I force estimate
        (see :meth:`PositionController.set_params`), the navigation filter, the arm and
        contact state and the tick counters carry on. What cannot change while running is
        kept as constructed: the loop rates ``inner_hz``/``outer_hz``/``arm_hz`` (the tick
        divisors), the torque-KF ``backend`` and the navigation ``odometry_rate``; the new
        values of those only take effect in a new controller (``reboot_required`` in
        :data:`uam_fc.gcs.params.PARAM_TABLE`). The ``dt_min``/``dt_max`` clamps are applied.
        :attr:`params` afterwards holds what is in effect.

        A change of the position law (``force_estimator``/``position_integrator``) starts
        the new law's estimate or integrator from zero, a change of ``wrist_sensor`` the new
        contact-force source (sensorless: new free-air tares).

        Call it between two :meth:`update` calls, from the thread that calls ``update``.
        Invalid parameters raise ``ValueError`` before anything changes.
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
        self.contact_estimator.set_params(position.estimator_rate, use_force=feats.force_estimator,
                                          use_torque=feats.torque_estimator)
        self.attitude.set_params(cp.attitude)
        self.joint_trim.set_params(cp.arm.joint_trim_rate, cp.arm.joint_trim_max)
        self.guard.set_params(cp.contact)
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
        self._ik_memo = None  # its result depends on arm.workspace_margin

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
        self.position.reset()
        self.position_pid.reset()
        self.contact_estimator.reset()
        self.attitude.reset()
        self.torque_kf.reset()
        self.nav.reset()
        self.wrist_ft.reset()
        self.joint_trim.reset()
        self.guard.disarm()
        self._force_bad = False  # the newest wrist force sample is non-finite or stuck
        self._pressing = False  # a contact setpoint was commanded at the last arm tick
        self._normal = None  # the plane normal of the contact step's last pressed tick (NED)
        self.chatter.reset()  # the admittance gains' scale while the force chatters
        self.yaw_headroom = 1.0  # of the last mix (Mixer.yaw_headroom)
        self._yaw_headroom_filt = 1.0  # low-passed (50 ms) for the path rate
        self.path_rate = 1.0  # how fast the sequencer may trace a pressed path (0..1)
        self.yaw_limited = False
        self.rp_limited = False
        self._trim_t_s = None  # time of the arm state the trim last integrated
        self.tick = 0
        self.t_last = None
        self.t_outer = None
        self.thrust_n = 0.0
        self.q_d_wxyz = np.array((1.0, 0.0, 0.0, 0.0))
        self.torque_cmd_frd = [0.0, 0.0, 0.0]
        self.tau_hat_frd = [0.0, 0.0, 0.0]
        self.tau_ff_frd = [0.0, 0.0, 0.0]
        self.f_ff_ned = _ZERO3
        self.d_hat_ned = np.zeros(3)
        self.arm_state: ArmState | None = None
        self.q_sp: list | None = None  # floats; status() and ArmCommand carry arrays
        self.qdot_sp = [0.0, 0.0, 0.0]
        self.qddot_ref = [0.0, 0.0, 0.0]
        self._f_tip_filt = [0.0, 0.0, 0.0]  # low-passed wrist force, FRD (floats)
        self.f_tip_frd_filt = np.zeros(3)  # the same as an array, for readers outside the tick
        self.contact_force_meas_n = 0.0
        self._f_est_filt = 0.0  # low-passed sensorless contact force estimate, N
        self._in_contact = False
        self.contact_depth = 0.0
        self.airborne = False
        self.omega_meas = None
        self.rejected_samples = 0
        self.control_faults = 0
        self.motors = [0.0] * self.mixer.n
        self.z_ground = None
        self.p_ref_ned = np.zeros(3)
        self.ee_ref_ned = None
        self.ee_est_ned = _ZERO3
        self.mixer_saturated = False
        self.tilt_limited = False
        self.thrust_limited = False
        self.ik_limited = False
        self._ik_memo = None  # (target, seed, result) of the last IK
        self.specific_force_frd = [0.0, 0.0, -self.vehicle.gravity]
        self.thrusts = [0.0] * self.mixer.n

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
        dt = self.dt_nominal if self.t_last is None else t_s - self.t_last
        dt = min(max(dt, self._dt_min), self._dt_max)
        self.t_last = t_s
        nav = self.nav
        if imu is not None:
            w, f = _vec(imu.omega_frd, 3), _vec(imu.specific_force_frd, 3)
            if w is not None and f is not None:
                if _all_finite(w + f):
                    nav.predict_floats(imu.t_s, w, f)
                    # the rate and specific force with the estimated biases taken out
                    sf, ba = self.specific_force_frd, nav.accel_bias_frd
                    self.specific_force_frd = [sf[0] + 0.2 * (f[0] - ba[0] - sf[0]), sf[1] + 0.2 * (f[1] - ba[1] - sf[1]),
                                               sf[2] + 0.2 * (f[2] - ba[2] - sf[2])]
                    self.omega_meas = nav.omega_frd if nav.initialized else w
                else:
                    self.rejected_samples += 1
            elif _finite(imu.omega_frd, imu.specific_force_frd):  # not numeric 3-arrays
                nav.predict(imu)
                sf, ba = self.specific_force_frd, nav.accel_bias_frd
                f = imu.specific_force_frd
                self.specific_force_frd = [sf[i] + 0.2 * (float(f[i]) - ba[i] - sf[i]) for i in range(3)]
                self.omega_meas = nav.omega_frd if nav.initialized else [float(v) for v in imu.omega_frd]
            else:
                self.rejected_samples += 1
        if odometry is not None:
            o = odometry
            p, v, q, w = _vec(o.p_ned, 3), _vec(o.v_ned, 3), _vec(o.q_wxyz, 4), _vec(o.omega_frd, 3)
            if p is not None and v is not None and q is not None and w is not None:
                if _all_finite(p + v + q + w):
                    nav.correct_floats(o.t_s, p, v, q, w, t_s)
                else:
                    self.rejected_samples += 1
            elif _finite(o.p_ned, o.v_ned, o.q_wxyz, o.omega_frd):  # not numeric arrays
                nav.correct(o, t_s)
            else:
                self.rejected_samples += 1
        if arm is not None:
            self._take_arm(arm)
        if not nav.initialized:
            return self._output(t_s, None, setpoints)
        # The filtered state as floats: p_ned, v_ned (3-lists), q_wxyz (4-tuple), omega_frd.
        est = (nav.p_ned, nav.v_ned, nav.q_wxyz, nav.omega_frd)
        z = est[0][2]
        if self.z_ground is None:
            self.z_ground = z
        if not self.airborne and self.z_ground - z > self._airborne_height:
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
            if tick % self.arm_div == 0:
                arm_cmd = self._arm_loop(t_s, est, setpoints, self.arm_div * dt)
            self._inner(est, self.omega_meas, dt)
        except ValueError:
            # A non-finite intermediate (it should not happen): keep the last good command.
            self.control_faults += 1
        self.tick = tick + 1
        return self._output(t_s, arm_cmd, setpoints)

    def _take_arm(self, arm: ArmState) -> None:
        """A new arm sample. Joints not finite: dropped (counted). A wrist force that is not
        finite, or while pressing repeats the previous sample bit for bit (a frozen sensor:
        a live one is never that quiet under load), is a bad force reading: the joints are
        kept, the force is the last good one, and the force loop holds still until a good
        reading comes back (the guard trips if none comes within its timeout)."""
        q, qdot, f = _vec(arm.q, 3), _vec(arm.qdot, 3), _vec(arm.f_tip_frd, 3)
        if q is not None and qdot is not None:
            joints_ok = _all_finite(q + qdot)
        else:
            joints_ok = _finite(arm.q, arm.qdot)
        if not joints_ok:
            self.rejected_samples += 1
            return
        force_ok = _all_finite(f) if f is not None else _finite(arm.f_tip_frd)
        last = self.arm_state
        if last is not None and arm.t_s == last.t_s:
            return  # the same sample again (a link repeat): nothing new
        if force_ok and (self._pressing or self._force_bad) and last is not None:
            # under load a live sensor never repeats itself bit for bit, nor reads exactly 0;
            # a reading found dead stays dead until it changes
            fs = tuple(_floats(arm.f_tip_frd))
            force_ok = not _same_floats(fs, tuple(_floats(last.f_tip_frd))) and fs != (0.0, 0.0, 0.0)
        elif not force_ok:
            self.rejected_samples += 1
        if not force_ok:  # the stored force is always finite: the last good one
            good = last.f_tip_frd if last is not None else np.zeros(3)
            arm = dataclasses.replace(arm, f_tip_frd=np.array(good, dtype=float))
        self._force_bad = not force_ok
        self.arm_state = arm

    def setpoints_due(self) -> bool:
        """Whether the next :meth:`update` runs a loop that reads the setpoints (outer or
        arm); on other ticks the caller may pass the previous ``Setpoints`` unchanged."""
        return self.tick % self.outer_div == 0 or self.tick % self.arm_div == 0

    @property
    def in_contact(self) -> bool:
        """The wrist force (without the wrist sensor: its estimate) says the tool touches
        something (as of the last arm-loop run)."""
        return self._in_contact

    # ------------------------------------------------------------------------------
    def _arm_feedforward(self, est) -> None:
        """RNEA-predicted wrench of the arm on the vehicle (Eqs. 3-4 with the vehicle's motion).

        The torque is the whole RNEA torque about the vehicle CoM. The force leaves out the
        arm's reaction to the vehicle's own linear acceleration, ``-m_arm s`` (``s`` the specific
        force): the position law already carries it through the total mass, at once, while the
        RNEA could only give it from the low-passed accelerometer, a lagged and noisy
        acceleration feedback on a fifth of the mass (which cost mission 1 0.5 mm of hold and
        mission 2 0.8 mm of position RMS, median of seeds 0-5). What is left is what the arm
        does beyond a rigid point mass at the CoM: its joint motion, the rotation terms of its
        offset CoM, and the measured tip force.

        While pressing, the tip force's yaw moment is left out (the torque KF takes it): the
        in-plane force of a tool held by friction swings at the stick-slip of the contact, and
        fed forward it drove the yaw loop into saturation with the KF fighting it (a table at
        4.5 N and friction 0.48: +-0.2 N m at ~7 Hz, the mixer's yaw saturated half the time,
        the guard tripped; without that moment the run completed). Its roll/pitch moment and
        its force stay: they carry the contact's weight on the vehicle."""
        if not self._ff or self.arm_state is None:
            self.tau_ff_frd = [0.0, 0.0, 0.0]
            self.f_ff_ned = _ZERO3
            return
        a = self.arm_state
        f_tip = self._f_tip_filt if self._contact_ff else None
        w = self.arm_model.inverse_dynamics_tuple(
            a.q, a.qdot, self.qddot_ref, est[3], _ZERO3, self.specific_force_frd, f_tip, None
        )
        tz = w[8]
        if f_tip is not None and self._pressing:
            # the wrist force's yaw moment about the CoM, r_x f_y - r_y f_x, is left to the
            # torque KF while pressing (see the docstring)
            rx, ry, _ = self.arm_model.forward_kinematics_tuple(a.q)
            tz -= rx * f_tip[1] - ry * f_tip[0]
        self.tau_ff_frd = [w[6], w[7], tz]
        ma, sf = self._arm_mass, self.specific_force_frd
        self.f_ff_ned = _rotate(est[2], w[3] + ma * sf[0], w[4] + ma * sf[1], w[5] + ma * sf[2])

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
        if self._use_pid:
            res = self.position_pid.update(
                est[0], est[1], ref.p_ned, ref.v_ned, ref.a_ned, ref.yaw, dt,
                f_ff_ned=self.f_ff_ned if self._ff else None,
                integrate=self.airborne and sp.armed,
            )
        else:
            estimate = self.params.features.force_estimator and self.airborne and sp.armed
            res = self.position.update(
                est[0], est[1], ref.p_ned, ref.v_ned, ref.a_ned, ref.yaw, dt,
                f_ff_ned=self.f_ff_ned if self._ff else None,
                estimate=estimate,
            )
        self.thrust_n = float(res.thrust_n)
        self.q_d_wxyz = np.asarray(res.q_d_wxyz, dtype=float)
        self.d_hat_ned = np.asarray(res.d_hat_ned, dtype=float)
        self.tilt_limited = bool(res.tilt_limited)
        self.thrust_limited = bool(res.thrust_limited)

    def _inner(self, est, omega_meas, dt: float) -> None:
        ff = self._ff
        if self._use_kf and self.airborne:
            self.tau_hat_frd = self.torque_kf.update_floats(omega_meas, self.torque_cmd_frd, dt,
                                                            self.tau_ff_frd if ff else None)
        else:
            self.tau_hat_frd = [0.0, 0.0, 0.0]
        tau_total = self.tau_hat_frd
        if ff:
            t = self.tau_ff_frd
            tau_total = [tau_total[0] + t[0], tau_total[1] + t[1], tau_total[2] + t[2]]
        tx, ty, tz = self.attitude.update_floats(est[2], omega_meas, self.q_d_wxyz, tau_total)
        mixer = self.mixer
        f, achieved, yaw_lim, thrust_lim, rp_lim = mixer.mix_floats(self.thrust_n, tx, ty, tz)
        self.mixer_saturated = rp_lim or yaw_lim or thrust_lim
        self.yaw_limited, self.rp_limited = yaw_lim, rp_lim
        self._update_path_rate(mixer.yaw_headroom(tz), dt)
        self.thrusts = f
        self.motors = mixer.thrusts_to_commands(f)
        # The KF's input is the torque the rotors will actually produce.
        self.torque_cmd_frd = [achieved[1], achieved[2], achieved[3]]

    def _arm_loop(self, t_s: float, est, sp: Setpoints, dt: float) -> ArmCommand | None:
        a = self.arm_state
        if a is None:
            return None
        pa = self.params.arm
        pc = self.params.contact
        p, v, q = est[0], est[1], est[2]
        # Wrist force: low-pass, and its normal component when pressing on a plane.
        alpha = min(1.0, dt / max(pc.force_filter_tau, 1e-6))
        ff = self._f_tip_filt
        R = rotmat9(*q)
        if self._wrist:
            fm = _floats(a.f_tip_frd)
            wf = self.params.wrist_ft
            if wf.compensate_tool or wf.tare or wf.track_bias:
                # the raw reading (its faults judged in _take_arm) less the tool load and bias
                fm = self._wrist_force(t_s, a, fm, est, R, sp, dt)
            if self._force_bad and self.guard.tripped:
                # the held reading fades out with the force the tool is letting go of: the
                # arm feedforward must not keep pushing against a contact that has ended
                k = self.guard.fraction(t_s)
                fm = [fm[0] * k, fm[1] * k, fm[2] * k]
            ff = [ff[0] + alpha * (fm[0] - ff[0]), ff[1] + alpha * (fm[1] - ff[1]), ff[2] + alpha * (fm[2] - ff[2])]
            self._f_tip_filt = ff
            self.f_tip_frd_filt = np.array(ff)
        arm_model = self.arm_model
        tx, ty, tz = _mv(R, *arm_model.forward_kinematics_tuple(a.q))
        self.ee_est_ned = (p[0] + tx, p[1] + ty, p[2] + tz)
        if not self._wrist:
            # Sensorless: the contact force from the disturbance estimates, low-passed as the
            # wrist force would be (along the plane normal once a plane is commanded).
            plane = sp.contact if sp.ee is not None else None
            f_est = self.contact_estimator.update(
                self.d_hat_ned.tolist(), _mv(R, *self.tau_hat_frd), (tx, ty, tz),
                None if plane is None else _floats(plane.normal_ned),
                free=sp.contact is None and not self._in_contact, dt=dt,
            )
            self._f_est_filt += alpha * (f_est - self._f_est_filt)
        target_frd = None
        v_target_frd = _ZERO3
        self.ee_ref_ned = None
        task = sp.task
        if task is None:
            if self.guard.step is not None:
                self.guard.disarm()
                self._normal = None
        else:
            if task.step != self.guard.step:  # a new contact step: the tuned gains again
                self.chatter.reset()
            self.guard.arm(task.step, task.force_n)
        self._pressing = sp.ee is not None and sp.contact is not None
        force_bad = self._wrist and self._force_bad
        if sp.ee is not None:
            p_ee = _floats(sp.ee.p_ned)
            self.ee_ref_ned = np.array(p_ee)
            if sp.contact is not None:
                n = self._normal = _floats(sp.contact.normal_ned)
                self.contact_force_meas_n = _dot3(_mv(R, *ff), n) if self._wrist else self._f_est_filt
                self._in_contact = self.contact_force_meas_n > pc.contact_threshold
                f_cmd = float(sp.contact.force_n)
                if self.guard.armed:
                    self._watch(t_s, p, q, p_ee, n, f_cmd, force_bad)
                    f_cmd = self.guard.force_cap(t_s, f_cmd)
                # Admittance: push further into the surface until the normal force matches
                # (held still while the force reading is bad), its gains scaled down while
                # the force chatters (a surface stiffer than the gains were tuned for,
                # uam_fc.control.chatter).
                err = 0.0 if force_bad else f_cmd - self.contact_force_meas_n
                g = self.chatter.update(self.contact_force_meas_n, not force_bad, dt, pc.chatter_force,
                                        pc.gain_scale_min)
                depth = min(max(self.contact_depth + g * pc.force_ki * err * dt, 0.0), pc.max_depth)
                self.contact_depth = self.guard.depth_cap(t_s, depth)
                if self.guard.tripped:  # let go: the push ramps out and the tool backs off
                    k = self.contact_depth - self.guard.back_off(t_s)
                else:
                    k = self.contact_depth + g * pc.force_kp * err
                p_ee = [p_ee[0] - n[0] * k, p_ee[1] - n[1] * k, p_ee[2] - n[2] * k]
            else:
                # No plane commanded (e.g. approaching one): contact is any wrist force.
                self.contact_depth = 0.0
                self.chatter.pause()
                self.contact_force_meas_n = _norm3(ff) if self._wrist else self._f_est_filt
                self._in_contact = self.contact_force_meas_n > pc.contact_threshold
                if self.guard.armed:
                    self._watch(t_s, p, q, None, None, 0.0, force_bad)
                    if self.guard.tripped and self._normal is not None:
                        # the mission retracts from the contact point: keep the tool backed off
                        n, b = self._normal, self.guard.back_off(t_s)
                        p_ee = [p_ee[0] + n[0] * b, p_ee[1] + n[1] * b, p_ee[2] + n[2] * b]
            target_frd = _mtv(R, p_ee[0] - p[0], p_ee[1] - p[1], p_ee[2] - p[2])
            ve = _floats(sp.ee.v_ned)
            v_target_frd = _mtv(R, ve[0] - v[0], ve[1] - v[1], ve[2] - v[2])
        elif sp.arm_frd is not None:
            target_frd = _floats(sp.arm_frd)
            if sp.arm_v_frd is not None:
                v_target_frd = _floats(sp.arm_v_frd)
            self.contact_depth = 0.0
        seed = self.q_sp if self.q_sp is not None else _floats(a.q)
        vmax = pa.max_joint_speed
        if target_frd is None:
            q_goal = seed
            qdot_ff = _ZERO3
        else:
            q_goal, self.ik_limited = self._solve_ik(target_frd, seed)
            qdot_ff = _solve3(arm_model.jacobian_tuple(q_goal), v_target_frd)
            if qdot_ff is None or not (abs(qdot_ff[0]) <= vmax and abs(qdot_ff[1]) <= vmax and abs(qdot_ff[2]) <= vmax):
                qdot_ff = _ZERO3
        # Rate limit towards the goal.
        lim = vmax * dt
        d0, d1, d2 = q_goal[0] - seed[0], q_goal[1] - seed[1], q_goal[2] - seed[2]
        st0, st1, st2 = min(max(d0, -lim), lim), min(max(d1, -lim), lim), min(max(d2, -lim), lim)
        q_new = [seed[0] + st0, seed[1] + st1, seed[2] + st2]
        qdot_new = [st0 / dt, st1 / dt, st2 / dt] if dt > 0 else [0.0, 0.0, 0.0]
        if target_frd is not None and abs(d0) <= lim and abs(d1) <= lim and abs(d2) <= lim:
            qdot_new = list(qdot_ff)
        if dt > 0:
            amax = pa.max_joint_accel
            qs = self.qdot_sp
            self.qddot_ref = [min(max((qdot_new[i] - qs[i]) / dt, -amax), amax) for i in range(3)]
        else:
            self.qddot_ref = [0.0, 0.0, 0.0]
        trim = self.joint_trim
        if trim.rate > 0.0 and self.q_sp is not None and a.t_s != self._trim_t_s:
            # once per new arm state: a stale one (the arm link lost) says nothing new
            trim.update(self._servo_miss(a.q, R, sp), dt)
            self._trim_t_s = a.t_s
        self.q_sp = q_new
        self.qdot_sp = qdot_new
        q_cmd = trim.apply(q_new) if trim.rate > 0.0 else q_new
        return ArmCommand(t_s, np.array(q_cmd), np.array(qdot_new))

    def _wrist_force(self, t_s: float, a: ArmState, fm: list, est, R, sp: Setpoints, dt: float) -> tuple:
        """The contact force from the raw wrist reading ``fm`` (FRD): less the tool load and the
        sensor bias (:mod:`uam_fc.control.wrist_ft`), tared on the ground before take-off (the
        start-up zero: without it a flight with no contact step fed the whole bias forward) and
        in free air while a contact step is armed, the bias tracked along the normal from the
        I&I estimate while pressing."""
        pressing = sp.ee is not None and sp.contact is not None
        step = sp.task.step if sp.task is not None else (None if self.airborne else GROUND_TARE)
        # d_hat is a force estimate with I&I on, or the PID baseline's integrator force
        estimate = self.airborne and (self.params.features.force_estimator or self._use_pid)
        return self.wrist_ft.update(
            t_s, fm, a.q, a.qdot, self.qddot_ref, est[3], self.specific_force_frd,
            force_ok=not self._force_bad, step=step, pressing=pressing,
            in_contact=self._in_contact, d_hat_ned=self.d_hat_ned.tolist() if estimate else None, R_ned_frd=R,
            normal_ned=_floats(sp.contact.normal_ned) if pressing else None,
            f_ff_frd=self._f_tip_filt if (self._ff and self._contact_ff) else None,
            tau_s=self.params.contact.force_filter_tau, dt=dt,
        )

    def _update_path_rate(self, headroom: float, dt: float) -> None:
        """The mixer's yaw headroom of this tick, low-passed (50 ms), and the rate at which the
        sequencer may trace a pressed path: ``headroom / contact.yaw_slow_headroom`` in 0..1."""
        self.yaw_headroom = headroom
        self._yaw_headroom_filt += min(1.0, dt / 0.05) * (headroom - self._yaw_headroom_filt)
        slow = self.params.contact.yaw_slow_headroom
        self.path_rate = min(1.0, max(0.0, self._yaw_headroom_filt / slow)) if slow > 0.0 else 1.0

    def _watch(self, t_s: float, p, q, p_ee, n, f_cmd: float, force_bad: bool) -> None:
        """One guard check (:mod:`uam_fc.control.contact_guard`). ``p_ee``/``n``: the tool
        reference and plane normal while pressing (None before)."""
        e_in = 0.0
        if p_ee is not None:
            e = self.ee_est_ned
            dx, dy, dz = e[0] - p_ee[0], e[1] - p_ee[1], e[2] - p_ee[2]
            k = dx * n[0] + dy * n[1] + dz * n[2]
            e_in = _norm3((dx - k * n[0], dy - k * n[1], dz - k * n[2]))
        w, x, y, z = q
        cos_tilt = 1.0 - 2.0 * (x * x + y * y)
        tilt = math.acos(min(1.0, max(-1.0, cos_tilt)))
        self.guard.update(GuardInput(t_s, self.contact_force_meas_n, not force_bad, p_ee is not None, f_cmd,
                                     self._in_contact, e_in, self.yaw_limited, self.rp_limited, tilt),
                          self.contact_depth)

    def _servo_miss(self, q_meas, R, sp: Setpoints) -> list:
        """What the servos missed of the last setpoint, ``q_sp - q_meas`` (rad); while pressing,
        without its part along the plane normal, which the force loop owns."""
        qm = _floats(q_meas)
        qs = self.q_sp
        miss = [qs[0] - qm[0], qs[1] - qm[1], qs[2] - qm[2]]
        if sp.contact is None:
            return miss
        J = self.arm_model.jacobian_tuple(qm)
        dx, dy, dz = _mv(J, *miss)  # the tool's miss, FRD
        nx, ny, nz = _mtv(R, *_floats(sp.contact.normal_ned))
        k = dx * nx + dy * ny + dz * nz
        inplane = _solve3(J, (dx - k * nx, dy - k * ny, dz - k * nz))
        return [0.0, 0.0, 0.0] if inplane is None else list(inplane)

    def _solve_ik(self, target_frd, seed) -> tuple[tuple, bool]:
        """IK with graceful workspace edges: pull an unreachable target towards the shoulder.

        The IK is a pure function of (target, seed): a repeat of the last call's inputs (a
        held arm target with the setpoint settled, most arm ticks of a hover) reuses its
        result."""
        target, seed = tuple(target_frd), tuple(seed)
        memo = self._ik_memo
        if memo is not None and _same_floats(target, memo[0]) and _same_floats(seed, memo[1]):
            return memo[2]
        result = self._solve_ik_uncached(target, seed)
        self._ik_memo = (target, seed, result)
        return result

    def _solve_ik_uncached(self, target_frd: tuple, seed: tuple) -> tuple[tuple, bool]:
        arm = self.arm_model
        try:
            return arm.inverse_kinematics_tuple(target_frd, seed), False
        except Unreachable:
            pass
        sx, sy, sz = self._shoulder
        dx, dy, dz = target_frd[0] - sx, target_frd[1] - sy, target_frd[2] - sz
        r = _norm3((dx, dy, dz))
        reach = self.reach * (1.0 - self.params.arm.workspace_margin)
        if r > 1e-9:
            for scale in (reach / r, 0.9 * reach / r, 0.75 * reach / r):
                k = min(1.0, scale)
                try:
                    return arm.inverse_kinematics_tuple((sx + dx * k, sy + dy * k, sz + dz * k), seed), True
                except Unreachable:
                    continue
        return seed, True

    # ------------------------------------------------------------------------------
    def _output(self, t_s: float, arm_cmd: ArmCommand | None, sp: Setpoints) -> ControlOutput:
        armed = bool(sp.armed) and self.nav.initialized
        motors = np.array(self.motors) if armed else np.zeros(self.mixer.n)
        return ControlOutput(ActuatorCommand(t_s, motors, armed), arm_cmd)

    def status(self) -> FlightStatus:
        """Internals for logs and telemetry, built on demand (not on the control path)."""
        nav = self.nav
        return FlightStatus(
            t_s=float(self.t_last or 0.0),
            airborne=self.airborne,
            thrust_n=self.thrust_n,
            q_d_wxyz=np.array(self.q_d_wxyz, dtype=float),
            torque_cmd_frd=np.array(self.torque_cmd_frd, dtype=float),
            tau_hat_frd=np.array(self.tau_hat_frd, dtype=float),
            tau_ff_frd=np.array(self.tau_ff_frd, dtype=float),
            d_hat_ned=np.array(self.d_hat_ned, dtype=float),
            f_ff_ned=np.array(self.f_ff_ned, dtype=float),
            p_ref_ned=np.array(self.p_ref_ned, dtype=float),
            ee_ref_ned=None if self.ee_ref_ned is None else np.array(self.ee_ref_ned, dtype=float),
            ee_est_ned=np.array(self.ee_est_ned, dtype=float),
            contact_force_meas_n=self.contact_force_meas_n,
            in_contact=self._in_contact,
            q_sp=np.zeros(3) if self.q_sp is None else np.array(self.q_sp, dtype=float),
            mixer_saturated=self.mixer_saturated,
            tilt_limited=self.tilt_limited,
            thrust_limited=self.thrust_limited,
            ik_limited=self.ik_limited,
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


# ----------------------------------------------------------------------------------
# Plain-float helpers of the tick (3-vectors as 3 floats, matrices as row-major 9-tuples)
# ----------------------------------------------------------------------------------
def _finite(*vectors) -> bool:
    """All entries of the given short vectors are finite numbers."""
    try:
        for v in vectors:
            if type(v) is np.ndarray and v.ndim == 1:
                v = v.tolist()
            for x in v:
                if not math.isfinite(x):
                    return False
    except TypeError:
        return False
    return True


def _vec(x, n: int) -> list | None:
    """A float numpy vector of ``n`` entries as a list of Python floats, else None."""
    if type(x) is np.ndarray and x.shape == (n,) and x.dtype.kind == "f":
        return x.tolist()
    return None


def _all_finite(values: list) -> bool:
    """All the floats are finite (one sum catches any inf/NaN; an overflowing sum of finite
    values falls back to a per-entry check)."""
    if math.isfinite(sum(values)):
        return True
    return all(math.isfinite(x) for x in values)


def _same_floats(a: tuple, b: tuple) -> bool:
    """The same floats, bit for bit as far as the arithmetic can tell (a zero's sign too)."""
    for x, y in zip(a, b):
        if x != y or (x == 0.0 and math.copysign(1.0, x) != math.copysign(1.0, y)):
            return False
    return True


def _floats(x) -> list:
    """A short vector as a list of Python floats (numpy's ``tolist`` is the cheap path)."""
    return x.tolist() if type(x) is np.ndarray else [float(v) for v in x]


def _rotate(q, vx: float, vy: float, vz: float) -> tuple:
    """``v`` rotated by the unit quaternion ``q`` (the arithmetic of ``quat_rotate``)."""
    w, x, y, z = q
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz), vz + w * tz + (x * ty - y * tx))


def _mv(R, x: float, y: float, z: float) -> tuple:
    """``R @ v``."""
    return (R[0] * x + R[1] * y + R[2] * z, R[3] * x + R[4] * y + R[5] * z, R[6] * x + R[7] * y + R[8] * z)


def _mtv(R, x: float, y: float, z: float) -> tuple:
    """``R.T @ v``."""
    return (R[0] * x + R[3] * y + R[6] * z, R[1] * x + R[4] * y + R[7] * z, R[2] * x + R[5] * y + R[8] * z)


def _dot3(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _norm3(a) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def _solve3(A, b):
    """``x`` with ``A x = b`` for a 3x3 ``A`` (row-major 9-tuple): Gaussian elimination with
    partial pivoting, as LAPACK's ``gesv``. ``None`` if ``A`` is exactly singular."""
    r0 = [A[0], A[1], A[2], b[0]]
    r1 = [A[3], A[4], A[5], b[1]]
    r2 = [A[6], A[7], A[8], b[2]]
    # pivot for column 0
    a0, a1, a2 = abs(r0[0]), abs(r1[0]), abs(r2[0])
    if a1 > a0 and a1 >= a2:
        r0, r1 = r1, r0
    elif a2 > a0 and a2 > a1:
        r0, r2 = r2, r0
    p = r0[0]
    if p == 0.0:
        return None
    m1, m2 = r1[0] / p, r2[0] / p
    r1 = [0.0, r1[1] - m1 * r0[1], r1[2] - m1 * r0[2], r1[3] - m1 * r0[3]]
    r2 = [0.0, r2[1] - m2 * r0[1], r2[2] - m2 * r0[2], r2[3] - m2 * r0[3]]
    if abs(r2[1]) > abs(r1[1]):
        r1, r2 = r2, r1
    p1 = r1[1]
    if p1 == 0.0:
        return None
    m = r2[1] / p1
    p2 = r2[2] - m * r1[2]
    if p2 == 0.0:
        return None
    x2 = (r2[3] - m * r1[3]) / p2
    x1 = (r1[3] - r1[2] * x2) / p1
    x0 = (r0[3] - r0[1] * x1 - r0[2] * x2) / p
    return (x0, x1, x2)
