"""The simulated aerial manipulator (SITL plant): composes actuators, environment, engine, sensors.

:class:`Plant` advances the truth at a fixed step (1 ms by default) on simulated time; it
does no I/O and reads no clock. Per step (:meth:`Plant.step`):

1. **Commands** are zero-order held (:mod:`uam_sitl.actuators`): a ``None`` command keeps
   the last one. Invalid commands are dropped and counted (:meth:`Plant.status`).
2. **Motors** and **servos** (:class:`~uam_sitl.actuators.Motors`,
   :class:`~uam_sitl.actuators.Servos`) give the rotor thrusts and joint torques; thrust
   acts along -z FRD at each rotor, drag torque ``spin k_m thrust`` about +z FRD.
3. **Environment** (:class:`~uam_sitl.environment.Environment`): contact planes,
   disturbances, ground, wind and an external body wrench, computed from the state at the
   start of the step and held over it.
4. **Integration** by the engine (:mod:`uam_sitl.engines`): ``engine="mujoco"`` (default)
   or ``engine="rk4"``. Both hold all inputs over the step.
5. **Sensors** (:mod:`uam_sitl.sensors`) sample the new state at their rates; on the steps the
   wrist F/T sensor samples, the plant gives it the true reading (:meth:`Plant._wrist_truth`:
   the tool's weight and inertia from its own ``arm.wrist``) when the world asks for more than
   the environment's force.

What the world is - initial state, planes, schedule, sensors - is a
:class:`~uam_sitl.world.World` (:mod:`uam_sitl.world`).

**Belief and truth.** ``vp`` is the controller's vehicle (the mission's). The plant flies
:attr:`Plant.true_vp`, :func:`uam_sitl.vehicle_truth.plant_vehicle` of ``vp`` and the world
(``world.vehicle``, ``world.vehicle_errors``), with the per-rotor ``thrust_scale`` in its
motors and ``world.payloads`` attached to link 3 while held (``t_grasp <= t < t_release``,
decided at the start of each step). With a nominal world ``true_vp`` is ``vp`` itself.
Every model below - motors, servos, engine, ground feet, the read-outs - is built from
``true_vp``, so both engines and both transports honour it.

Frames and units: NED world, FRD body at the vehicle CoM (the quadrotor without the arm;
the plant's true CoM when ``vehicle_errors.com_offset_frd`` moves it), quaternions
``[w, x, y, z]`` body -> NED, SI units. Time ``t_s`` starts at 0.
"""

from __future__ import annotations

import math

import numpy as np

from uam_fc.config import VehicleParams
from uam_fc.geometry import quat_from_euler, rotmat9
from uam_fc.messages import ActuatorCommand, ArmCommand
from uam_fc.model.coupled import STATE_SIZE, CoupledModel
from uam_fc.model.mixer import Mixer

from .actuators import Motors, Servos
from .engines import ENGINES, make_engine
from .environment import NO_WRENCH, ZERO3, Environment
from .extremes import StepExtremes
from .plant_readouts import NonRotorWrench, PlantStatus, TrueDisturbance
from .sensors import Measurements, SensorSuite
from .vehicle_truth import plant_vehicle
from .world import World
from .wrist_truth import wrist_model as _wrist_model
from .wrist_truth import wrist_truth

__all__ = ["PlantError", "TrueDisturbance", "NonRotorWrench", "PlantStatus", "Plant"]


class PlantError(ValueError):
    """Invalid plant configuration (engine, step, vehicle) or an invalid state."""


_IDENTITY9 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
_NAN3 = (math.nan, math.nan, math.nan)


