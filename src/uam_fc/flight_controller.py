"""The flight controller: estimators, the thesis' two loops, arm and contact control, mixer.

``FlightController.update`` is called once per base tick (the inner-loop rate). It is
pure: it sees only the samples and setpoints it is given and their timestamps, so the same
object runs in-process, in SITL over MAVLink/Zenoh and on a companion computer.

Per base tick (inner loop, default 500 Hz):
  navigation filter (IMU predict, odometry correct) -> torque Kalman filter (gyro) ->
  attitude law Eqs. 5-6 with the estimated (and, optionally, model-predicted) arm torque ->
  mixer -> motor commands.
Every ``inner/outer`` ticks (outer loop, default 100 Hz):
  RNEA arm-reaction feedforward -> position law Eq. 7 with the I&I force estimate ->
  thrust and desired quaternion.
Every ``inner/arm`` ticks (arm loop, default 100 Hz):
  end-effector target (NED) -> contact admittance along the plane normal -> IK through
  the filtered vehicle pose -> rate-limited joint setpoints.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from .config import VehicleParams
from .control.attitude import AttitudeController
from .control.params import ControllerParams
from .control.position import PositionController
from .control.torque_kf import TorqueKalmanFilter
from .geometry import quat_from_euler, quat_rotate, quat_rotate_inv, quat_to_rotmat
from .messages import (
    ActuatorCommand,
    ArmCommand,
    ArmState,
    ContactSetpoint,
    EndEffectorSetpoint,
    ImuSample,
    PositionSetpoint,
    VehicleState,
)
from .model.arm import Arm, Unreachable
from .model.mixer import Mixer
from .nav import NavFilter

__all__ = ["FlightController", "Setpoints", "ControlOutput", "FlightStatus"]


@dataclass(frozen=True, slots=True)
class Setpoints:
    """What the mission asks of the vehicle this tick.

    ``vehicle``: the CoM reference, or None to derive it from the end-effector target so the
    arm stays near its comfortable posture. ``ee``: tool target in NED, or ``arm_frd``: tool
    target relative to the vehicle (FRD); neither -> hold the arm. ``contact``: press on a
    plane. ``armed``: motors on.
    """

    vehicle: PositionSetpoint | None = None
    ee: EndEffectorSetpoint | None = None
    arm_frd: np.ndarray | None = None
    contact: ContactSetpoint | None = None
    armed: bool = True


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
    d_hat_ned: np.ndarray  # I&I disturbance force estimate
    f_ff_ned: np.ndarray  # RNEA-predicted arm force on the vehicle
    p_ref_ned: np.ndarray
    ee_ref_ned: np.ndarray | None
    ee_est_ned: np.ndarray
    contact_force_n: float  # measured normal force (filtered)
    in_contact: bool
    q_sp: np.ndarray
    mixer_saturated: bool
    tilt_limited: bool
    thrust_limited: bool
    ik_limited: bool
    nav_p_ned: np.ndarray
    nav_q_wxyz: np.ndarray
    rejected_samples: int  # non-finite odometry/IMU/arm samples dropped
    control_faults: int  # ticks whose command was non-finite (last good command kept)


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """Motor commands every tick; joint setpoints on ticks where the arm loop ran."""

    actuators: ActuatorCommand
    arm: ArmCommand | None


def _lpf(prev: float, x: float, alpha: float) -> float:
    return prev + alpha * (x - prev)


class FlightController:
    """See the module docstring. Construct once; call :meth:`update` every base tick."""

    def __init__(self, vehicle: VehicleParams, params: ControllerParams):
        self.vehicle = vehicle
        self.params = params
        self.arm_model = Arm(vehicle.arm)
        self.mixer = Mixer(vehicle)
        feats = params.features
        # With the arm feedforward on, the arm's weight and reaction come from the model,
        # so the position law's mass is the body's; off, it is the whole vehicle's.
        mass = vehicle.mass if feats.arm_feedforward else vehicle.total_mass
        self.position = PositionController(dataclasses.replace(params.position, mass=mass))
        self.attitude = AttitudeController(params.attitude)
        self.torque_kf = TorqueKalmanFilter(params.torque_kf, np.asarray(vehicle.inertia))
        self.nav = NavFilter(params.nav, vehicle.gravity)
        self.outer_div = max(1, round(params.rates.inner_hz / params.rates.outer_hz))
        self.arm_div = max(1, round(params.rates.inner_hz / params.rates.arm_hz))
        self.dt_nominal = 1.0 / params.rates.inner_hz
        # Shoulder (joint-2 axis point) and reach of the planar joints 2-3, for workspace edges.
        _, origins = self.arm_model.frames(np.zeros(3))
        self.shoulder_frd = origins[1]
        tool = vehicle.arm.tool
        self.reach = float(vehicle.arm.joints[2].a + math.hypot(tool[0], tool[1]))
        self.reset()

    # ------------------------------------------------------------------------------
    def reset(self) -> None:
        self.position.reset()
        self.attitude.reset()
        self.torque_kf.reset()
        self.nav.reset()
        self.tick = 0
        self.t_last = None
        self.t_outer = None
        self.thrust_n = 0.0
        self.q_d = np.array((1.0, 0.0, 0.0, 0.0))
        self.torque_cmd = [0.0, 0.0, 0.0]
        self.tau_hat = [0.0, 0.0, 0.0]
        self.tau_ff = [0.0, 0.0, 0.0]
        self.f_ff_ned = np.zeros(3)
        self.d_hat = np.zeros(3)
        self.arm_state: ArmState | None = None
        self.q_sp: np.ndarray | None = None
        self.qd_sp = np.zeros(3)
        self.q_sp_prev_vel = np.zeros(3)
        self.qdd_ref = np.zeros(3)
        self.f_tip_frd_f = np.zeros(3)
        self.f_normal_f = 0.0
        self._in_contact = False
        self.contact_depth = 0.0
        self.airborne = False
        self.omega_meas = None
        self.rejected_samples = 0
        self.control_faults = 0
        self.motors = [0.0] * self.mixer.n
        self.z_ground = None
        self.p_ref = np.zeros(3)
        self.ee_ref = None
        self.ee_est = np.zeros(3)
        self.mix_sat = False
        self.tilt_limited = False
        self.thrust_limited = False
        self.ik_limited = False
        self.specific_force_frd = [0.0, 0.0, -self.vehicle.gravity]
        self.thrusts = np.zeros(self.mixer.n)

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
        p = self.params
        dt = self.dt_nominal if self.t_last is None else t_s - self.t_last
        dt = min(max(dt, p.rates.dt_min), p.rates.dt_max)
        self.t_last = t_s
        if imu is not None and _finite(imu.omega_frd, imu.specific_force_frd):
            self.nav.predict(imu)
            sf = self.specific_force_frd
            f = imu.specific_force_frd
            self.specific_force_frd = [sf[i] + 0.2 * (float(f[i]) - sf[i]) for i in range(3)]
            self.omega_meas = [float(v) for v in imu.omega_frd]
        elif imu is not None:
            self.rejected_samples += 1
        if odometry is not None:
            if _finite(odometry.p_ned, odometry.v_ned, odometry.q_wxyz, odometry.omega_frd):
                self.nav.correct(odometry)
            else:
                self.rejected_samples += 1
        if arm is not None:
            if _finite(arm.q, arm.qd, arm.f_tip_frd):
                self.arm_state = arm
            else:
                self.rejected_samples += 1
        if not self.nav.initialized:
            return self._output(t_s, None, setpoints)
        est = self.nav.state()
        if self.z_ground is None:
            self.z_ground = float(est.p_ned[2])
        if not self.airborne and self.z_ground - float(est.p_ned[2]) > p.features.airborne_height:
            # Take-off: estimators start from scratch (no ground reaction in their memory).
            self.airborne = True
            self.torque_kf.reset()
        if self.omega_meas is None:
            self.omega_meas = [float(v) for v in est.omega_frd]
        arm_cmd = None
        try:
            if self.tick % self.outer_div == 0:
                dt_outer = self.outer_div * self.dt_nominal
                if self.t_outer is not None:
                    dt_outer = min(max(t_s - self.t_outer, p.rates.dt_min), 10 * dt_outer)
                self.t_outer = t_s
                self._outer(est, setpoints, dt_outer)
            if self.tick % self.arm_div == 0:
                arm_cmd = self._arm_loop(t_s, est, setpoints, self.arm_div * dt)
            self._inner(est, self.omega_meas, dt)
        except ValueError:
            # A non-finite intermediate (it should not happen): keep the last good command.
            self.control_faults += 1
        self.tick += 1
        return self._output(t_s, arm_cmd, setpoints)

    def setpoints_due(self) -> bool:
        """Whether the next :meth:`update` runs a loop that reads the setpoints (outer or
        arm); on other ticks the caller may pass the previous ``Setpoints`` unchanged."""
        return self.tick % self.outer_div == 0 or self.tick % self.arm_div == 0

    @property
    def in_contact(self) -> bool:
        """The wrist force says the tool touches something (as of the last arm-loop run)."""
        return self._in_contact

    # ------------------------------------------------------------------------------
    def _arm_feedforward(self, est: VehicleState) -> None:
        """RNEA-predicted wrench of the arm on the vehicle (Eqs. 3-4 with the vehicle's motion)."""
        feats = self.params.features
        if not feats.arm_feedforward or self.arm_state is None:
            self.tau_ff = [0.0, 0.0, 0.0]
            self.f_ff_ned = np.zeros(3)
            return
        a = self.arm_state
        f_tip = self.f_tip_frd_f if feats.contact_feedforward else None
        w = self.arm_model.inverse_dynamics(
            a.q, a.qd, self.qdd_ref, est.omega_frd, (0.0, 0.0, 0.0), self.specific_force_frd, f_tip, None
        )
        self.tau_ff = w.torque_frd.tolist()
        self.f_ff_ned = quat_rotate(est.q_wxyz, w.force_frd)

    def _vehicle_reference(self, est: VehicleState, sp: Setpoints) -> PositionSetpoint:
        if sp.vehicle is not None:
            return sp.vehicle
        if sp.ee is not None:
            # Put the vehicle where the arm reaches the target in its comfortable posture.
            yaw = self.params.arm.yaw
            comfort_ned = quat_rotate(quat_from_euler(0.0, 0.0, yaw), self.params.arm.comfort_frd)
            return PositionSetpoint(np.asarray(sp.ee.p_ned) - comfort_ned, np.asarray(sp.ee.v_ned), np.zeros(3), yaw)
        return PositionSetpoint(est.p_ned.copy(), np.zeros(3), np.zeros(3), 0.0)

    def _outer(self, est: VehicleState, sp: Setpoints, dt: float) -> None:
        feats = self.params.features
        self._arm_feedforward(est)
        ref = self._vehicle_reference(est, sp)
        self.p_ref = np.asarray(ref.p_ned, dtype=float)
        estimate = feats.force_estimator and self.airborne and sp.armed
        res = self.position.update(
            est.p_ned, est.v_ned, ref.p_ned, ref.v_ned, ref.a_ned, ref.yaw, dt,
            f_ff_ned=self.f_ff_ned if feats.arm_feedforward else None,
            estimate=estimate,
        )
        self.thrust_n = float(res.thrust_n)
        self.q_d = np.asarray(res.q_d_wxyz, dtype=float)
        self.d_hat = np.asarray(res.d_hat_ned, dtype=float)
        self.tilt_limited = bool(res.tilt_limited)
        self.thrust_limited = bool(res.thrust_limited)

    def _inner(self, est: VehicleState, omega_meas, dt: float) -> None:
        feats = self.params.features
        ff = feats.arm_feedforward
        if feats.torque_estimator and self.airborne:
            kf = self.torque_kf.update(omega_meas, self.torque_cmd, dt, tau_known_frd=self.tau_ff if ff else None)
            th = kf.tau_hat_frd
            self.tau_hat = [float(th[0]), float(th[1]), float(th[2])]
        else:
            self.tau_hat = [0.0, 0.0, 0.0]
        tau_total = self.tau_hat
        if ff:
            t = self.tau_ff
            tau_total = [tau_total[0] + t[0], tau_total[1] + t[1], tau_total[2] + t[2]]
        res = self.attitude.update(est.q_wxyz, omega_meas, self.q_d, tau_total)
        mix = self.mixer.mix(self.thrust_n, res.torque_frd)
        self.mix_sat = bool(mix.saturated)
        self.thrusts = mix.thrusts
        self.motors = self.mixer.thrusts_to_commands(mix.thrusts.tolist())
        # The KF's input is the torque the rotors will actually produce.
        a = mix.achieved
        self.torque_cmd = [float(a[1]), float(a[2]), float(a[3])]

    def _arm_loop(self, t_s: float, est: VehicleState, sp: Setpoints, dt: float) -> ArmCommand | None:
        a = self.arm_state
        if a is None:
            return None
        pa = self.params.arm
        pc = self.params.contact
        # Wrist force: low-pass, and its normal component when pressing on a plane.
        alpha = min(1.0, dt / max(pc.force_filter_tau, 1e-6))
        self.f_tip_frd_f = self.f_tip_frd_f + alpha * (np.asarray(a.f_tip_frd, dtype=float) - self.f_tip_frd_f)
        R = quat_to_rotmat(est.q_wxyz)
        p_tool_frd = self.arm_model.forward_kinematics(a.q)
        self.ee_est = np.asarray(est.p_ned) + R @ p_tool_frd
        target_frd = None
        v_target_frd = np.zeros(3)
        self.ee_ref = None
        if sp.ee is not None:
            p_ee = np.asarray(sp.ee.p_ned, dtype=float)
            self.ee_ref = p_ee.copy()
            if sp.contact is not None:
                n = np.asarray(sp.contact.normal_ned, dtype=float)
                f_ned = R @ self.f_tip_frd_f
                self.f_normal_f = float(f_ned @ n)
                self._in_contact = self.f_normal_f > pc.contact_threshold
                # Admittance: push further into the surface until the normal force matches.
                err = float(sp.contact.force_n) - self.f_normal_f
                self.contact_depth = min(max(self.contact_depth + pc.force_ki * err * dt, 0.0), pc.max_depth)
                p_ee = p_ee - n * (self.contact_depth + pc.force_kp * err)
            else:
                # No plane commanded (e.g. approaching one): contact is any wrist force.
                self.contact_depth = 0.0
                self.f_normal_f = float(np.linalg.norm(self.f_tip_frd_f))
                self._in_contact = self.f_normal_f > pc.contact_threshold
            target_frd = R.T @ (p_ee - np.asarray(est.p_ned))
            v_rel_ned = np.asarray(sp.ee.v_ned, dtype=float) - np.asarray(est.v_ned)
            v_target_frd = R.T @ v_rel_ned
        elif sp.arm_frd is not None:
            target_frd = np.asarray(sp.arm_frd, dtype=float)
            self.contact_depth = 0.0
        q_meas = np.asarray(a.q, dtype=float)
        seed = self.q_sp if self.q_sp is not None else q_meas
        if target_frd is None:
            q_goal = seed
            qd_ff = np.zeros(3)
        else:
            q_goal, self.ik_limited = self._solve_ik(target_frd, seed)
            try:
                qd_ff = np.linalg.solve(self.arm_model.jacobian(q_goal), v_target_frd)
            except np.linalg.LinAlgError:
                qd_ff = np.zeros(3)
            if not np.all(np.isfinite(qd_ff)) or float(np.max(np.abs(qd_ff))) > pa.max_joint_speed:
                qd_ff = np.zeros(3)
        # Rate limit towards the goal.
        step = np.clip(q_goal - seed, -pa.max_joint_speed * dt, pa.max_joint_speed * dt)
        q_new = seed + step
        qd_new = step / dt if dt > 0 else np.zeros(3)
        if target_frd is not None and float(np.max(np.abs(q_goal - seed))) <= pa.max_joint_speed * dt:
            qd_new = qd_ff
        self.qdd_ref = np.clip((qd_new - self.qd_sp) / dt, -pa.max_joint_accel, pa.max_joint_accel) if dt > 0 else np.zeros(3)
        self.q_sp = q_new
        self.qd_sp = qd_new
        return ArmCommand(t_s, q_new.copy(), qd_new.copy())

    def _solve_ik(self, target_frd: np.ndarray, seed: np.ndarray) -> tuple[np.ndarray, bool]:
        """IK with graceful workspace edges: pull an unreachable target towards the shoulder."""
        arm = self.arm_model
        try:
            return arm.inverse_kinematics(target_frd, seed), False
        except Unreachable:
            pass
        shoulder = self.shoulder_frd
        d = target_frd - shoulder
        r = float(np.linalg.norm(d))
        reach = self.reach * (1.0 - self.params.arm.workspace_margin)
        if r > 1e-9:
            for scale in (reach / r, 0.9 * reach / r, 0.75 * reach / r):
                try:
                    return arm.inverse_kinematics(shoulder + d * min(1.0, scale), seed), True
                except Unreachable:
                    continue
        return seed.copy(), True

    # ------------------------------------------------------------------------------
    def _output(self, t_s: float, arm_cmd: ArmCommand | None, sp: Setpoints) -> ControlOutput:
        armed = bool(sp.armed) and self.nav.initialized
        motors = np.array(self.motors) if armed else np.zeros(self.mixer.n)
        return ControlOutput(ActuatorCommand(t_s, motors, armed), arm_cmd)

    def status(self) -> FlightStatus:
        """Internals for logs and telemetry, built on demand (not on the control path)."""
        nav_state = self.nav.state()
        return FlightStatus(
            t_s=float(self.t_last or 0.0),
            airborne=self.airborne,
            thrust_n=self.thrust_n,
            q_d_wxyz=np.array(self.q_d, dtype=float),
            torque_cmd_frd=np.array(self.torque_cmd, dtype=float),
            tau_hat_frd=np.array(self.tau_hat, dtype=float),
            tau_ff_frd=np.array(self.tau_ff, dtype=float),
            d_hat_ned=np.array(self.d_hat, dtype=float),
            f_ff_ned=np.array(self.f_ff_ned, dtype=float),
            p_ref_ned=np.array(self.p_ref, dtype=float),
            ee_ref_ned=None if self.ee_ref is None else np.array(self.ee_ref, dtype=float),
            ee_est_ned=np.array(self.ee_est, dtype=float),
            contact_force_n=self.f_normal_f,
            in_contact=self._in_contact,
            q_sp=np.zeros(3) if self.q_sp is None else np.array(self.q_sp, dtype=float),
            mixer_saturated=self.mix_sat,
            tilt_limited=self.tilt_limited,
            thrust_limited=self.thrust_limited,
            ik_limited=self.ik_limited,
            nav_p_ned=nav_state.p_ned,
            nav_q_wxyz=nav_state.q_wxyz,
            rejected_samples=self.rejected_samples,
            control_faults=self.control_faults,
        )


def _finite(*vectors) -> bool:
    """All entries of the given short vectors are finite numbers."""
    try:
        for v in vectors:
            for x in v:
                if not math.isfinite(x):
                    return False
    except TypeError:
        return False
    return True
