"""Every controller parameter, declared once: default, bounds, unit, description, MAVLink name.

The one place a parameter of ``config/controller.yaml`` is declared (the model is PX4's
``*_params.yaml``). From :data:`PARAMS` and :data:`CROSS_RULES` come the defaults of the
section dataclasses (:func:`~uam_fc.control.param_schema.declared`), the YAML loader's
bounds (:func:`~uam_fc.control.param_schema.read_section`), the MAVLink parameter table
and its PARAM_SET checks (:mod:`uam_fc.gcs.params`) and ``docs/parameters.md``
(:mod:`uam_fc.params_doc`).

Order matters: sections in the order of ``ControllerParams``, fields in the order of their
dataclass, and that is also the MAVLink ``param_index`` order. Defaults are the dataclass
defaults; ``config/controller.yaml`` may set other values.
"""

from __future__ import annotations

from .param_schema import Divides, Order, Param, Rule, declared, field_violation, read_section

__all__ = ["PARAMS", "CROSS_RULES", "SECTIONS", "param", "section_dataclass", "read", "rule_violation"]

_P = Param
_HZ = dict(gt=0.0, le=4000.0, reboot=True)

# A table, one parameter a row as written: the formatter leaves it alone.
# fmt: off
PARAMS: tuple[Param, ...] = (
    # rates
    _P("rates", "inner_hz", 500.0, "Hz", "Base tick: attitude, torque KF, mixer, nav filter",
       mavlink="RATE_INNER_HZ", **_HZ),
    _P("rates", "outer_hz", 100.0, "Hz", "Position loop (Eq. 7); divides RATE_INNER_HZ",
       mavlink="RATE_OUTER_HZ", **_HZ),
    _P("rates", "arm_hz", 100.0, "Hz", "Arm loop (IK, contact); divides RATE_INNER_HZ", mavlink="RATE_ARM_HZ", **_HZ),
    _P("rates", "dt_min", 0.000125, "s", "Lower clamp of the measured tick interval", gt=0.0, mavlink="RATE_DT_MIN"),
    _P("rates", "dt_max", 0.02, "s", "Upper clamp of the measured tick interval", gt=0.0, mavlink="RATE_DT_MAX"),
    # features
    _P("features", "torque_estimator", True, "", "Kalman-filter disturbance torque into Eq. 5",
       mavlink="FEAT_TORQUE_EST"),
    _P("features", "force_estimator", True, "", "I&I disturbance force in Eq. 7", mavlink="FEAT_FORCE_EST"),
    _P("features", "position_integrator", False, "",
       "PX4-style integrator on r in the position law (PID baseline); ignored while FEAT_FORCE_EST is on",
       mavlink="FEAT_POS_INT"),
    _P("features", "arm_feedforward", True, "", "RNEA arm wrench feedforward into both loops", mavlink="FEAT_ARM_FF"),
    _P("features", "contact_feedforward", True, "", "Wrist force enters the arm feedforward",
       mavlink="FEAT_CONTACT_FF"),
    _P("features", "wrist_sensor", True, "",
       "Wrist force sensor read; off: contact force estimated from the disturbance estimates",
       mavlink="FEAT_WRIST_FT"),
    _P("features", "airborne_height", 0.05, "m", "Height above start before estimators run", ge=0.0,
       mavlink="FEAT_AIRBORNE_H"),
    # attitude (Eqs. 5-6)
    _P("attitude", "lam", (0.75, 0.75, 0.5), "N m s/rad", "Rate gain lambda (Eq. 5)", gt=0.0,
       mavlink="ATT_LAM_", axes="RPY"),
    _P("attitude", "rho", (20.0, 20.0, 5.5), "1/s", "Attitude gain rho (Eq. 5)", gt=0.0,
       mavlink="ATT_RHO_", axes="RPY"),
    _P("attitude", "m1", (2.0, 2.0, 0.2), "N m", "Inner saturation M1, <= ATT_M2", gt=0.0,
       mavlink="ATT_M1_", axes="RPY"),
    _P("attitude", "m2", (3.0, 3.0, 0.3), "N m", "Outer saturation M2", gt=0.0, mavlink="ATT_M2_", axes="RPY"),
    _P("attitude", "yaw_error_max", 0.35, "rad", "Largest heading error the law acts on; beyond it yaw is given up",
       gt=0.0, le=3.2, mavlink="ATT_YAW_ERR_MAX"),
    # position (Eq. 7)
    _P("position", "mass", 1.85, "kg", "Mass the thrust carries", gt=0.0,
       not_mavlink="set from the vehicle by FlightController (its total mass)"),
    _P("position", "lam", (2.5, 2.5, 3.0), "1/s", "Lambda of r = e_dot + Lambda e", gt=0.0,
       mavlink="POS_LAM_", axes="NED"),
    _P("position", "k_p", (2.5, 2.5, 3.0), "1/s", "Gain k_p on r (Eq. 7)", gt=0.0, mavlink="POS_KP_", axes="NED"),
    _P("position", "k_i", (3.75, 3.75, 4.5), "1/s^2",
       "PID baseline: integral gain on r, force limited to POS_DHAT_MAX (PX4 MPC_*_VEL_I_ACC)", ge=0.0,
       mavlink="POS_KI_", axes="NED"),
    _P("position", "estimator_rate", 1.5, "1/s", "I&I force-estimate convergence rate gamma nu", gt=0.0,
       mavlink="POS_EST_RATE"),
    _P("position", "estimator_rate_free", 0.0, "1/s",
       "I&I rate while the tool neither presses nor touches (0: POS_EST_RATE)", ge=0.0,
       mavlink="POS_EST_RATE_F"),
    _P("position", "tilt_max", 35.0, "deg", "Maximum tilt of the thrust from vertical", gt=0.0, lt=90.0, deg=True,
       mavlink="POS_TILT_MAX"),
    _P("position", "thrust_min", 4.1, "N", "Minimum collective thrust, < POS_THR_MAX", ge=0.0, mavlink="POS_THR_MIN"),
    _P("position", "thrust_max", 37.0, "N", "Maximum collective thrust", gt=0.0, mavlink="POS_THR_MAX"),
    _P("position", "d_hat_max", 10.0, "N", "Norm clamp of the force estimate the law uses", gt=0.0,
       mavlink="POS_DHAT_MAX"),
    _P("position", "gravity", 9.81, "m/s^2", "Gravity magnitude, g_ned = (0, 0, gravity)", gt=0.0,
       not_mavlink="a property of the world (vehicle.yaml gravity), not a tuning value"),
    _P("position", "jump_compensation", True, "", "Keep the force estimate continuous on setpoint jumps",
       mavlink="POS_JUMP_COMP"),
    _P("position", "estimator_thrust", False, "",
       "I&I estimator driven by the thrust along the measured attitude, not by the command",
       mavlink="POS_EST_THRUST"),
    _P("position", "ff_lead", 0.07, "s",
       "Lead time on the wrist force the law feeds forward in free air, for the attitude lag (0: none)",
       ge=0.0, le=1.0, mavlink="POS_FF_LEAD"),
    _P("position", "ff_lead_tau", 0.03, "s", "Low-pass time constant of that lead (its gain on a step: lead/tau)",
       gt=0.0, le=1.0, mavlink="POS_FF_LEAD_TAU"),
    _P("position", "ff_lead_max", 3.0, "N", "Norm cap of that lead", gt=0.0, mavlink="POS_FF_LEAD_MAX"),
    # torque Kalman filter
    _P("torque_kf", "gyro_noise_std", 0.005, "rad/s", "Gyro noise standard deviation", gt=0.0,
       mavlink="TKF_GYRO_NOISE"),
    _P("torque_kf", "torque_noise_density", 0.02, "N m/sqrt(s)", "Disturbance random-walk density", gt=0.0,
       mavlink="TKF_TAU_NOISE"),
    _P("torque_kf", "rate_noise_density", 0.02, "rad/s/sqrt(s)", "Rate-model process noise density", ge=0.0,
       mavlink="TKF_RATE_NOISE"),
    _P("torque_kf", "initial_rate_std", 0.1, "rad/s", "Initial rate std (used at reset)", gt=0.0,
       mavlink="TKF_INIT_RATE_SD"),
    _P("torque_kf", "initial_torque_std", 0.5, "N m", "Initial torque std (used at reset)", gt=0.0,
       mavlink="TKF_INIT_TAU_SD"),
    _P("torque_kf", "actuator_time_constant", 0.02, "s", "Motor lag on the commanded torque, 0 none", ge=0.0, le=1.0,
       mavlink="TKF_ACT_TAU"),
    _P("torque_kf", "dt_tolerance", 0.01, "", "Relative dt change that rebuilds F and Q", ge=0.0, le=0.5,
       mavlink="TKF_DT_TOL"),
    _P("torque_kf", "backend", "filterpy", "", "Torque KF implementation", choices=("numpy", "filterpy"), reboot=True,
       mavlink="TKF_BACKEND"),
    # navigation filter
    _P("nav", "accel_noise", 0.5, "m/s^2", "Acceleration process noise", gt=0.0, mavlink="NAVF_ACC_NOISE"),
    _P("nav", "position_noise", 0.001, "m", "Odometry position noise", gt=0.0, mavlink="NAVF_POS_NOISE"),
    _P("nav", "velocity_noise", 0.005, "m/s", "Odometry velocity noise", gt=0.0, mavlink="NAVF_VEL_NOISE"),
    _P("nav", "odometry_rate", 250.0, "Hz", "Nominal odometry rate", gt=0.0, reboot=True, mavlink="NAVF_ODOM_RATE"),
    _P("nav", "attitude_tau", 0.05, "s", "Attitude complementary-filter time constant", gt=0.0,
       mavlink="NAVF_ATT_TAU"),
    # navigation filter: delayed odometry, IMU biases, dead reckoning
    _P("nav", "delay_compensation", True, "",
       "Late odometry compared with the state at its measurement time; off: fused as if measured now",
       mavlink="NAVF_DELAY_COMP"),
    _P("nav", "bias_estimation", True, "", "Estimate gyro and accelerometer biases; off: held at 0",
       mavlink="NAVF_BIAS_EST"),
    _P("nav", "attitude_noise", 0.00175, "rad", "Odometry attitude noise (sets the gyro-bias gain)", gt=0.0,
       mavlink="NAVF_ATT_NOISE"),
    _P("nav", "gyro_bias_noise", 0.0003, "rad/s/sqrt(s)", "Gyro bias random-walk process noise", gt=0.0,
       mavlink="NAVF_GB_NOISE"),
    _P("nav", "accel_bias_noise", 0.003, "m/s^2/sqrt(s)", "Accelerometer bias random-walk process noise", gt=0.0,
       mavlink="NAVF_AB_NOISE"),
    _P("nav", "history_s", 0.2, "s", "State history kept for late odometry; older samples dropped", gt=0.0, le=2.0,
       reboot=True, mavlink="NAVF_HIST_T"),
    _P("nav", "dead_reckoning_s", 0.5, "s", "Odometry age the IMU dead reckoning is trusted for; beyond: nav lost",
       gt=0.0, le=10.0, mavlink="NAVF_DR_HORIZON"),
    # arm (end-effector control)
    _P("arm", "comfort_frd", (0.1, 0.0, 0.3), "m", "Tool point kept when only the tool is commanded", array=True,
       mavlink="MANIP_COMFORT_", axes="FRD"),
    _P("arm", "yaw", 0.0, "rad", "Vehicle yaw when only the tool is commanded", mavlink="MANIP_YAW"),
    _P("arm", "max_joint_speed", 2.0, "rad/s", "Joint setpoint speed limit", gt=0.0, mavlink="MANIP_JNT_VMAX"),
    _P("arm", "max_joint_accel", 20.0, "rad/s^2", "Joint setpoint acceleration limit", gt=0.0,
       mavlink="MANIP_JNT_AMAX"),
    _P("arm", "workspace_margin", 0.02, "", "Fraction of the reach kept free at the edge", ge=0.0, lt=0.5,
       mavlink="MANIP_WS_MARGIN"),
    _P("arm", "joint_trim_rate", 2.0, "1/s", "Joint trim: rate the servos' sag is taken out; 0 off", ge=0.0,
       le=20.0, mavlink="MANIP_TRIM_RATE"),
    _P("arm", "joint_trim_max", 0.15, "rad", "Joint trim: largest correction per joint", ge=0.0, le=0.5,
       mavlink="MANIP_TRIM_MAX"),
    # contact (admittance)
    _P("contact", "force_kp", 0.0, "m/N", "Admittance proportional gain", ge=0.0, mavlink="CONT_FORCE_KP"),
    _P("contact", "force_ki", 0.004, "m/(N s)", "Admittance integral gain", ge=0.0, mavlink="CONT_FORCE_KI"),
    _P("contact", "max_depth", 0.03, "m", "Largest push into the surface", gt=0.0, mavlink="CONT_MAX_DEPTH"),
    _P("contact", "force_filter_tau", 0.02, "s", "Wrist-force low-pass time constant", ge=0.0, mavlink="CONT_FILT_TAU"),
    _P("contact", "contact_threshold", 0.3, "N", "Force above which contact is declared", ge=0.0,
       mavlink="CONT_THRESH"),
    _P("contact", "chatter_force", 0.3, "N", "Admittance gains cut while force steps reverse by more; 0 off",
       ge=0.0, mavlink="CONT_CHATTER_F"),
    _P("contact", "gain_scale_min", 0.1, "", "Smallest admittance gain scale under chatter", gt=0.0, le=1.0,
       mavlink="CONT_GAIN_MIN"),
    # touchdown (uam_fc.control.touchdown)
    _P("contact", "touch_filter_tau", 0.004, "s", "Touch detection: low-pass of the wrist force", ge=0.0,
       mavlink="CONT_TOUCH_TAU"),
    _P("contact", "touch_latency", 0.002, "s", "Touchdown: wrist sample age on arrival plus its period", ge=0.0,
       mavlink="CONT_TOUCH_LAT"),
    _P("contact", "servo_lag", 0.01, "s", "Touchdown: tool's travel time after its reference stops", ge=0.0,
       mavlink="CONT_SERVO_LAG"),
    _P("contact", "touch_sigmas", 3.0, "", "Touchdown: slow band, position-noise sigmas above the plane", ge=0.0,
       mavlink="CONT_TOUCH_NSIG"),
    _P("contact", "touch_peak", 1.5, "", "Touchdown: peak force target, times the commanded force", gt=1.0,
       mavlink="CONT_TOUCH_PEAK"),
    # contact guard (uam_fc.control.contact_guard) and yaw-limited path speed
    _P("contact", "max_force", 0.0, "N", "Guard: force limit; 0: max(2 F, F + 2 N) of the step's force F", ge=0.0,
       mavlink="CONT_MAX_FORCE"),
    _P("contact", "guard_ee_error", 0.03, "m", "Guard: in-plane tool error bound while pressing", gt=0.0,
       mavlink="CONT_GRD_EE_ERR"),
    _P("contact", "guard_saturation_s", 0.5, "s", "Guard: longest mixer saturation (yaw or roll/pitch)", gt=0.0,
       mavlink="CONT_GRD_SAT_T"),
    _P("contact", "guard_tilt", 0.6, "rad", "Guard: tilt bound", gt=0.0, le=1.5, mavlink="CONT_GRD_TILT"),
    _P("contact", "guard_force_timeout", 0.1, "s", "Guard: longest gap in the wrist force reading", gt=0.0,
       mavlink="CONT_GRD_F_TOUT"),
    _P("contact", "guard_contact_lost_s", 0.5, "s", "Guard: longest loss of contact while pressing", gt=0.0,
       mavlink="CONT_GRD_LOST_T"),
    _P("contact", "abort_ramp_s", 0.2, "s", "Guard trip: force ramp to 0", ge=0.0, le=2.0, mavlink="CONT_ABORT_RAMP"),
    _P("contact", "yaw_slow_headroom", 0.15, "", "Path slows below this yaw headroom, stops at 0", ge=0.0, lt=1.0,
       mavlink="CONT_YAW_SLOW"),
    _P("contact", "friction_yaw_share", 0.8, "", "Measured friction: its yaw moment kept within this share of the"
       " yaw authority (0: off)", ge=0.0, le=1.0, mavlink="CONT_FR_YAW_SHR"),
    _P("contact", "friction_force_min", 0.5, "", "Measured friction: lowest share of the mission's force to press with",
       ge=0.0, le=1.0, mavlink="CONT_FR_F_MIN"),
    _P("contact", "friction_trip_s", 0.3, "s", "Guard: longest measured-friction yaw demand beyond the authority",
       gt=0.0, mavlink="CONT_FR_TRIP_T"),
    _P("contact", "friction_min_speed", 0.02, "m/s", "Friction estimate: least sliding speed of a sample", gt=0.0,
       mavlink="CONT_FR_MIN_V"),

    # commander (PX4 names where PX4 has the same quantity in the same unit)
    _P("commander", "takeoff_alt", 2.5, "m", "Takeoff altitude above home", gt=0.0, le=100.0,
       mavlink="MIS_TAKEOFF_ALT"),
    _P("commander", "climb_speed", 1.0, "m/s", "Climb speed", gt=0.0, le=5.0, mavlink="MPC_Z_VEL_MAX_UP"),
    _P("commander", "land_speed", 0.5, "m/s", "Landing descent speed", gt=0.0, le=3.0, mavlink="MPC_LAND_SPEED"),
    _P("commander", "cruise_speed", 1.0, "m/s", "Horizontal speed of legs without their own", gt=0.0, le=10.0,
       mavlink="MPC_XY_CRUISE"),
    _P("commander", "accel", 1.0, "m/s^2", "Peak acceleration of goto/return/mission legs", gt=0.0, le=10.0,
       mavlink="COM_ACC_MAX"),
    _P("commander", "yaw_rate", 0.5, "rad/s", "Yaw rate of commanded heading changes", gt=0.0, le=3.0,
       mavlink="COM_YAW_RATE"),
    _P("commander", "rtl_alt", 3.0, "m", "Return altitude above home", ge=0.5, le=100.0, mavlink="RTL_RETURN_ALT"),
    _P("commander", "acceptance_radius", 0.2, "m", "Waypoint acceptance radius", gt=0.0, le=10.0,
       mavlink="NAV_ACC_RAD"),
    _P("commander", "offboard_timeout", 1.0, "s", "Offboard setpoint loss timeout (wall time)", gt=0.0, le=60.0,
       mavlink="COM_OF_LOSS_T"),
    _P("commander", "disarm_land", 2.0, "s", "Auto-disarm after landing, 0 never", ge=0.0, le=60.0,
       mavlink="COM_DISARM_LAND"),
    _P("commander", "disarm_preflight", 10.0, "s", "Auto-disarm if not taking off, 0 never", ge=0.0, le=600.0,
       mavlink="COM_DISARM_PRFLT"),
    _P("commander", "arm_speed", 0.1, "m/s", "Speed of tool moves commanded from the GCS", gt=0.0, le=1.0,
       mavlink="COM_TOOL_SPEED"),
    # failsafe
    _P("failsafe", "odometry_timeout", 0.5, "s", "No odometry in flight: failsafe descent", gt=0.0, le=10.0,
       mavlink="FS_ODOM_TIMEOUT"),
    _P("failsafe", "arm_timeout", 0.2, "s", "No arm state: arm setpoint held", gt=0.0, le=10.0,
       mavlink="FS_ARM_TIMEOUT"),
    _P("failsafe", "plant_timeout", 1.0, "s", "Vehicle link down (wall time): plant lost", gt=0.0, le=60.0,
       mavlink="FS_PLANT_TIMEOUT"),
    # wrist force sensor handling (uam_fc.control.wrist_ft)
    _P("wrist_ft", "compensate_tool", True, "", "Subtract the tool's predicted weight and inertia from the wrist force",
       mavlink="WFT_COMP_TOOL"),
    _P("wrist_ft", "tare", True, "", "Take the wrist sensor bias in free air before each contact",
       mavlink="WFT_TARE"),
    _P("wrist_ft", "track_bias", True, "", "Track the wrist bias along the normal while pressing (I&I force)",
       mavlink="WFT_TRACK"),
    _P("wrist_ft", "tare_window", 0.5, "s", "Tare: free-air averaging window", gt=0.0, le=10.0,
       mavlink="WFT_TARE_WIN"),
    _P("wrist_ft", "tare_guard", 0.1, "s", "Tare: block length, also the newest stretch left out", gt=0.0, le=2.0,
       mavlink="WFT_TARE_GUARD"),
    _P("wrist_ft", "tare_max_joint_speed", 0.5, "rad/s", "Tare: joints must turn slower than this", gt=0.0,
       mavlink="WFT_TARE_QDOT"),
    _P("wrist_ft", "tare_max_spread", 0.3, "N", "Tare: a block whose force spans more is skipped", gt=0.0,
       mavlink="WFT_TARE_SPREAD"),
    _P("wrist_ft", "track_rate", 0.2, "1/s", "Bias tracking gain on the normal force residual", ge=0.0, le=1.5,
       mavlink="WFT_TRK_RATE"),
    _P("wrist_ft", "track_max_rate", 0.05, "N/s", "Bias tracking rate limit", ge=0.0, mavlink="WFT_TRK_MAXRATE"),
    _P("wrist_ft", "track_max", 1.0, "N", "Bias tracking: largest correction from the tare", ge=0.0,
       mavlink="WFT_TRK_MAX"),
)
# fmt: on