# ----------------------------------------------------------------------------------
# The plant
# ----------------------------------------------------------------------------------
class Plant:
    """The simulated vehicle, arm and world, advanced by :meth:`step` in fixed steps.

    ``vp``: the mission's vehicle (the controller's belief; the plant flies
    :attr:`true_vp`, which the world may make differ from it); ``world``:
    :class:`~uam_sitl.world.World` (default: ground at z = 0, nothing else); ``engine``: one
    of :data:`~uam_sitl.engines.ENGINES` (``"mujoco"`` or ``"rk4"``); ``seed``: sensor noise
    seed; ``dt`` (s): step, 1 ms by default; ``mujoco_integrator``: MuJoCo's integrator
    (``"RK4"``, or ``"implicitfast"`` / ``"Euler"`` for speed at some accuracy cost);
    ``extremes``: track the per-step extremes (:mod:`uam_sitl.extremes`; off only to time
    their cost).

    Use: ``meas = plant.step(actuator_cmd_or_None, arm_cmd_or_None)`` once per ``dt``;
    ``meas`` (also ``plant.sensors_due()``) is a :class:`~uam_sitl.sensors.Measurements`
    with ``odometry`` / ``imu`` / ``arm`` set when due at the new ``plant.t_s``.
    ``plant.state`` is the 19-value truth, ``plant.true_disturbance()`` what the world
    applied over the last step, ``plant.true_nonrotor_wrench()`` everything but the rotors
    that acted on the body over it, ``plant.payload_held`` whether a payload was attached,
    ``plant.status()`` counters and actuator internals, ``plant.reset(x0=None)`` restarts at
    t = 0.
    """

    def __init__(
        self,
        vp: VehicleParams,
        world: World | None = None,
        engine: str = "mujoco",
        seed: int = 0,
        *,
        dt: float = 1e-3,
        mujoco_integrator: str = "RK4",
        extremes: bool = True,
    ):
        if engine not in ENGINES:
            raise PlantError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise PlantError(f"dt must be > 0 s, got {dt!r}")
        self.vp = vp
        self.world = world = World() if world is None else world
        if not isinstance(world, World):
            raise PlantError(f"world must be a World, got {type(world).__name__}")
        # The vehicle the plant flies (WorldError if the world's errors make it impossible).
        self.true_vp = tvp = plant_vehicle(vp, world)
        if len(tvp.rotors) != 4:
            raise PlantError(f"the plant models 4 rotors, the vehicle has {len(tvp.rotors)}")
        self.engine = engine
        self.dt = float(dt)
        self.seed = seed
        self.model = CoupledModel(tvp)
        self.mixer = Mixer(tvp)
        self._g = float(tvp.gravity)
        self._motors = Motors(tvp, self.dt, world.vehicle_errors.thrust_scale)
        self._servos = Servos(tvp, self.dt)
        self._sensors = SensorSuite(world.sensors, seed, self.dt)
        tool_load = world.sensors.force_tool_load and tvp.arm.wrist is not None
        self._tool_arm, self._sensor_position_3 = (
            _wrist_model(tvp, world.sensors) if self._sensors.full_wrist_model or tool_load else (None, None)
        )
        self._engine = make_engine(engine, tvp, self.model, self.dt, mujoco_integrator, world.payloads)
        # The tool's largest distance from the vehicle CoM bounds where it can touch a plane.
        self._environment = Environment(tvp, world, self.model.arm.reach_bound, self._engine.tool_kinematics)
        self._extremes = (
            StepExtremes(tvp, world, self.model.arm.reach_bound, self._engine.arm_points, self.dt) if extremes else None
        )
        # Payload schedule as floats: (t_grasp, t_release or inf) per payload.
        self._payload_times = tuple(
            (p.t_grasp, math.inf if p.t_release is None else p.t_release) for p in world.payloads
        )
        # What the non-rotor wrench read-out needs, unpacked once: the true body's mass,
        # inertia (row-major) and rotor wrench per unit thrust (torque rows of Mixer.W).
        self._m_body = float(tvp.mass)
        self._J9 = tuple(float(v) for v in np.asarray(tvp.inertia, dtype=float).reshape(9))
        self._rotor_torque = tuple(tuple(float(v) for v in col[3:6]) for col in self.mixer.W.T)
        # The airframe point the controller believes is the CoM (where odometry and the position
        # truth refer), FRD from the true CoM: -com_offset_frd; None when they coincide.
        c = world.vehicle_errors.com_offset_frd
        self._airframe_frd = None if not np.any(c) else tuple(-float(v) for v in c)
        self.reset()

    def reset(self, x0=None) -> None:
        """Back to time 0 with state ``x0`` (19,) or the world's initial state; disarmed,
        motors stopped, servos holding the initial joint angles, sensor noise re-seeded."""
        if x0 is None:
            w = self.world
            x0 = np.zeros(STATE_SIZE)
            x0[0:3] = w.initial_p_ned
            x0[6:10] = quat_from_euler(0.0, 0.0, w.initial_yaw)
            x0[13:16] = w.initial_q_arm
        x0 = np.array(x0, dtype=float).reshape(-1)
        if x0.shape != (STATE_SIZE,) or not np.all(np.isfinite(x0)):
            raise PlantError(f"state must be {STATE_SIZE} finite numbers")
        n = float(np.linalg.norm(x0[6:10]))
        if not n > 0.0:
            raise PlantError("state quaternion must be non-zero")
        x0[6:10] /= n
        self._t = 0.0
        self._k = 0
        self._motors.reset()
        self._servos.reset(x0[13:16])
        self._environment.reset()
        self._sensors = SensorSuite(self.world.sensors, self.seed, self.dt)
        self._last = Measurements()
        self._held = ()
        if self._payload_times:
            self._held = self._held_at(0.0)
            self._engine.set_payloads(self._held)
        self._engine.reset(x0)
        # The state as floats and its R_ned_frd, kept from the end of the last step (the
        # state changes only in step() and here): the next step and the read-outs reuse them.
        self._xl = self._engine.state_list()
        self._Rl = rotmat9(*self._xl[6:10])
        # Environment of the last step, for true_disturbance(): its wrench, start time and
        # R_ned_frd at its start.
        self._wrench, self._wrench_t, self._wrench_R = NO_WRENCH, 0.0, _IDENTITY9
        # State and rotor thrusts at the start of the last step (None: no step yet), for
        # true_nonrotor_wrench(): kept as references, the read-out does the arithmetic.
        self._x_prev, self._thrust_prev = None, None
        self._ft_prev = None  # (step, state) of the last wrist sample
        if self._extremes is not None:
            self._extremes.reset()

    def _held_at(self, t: float) -> tuple:
        """Indices of the payloads held at time ``t`` (s)."""
        return tuple(k for k, (t0, t1) in enumerate(self._payload_times) if t0 <= t < t1)

    @property
    def t_s(self) -> float:
        """Simulated time (s) of the current state."""
        return self._t

    @property
    def state(self) -> np.ndarray:
        """Truth (19,): ``[p_ned, v_ned, q_wxyz, omega_frd, q_arm, qdot_arm]`` (a copy)."""
        return np.array(self._xl)

    def state_tuple(self) -> tuple:
        """:attr:`state` as a tuple of 19 Python floats (the logger's form, no array)."""
        return tuple(self._xl)

    def airframe_state_tuple(self) -> tuple:
        """:meth:`state_tuple` with position and velocity of the airframe point the controller
        believes is the CoM instead of the true CoM (they differ by
        ``vehicle_errors.com_offset_frd``): what a motion-capture marker or a VIO frame fixed
        to the airframe measures, and the point the controller's position reference refers to.
        ``p_a = p - R c``, ``v_a = v - R (omega x c)``. The same tuple as :meth:`state_tuple`
        when there is no offset."""
        return _airframe_state(self._xl, self._Rl, self._airframe_frd)

    def tool_position_ned(self) -> np.ndarray:
        """True tool point (m, NED) at the current state."""
        return np.array(self.tool_position_ned_tuple())

    def tool_position_ned_tuple(self) -> tuple:
        """:meth:`tool_position_ned` as three Python floats."""
        x = self._xl
        R = self._Rl
        p = self.model.arm.forward_kinematics_tuple(x[13:16])
        return (
            x[0] + R[0] * p[0] + R[1] * p[1] + R[2] * p[2],
            x[1] + R[3] * p[0] + R[4] * p[1] + R[5] * p[2],
            x[2] + R[6] * p[0] + R[7] * p[1] + R[8] * p[2],
        )

    @property
    def mujoco_model_data(self):
        """``(MjModel, MjData)`` of the MuJoCo engine (e.g. for a viewer), ``None`` for rk4.
        Read-only use: the plant owns the data."""
        return self._engine.model_data

    @property
    def environment(self) -> Environment:
        """The world outside the vehicle: ground, contact planes, disturbances (read-only use:
        the plant steps it)."""
        return self._environment

    def sensors_due(self) -> Measurements:
        """Measurements produced by the last :meth:`step` (``None`` for streams not due)."""
        return self._last

    def true_disturbance(self) -> TrueDisturbance:
        """What the environment applied during the last step (see :class:`TrueDisturbance`)."""
        (t_s, f_tip, torque_tip, t_frd, f_frd, contact, fn, in_contact, f_body, torque_body) = (
            self.true_disturbance_tuple()
        )
        return TrueDisturbance(
            t_s,
            np.array(f_tip),
            np.array(torque_tip),
            np.array(t_frd),
            np.array(f_frd),
            np.array(contact),
            float(fn),
            bool(in_contact),
            np.array(f_body),
            np.array(torque_body),
        )

    def true_disturbance_tuple(self) -> tuple:
        """:meth:`true_disturbance` as a tuple in :class:`TrueDisturbance`'s field order, the
        vectors as 3-tuples of floats (the logger's form: no arrays, no result object)."""
        w, R = self._wrench, self._wrench_R
        f_tip, torque_tip, r_ned = w.force_tip_ned_n, w.torque_tip_ned_nm, w.r_tool_ned_m
        fx, fy, fz = f_tip
        rx, ry, rz = r_ned
        # moment about the vehicle CoM (NED), then into FRD
        mx = torque_tip[0] + ry * fz - rz * fy
        my = torque_tip[1] + rz * fx - rx * fz
        mz = torque_tip[2] + rx * fy - ry * fx
        t_frd = (
            R[0] * mx + R[3] * my + R[6] * mz,
            R[1] * mx + R[4] * my + R[7] * mz,
            R[2] * mx + R[5] * my + R[8] * mz,
        )
        f_frd = (
            R[0] * fx + R[3] * fy + R[6] * fz,
            R[1] * fx + R[4] * fy + R[7] * fz,
            R[2] * fx + R[5] * fy + R[8] * fz,
        )
        return (
            self._wrench_t,
            f_tip,
            torque_tip,
            t_frd,
            f_frd,
            w.contact_force_ned_n,
            float(w.contact_normal_force_n),
            bool(w.in_contact),
            w.force_body_ned_n,
            w.torque_body_ned_nm,
        )

    @property
    def payload_held(self) -> bool:
        """A payload was attached to link 3 over the last step (at t = 0: is attached now)."""
        return bool(self._held)

    def true_nonrotor_wrench(self) -> NonRotorWrench:
        """What acted on the vehicle body over the last step besides its rotors (see
        :class:`NonRotorWrench` and :meth:`true_nonrotor_wrench_tuple`)."""
        torque, force = self.true_nonrotor_wrench_tuple()
        return NonRotorWrench(self._t, np.array(torque), np.array(force))

    def true_nonrotor_wrench_tuple(self) -> tuple:
        """``(torque_frd, force_ned)`` (two 3-tuples of floats, N m and N) of everything but the
        rotors that acted on the vehicle body over the last step, from the body's motion:

            torque_frd = J omega_dot + omega x J omega - tau_rotors
            force_ned  = m a - m g_ned - R f_rotors

        with the plant's true body mass ``m`` and inertia ``J`` (about its true CoM, FRD),
        ``omega_dot = (omega_k+1 - omega_k) / dt`` and ``a = (v_k+1 - v_k) / dt`` the step's
        finite differences, ``omega`` and ``R = R_ned_frd`` the means of the step's two ends
        (second order, like the differences), and the rotor wrench of the thrusts ``T_i`` held
        over the step at the true rotor positions ``r_i``:
        ``tau_rotors = sum r_i x (-T_i e_z) + spin_i k_m T_i e_z``, ``f_rotors = -sum T_i e_z``.

        Both engines integrate the body's Newton-Euler equations about its CoM in FRD
        (:class:`~uam_fc.model.coupled.CoupledModel`: rows 3-5 of ``M u + b`` are
        ``J omega_dot + omega x J omega`` plus the arm's reaction, about the vehicle CoM; MuJoCo:
        the free body's inertia at its frame origin), so this is the step mean of the non-rotor
        torque, exact up to the O(dt^2) of the midpoint terms. NaN before the first step.
        Computed only when asked (the plant keeps references to the step's ends).
        """
        x0 = self._x_prev
        if x0 is None:
            return _NAN3, _NAN3
        x1, inv_dt, T = self._xl, 1.0 / self.dt, self._thrust_prev
        J0, J1, J2, J3, J4, J5, J6, J7, J8 = self._J9
        ax, ay, az = ((x1[10] - x0[10]) * inv_dt, (x1[11] - x0[11]) * inv_dt, (x1[12] - x0[12]) * inv_dt)
        ox, oy, oz = 0.5 * (x0[10] + x1[10]), 0.5 * (x0[11] + x1[11]), 0.5 * (x0[12] + x1[12])
        h0, h1, h2 = J0 * ox + J1 * oy + J2 * oz, J3 * ox + J4 * oy + J5 * oz, J6 * ox + J7 * oy + J8 * oz
        tx = J0 * ax + J1 * ay + J2 * az + (oy * h2 - oz * h1)
        ty = J3 * ax + J4 * ay + J5 * az + (oz * h0 - ox * h2)
        tz = J6 * ax + J7 * ay + J8 * az + (ox * h1 - oy * h0)
        for (rx, ry, rz), f in zip(self._rotor_torque, T):
            tx, ty, tz = tx - rx * f, ty - ry * f, tz - rz * f
        m = self._m_body
        R0, R1 = self._wrench_R, self._Rl
        thrust = T[0] + T[1] + T[2] + T[3]
        # - R f_rotors = + thrust * (R e_z), R e_z the third column of R, mean of the ends
        ex, ey, ez = 0.5 * (R0[2] + R1[2]), 0.5 * (R0[5] + R1[5]), 0.5 * (R0[8] + R1[8])
        fx = m * (x1[3] - x0[3]) * inv_dt + thrust * ex
        fy = m * (x1[4] - x0[4]) * inv_dt + thrust * ey
        fz = m * ((x1[5] - x0[5]) * inv_dt - self._g) + thrust * ez
        return (tx, ty, tz), (fx, fy, fz)

    def take_extremes(self) -> dict:
        """The extremes of the physics steps since the last call (:mod:`uam_sitl.extremes`:
        force peak and its time, force sum and step count, ground and surface clearances,
        non-finite flag), then a new interval. Empty without ``extremes``."""
        return {} if self._extremes is None else self._extremes.take()

    def status(self) -> PlantStatus:
        return PlantStatus(
            self._t,
            self._k,
            self._motors.rejected,
            self._servos.rejected,
            self._motors.armed,
            np.array(self._motors.speed_rad_s),
            np.array(self._motors.thrust_n),
            np.array(self._servos.tau_nm),
        )

    # ------------------------------------------------------------------------------
    # Inputs
    # ------------------------------------------------------------------------------
    def set_external_body_wrench(self, force_ned=ZERO3, torque_ned=ZERO3) -> None:
        """Hold an extra wrench on the vehicle body (force N at the CoM and torque N m, NED)
        until changed - a tether, a test rig, a hand."""
        self._environment.set_external_body_wrench(force_ned, torque_ned)

    # ------------------------------------------------------------------------------
    # Step
    # ------------------------------------------------------------------------------
    def step(self, actuator: ActuatorCommand | None = None, arm_cmd: ArmCommand | None = None) -> Measurements:
        """Advance one step ``dt`` with the given commands (``None``: keep the last one).

        Returns the measurements due at the new time (also :meth:`sensors_due`).
        """
        if actuator is not None:
            self._motors.accept(actuator)
        if arm_cmd is not None:
            self._servos.accept(arm_cmd)
        x = self._xl
        t = self._t
        if self._payload_times:
            held = self._held_at(t)
            if held != self._held:
                self._engine.set_payloads(held)
                self._held = held
        f = self._motors.step()
        tau = self._servos.step(x)
        R = self._Rl
        self._wrench = wrench = self._environment.wrench(t, x, R)
        self._wrench_t, self._wrench_R = t, R
        ext = self._extremes
        if ext is not None:
            ext.observe(t, x, R, wrench.contact_normal_force_n)
        v0 = x[3], x[4], x[5]
        self._x_prev, self._thrust_prev = x, f
        self._engine.step(x, f, tau, wrench)
        self._k += 1
        self._t = self._k * self.dt
        # -- sensors ---------------------------------------------------------------------
        self._xl = xn = self._engine.state_list()
        self._Rl = Rn = rotmat9(xn[6], xn[7], xn[8], xn[9])
        if ext is not None:
            ext.check_finite(xn, wrench.contact_normal_force_n)
        k, sensors = self._k, self._sensors
        # The accelerometer's and the wrist sensor's inputs, only on steps they sample.
        sf = f_tip_frd = None
        if k % sensors.div_imu == 0:
            inv_dt = 1.0 / self.dt
            ax = (xn[3] - v0[0]) * inv_dt
            ay = (xn[4] - v0[1]) * inv_dt
            az = (xn[5] - v0[2]) * inv_dt - self._g
            sf = (
                Rn[0] * ax + Rn[3] * ay + Rn[6] * az,
                Rn[1] * ax + Rn[4] * ay + Rn[7] * az,
                Rn[2] * ax + Rn[5] * ay + Rn[8] * az,
            )
        tau_ft = R3 = None
        if sensors.wrist_due(k):
            if self._tool_arm is not None:
                # the sensor's reading is the mean over its sample period (the boxcar of its
                # decimation filter): the accelerations are the rates' differences since the
                # last sample. An instant sample aliased the servos' jerks at the 100 Hz arm
                # command rate into a steady 20-30 mN offset while the arm moved.
                k0, x0 = self._ft_prev if self._ft_prev is not None else (k - 1, x)
                self._ft_prev = (k, xn)
                f_tip_frd, tau_ft, R3 = self._wrist_truth(x0, xn, R, Rn, wrench, (k - k0) * self.dt)
            else:
                fx, fy, fz = wrench.force_tip_ned_n
                f_tip_frd = (
                    R[0] * fx + R[3] * fy + R[6] * fz,
                    R[1] * fx + R[4] * fy + R[7] * fz,
                    R[2] * fx + R[5] * fy + R[8] * fz,
                )
        xs = xn if self._airframe_frd is None else _airframe_state(xn, Rn, self._airframe_frd)
        self._last = sensors.update(k, self._t, xs, sf, f_tip_frd, tau_ft, R3)
        return self._last

    def _wrist_truth(self, x0, x1, R0, R1, wrench, h: float) -> tuple:
        """The true wrist F/T reading over the step from ``x0`` to ``x1`` (19 floats each, their
        R_ned_frd ``R0``, ``R1``) with the environment's ``wrench`` held over it, ``h`` s since
        the previous wrist sample: ``(f_frd, tau_frd or None, R_frd_3)``
        (:func:`~uam_sitl.wrist_truth.wrist_truth` of :attr:`_tool_arm`)."""
        return wrist_truth(
            self._tool_arm, self._sensor_position_3, self._sensors.force_torque, self._g, x0, x1, R0, R1, wrench, h
        )


def _airframe_state(x, R, a_frd) -> tuple:
    """The 19-value state ``x`` (floats, at the true CoM) with ``p``, ``v`` moved to the airframe
    point ``a_frd`` (FRD from the true CoM; ``None``: no offset), ``R`` = R_ned_frd (row-major)."""
    if a_frd is None:
        return tuple(x)
    ax, ay, az = a_frd
    wx, wy, wz = x[10], x[11], x[12]
    ux, uy, uz = wy * az - wz * ay, wz * ax - wx * az, wx * ay - wy * ax  # omega x a, FRD
    out = list(x)
    out[0] = x[0] + R[0] * ax + R[1] * ay + R[2] * az
    out[1] = x[1] + R[3] * ax + R[4] * ay + R[5] * az
    out[2] = x[2] + R[6] * ax + R[7] * ay + R[8] * az
    out[3] = x[3] + R[0] * ux + R[1] * uy + R[2] * uz
    out[4] = x[4] + R[3] * ux + R[4] * uy + R[5] * uz
    out[5] = x[5] + R[6] * ux + R[7] * uy + R[8] * uz
    return tuple(out)