#: Rules tying two fields of a section together, checked by the loader, the dataclasses
#: that validate themselves, and the MAVLink PARAM_SET path.
CROSS_RULES: tuple[Rule, ...] = (
    Divides("outer_rate_divides_inner", "rates", "outer_hz", "inner_hz"),
    Divides("arm_rate_divides_inner", "rates", "arm_hz", "inner_hz"),
    Order("dt_min_below_dt_max", "rates", "dt_min", "dt_max", strict=True),
    Order("m1_within_m2", "attitude", "m1", "m2", strict=False),
    Order("thrust_min_below_max", "position", "thrust_min", "thrust_max", strict=True),
)

#: Section names in ``ControllerParams`` order.
SECTIONS: tuple[str, ...] = tuple(dict.fromkeys(p.section for p in PARAMS))

_BY_PATH = {(p.section, p.field): p for p in PARAMS}
if len(_BY_PATH) != len(PARAMS):
    raise ValueError("a parameter is declared twice")
for _r in CROSS_RULES:
    if not all((_r.section, f) in _BY_PATH for f in _r.fields):
        raise ValueError(f"cross-rule {_r.name} names an undeclared field")


def param(section: str, field: str) -> Param:
    """The declaration of ``section.field``; ``KeyError`` if there is none."""
    return _BY_PATH[(section, field)]


def section_dataclass(section: str):
    """Class decorator (under ``@dataclass``): the section's declared field defaults."""
    return declared(PARAMS, section)


def read(reader, section: str, cls, **defaults):
    """``cls`` loaded from a :class:`uam_fc.config.Reader` of ``section`` (see
    :func:`~uam_fc.control.param_schema.read_section`)."""
    return read_section(reader, PARAMS, CROSS_RULES, section, cls, **defaults)


def rule_violation(section: str, obj) -> str | None:
    """``"<field> <why>"`` for the first cross-rule of ``section`` the dataclass ``obj``
    breaks, else ``None`` (for ``__post_init__`` checks)."""
    broken = field_violation(CROSS_RULES, section, lambda f: getattr(obj, f))
    return None if broken is None else f"{broken[0]} {broken[1]}"
