# uam-fc flight controller configuration, tuned for config/vehicle.yaml.
# SI units (rad, s, m, N, N m) unless a key says otherwise (tilt_max_deg).
# Every key is optional; a missing key takes the default shown here. Unknown keys and
# out-of-range values fail at load with the file and key path.
rates:
  inner_hz: 500          # base tick: attitude law, torque Kalman filter, mixer, nav filter
  outer_hz: 100          # position law (Eq. 7) and the RNEA feedforward; divides inner_hz
  arm_hz: 100            # end-effector IK and contact admittance; divides inner_hz
  dt_min: 0.000125       # s, clamp of the measured tick interval (as PX4)
  dt_max: 0.02           # s
features:                # switch each part off to measure what it is worth
  torque_estimator: true     # Kalman-filter disturbance torque into Eq. 5
  force_estimator: true      # I&I disturbance force in Eq. 7
  position_integrator: false # PID baseline: PX4-style integrator on r (position.k_i); used
                             # only with force_estimator off (I&I is an integrator on r itself)
  arm_feedforward: true      # RNEA-predicted arm wrench into both loops
  contact_feedforward: true  # measured wrist force enters that prediction
  wrist_sensor: true         # read the wrist force sensor; false: sensorless, the contact
                             # force is estimated from the I&I force and KF torque estimates
  airborne_height: 0.05      # m above the start before the estimators run
attitude:                # Eqs. 5-6: T_i = -sat_M2(tau_hat_i + sat_M1(lam_i (omega_i + rho_i q_e_i)))
  lam: [0.75, 0.75, 0.5]     # N m s/rad (roll, pitch, yaw)
  rho: [20.0, 20.0, 5.5]     # 1/s
  m1: [2.0, 2.0, 0.2]        # N m, inner saturation
  m2: [3.0, 3.0, 0.3]        # N m, outer saturation (rotor authority: 3.27, 0.33)
position:                # Eq. 7, immersion and invariance; mass is set from the vehicle
  lam: [2.5, 2.5, 3.0]       # 1/s, filtered error r = e_dot + lam e
  k_p: [2.5, 2.5, 3.0]       # 1/s
  k_i: [3.75, 3.75, 4.5]     # 1/s^2, PID baseline only (PX4 MPC_XY/Z_VEL_I_ACC): estimator_rate * k_p,
                             # the integral gain I&I has in PI form; its force is clamped to d_hat_max
  estimator_rate: 1.5        # 1/s, gamma * nu: convergence rate of the force estimate
  estimator_rate_free: 3.0   # 1/s, the same while the tool neither presses nor touches (0: estimator_rate);
                             # faster against gusts, twice the estimate's noise (docs/feedforward.md)
  tilt_max_deg: 35.0
  thrust_min: 4.1            # N
  thrust_max: 37.0           # N
  d_hat_max: 10.0            # N, clamp of the estimate the law uses (and of the PID integrator's force)
  estimator_thrust: false    # true: I&I driven by the thrust along the measured attitude, not the command
                             # (it then does not learn the attitude loop's lag as a force; docs/feedforward.md)
  ff_lead: 0.07              # s, lead on the fed-forward wrist force in free air (not while touching),
                             # for the attitude loop's tilt lag; 0: none (control/force_lead.py)
  ff_lead_tau: 0.03          # s, its low-pass: a force step is over-commanded by ff_lead/ff_lead_tau at first
  ff_lead_max: 3.0           # N, norm cap of the lead
torque_kf:               # disturbance-torque Kalman filter on the rotational dynamics
  gyro_noise_std: 0.005      # rad/s
  torque_noise_density: 0.3  # N m / sqrt(s), random walk of the disturbance (tuned on mission 1, seeds 0-3)
  rate_noise_density: 0.02   # rad/s / sqrt(s)
  actuator_time_constant: 0.02   # s, motor lag applied to the commanded torque
  backend: numpy             # numpy: the KF equations on floats (20 us); filterpy: the same
                             # filter through filterpy (58 us here), the reference it is tested against
nav:                     # navigation filter for the pose the IK steers through
  accel_noise: 0.5           # m/s^2 process noise
  position_noise: 0.001      # m, odometry
  velocity_noise: 0.005      # m/s, odometry
  odometry_rate: 250.0       # Hz
  attitude_tau: 0.05         # s, complementary-filter time constant
  delay_compensation: true   # late odometry compared with the state at its measurement time
  bias_estimation: true      # estimate gyro and accelerometer biases (off: held at 0)
  attitude_noise: 0.00175    # rad, odometry attitude noise (sets the gyro-bias gain)
  gyro_bias_noise: 0.0003    # rad/s/sqrt(s), gyro bias random walk
  accel_bias_noise: 0.003    # m/s^2/sqrt(s), accelerometer bias random walk
  history_s: 0.2             # s of state history for late odometry (older samples dropped)
  dead_reckoning_s: 0.5      # s of IMU dead reckoning without odometry; beyond: nav lost (failsafe)
arm:
  comfort_frd: [0.15, 0.0, 0.25]  # m, tool point the vehicle keeps when only the tool is commanded
  yaw: 0.0
  max_joint_speed: 2.0       # rad/s
  max_joint_accel: 20.0      # rad/s^2
  workspace_margin: 0.02     # fraction of the reach kept free at the workspace edge
  joint_trim_rate: 2.0       # 1/s, integral of the servos' missed angle added to their setpoints; 0 off
  joint_trim_max: 0.15       # rad, largest trim per joint
contact:                 # admittance along the plane normal
  force_kp: 0.003            # m/N
  force_ki: 0.05             # m/(N s)
  max_depth: 0.03            # m
  force_filter_tau: 0.02     # s
  contact_threshold: 0.3     # N
  chatter_force: 0.3         # N: the admittance gains are cut while the force chatters
  friction_yaw_share: 0.8    # measured friction: its yaw moment kept within this share of the yaw authority; 0 off
  friction_force_min: 0.5    # ... by pressing with less force, not below this share of the mission's
  friction_trip_s: 0.3       # s beyond the authority even then: the guard ends the path
  friction_min_speed: 0.02   # m/s, the friction estimate's least sliding speed
  # touchdown (docs/contact-touchdown.md): contact detected on every wrist sample, the
  # approach slowed near the plane so the peak stays under touch_peak x the commanded force
  touch_filter_tau: 0.004    # s, detection low-pass of the wrist force
  touch_latency: 0.002       # s, wrist sample age on arrival + its period (mocap-class: 500 Hz, no delay)
  servo_lag: 0.01            # s, the tool's travel after its reference stops (arm servos)
  touch_sigmas: 3.0          # slow band: position-noise sigmas above the plane
  touch_peak: 1.5            # touchdown peak target, times the commanded force
commander:               # flight modes a ground station drives (PX4 parameter in brackets)
  takeoff_alt: 2.5           # m above home [MIS_TAKEOFF_ALT]
  climb_speed: 1.0           # m/s [MPC_Z_VEL_MAX_UP]
  land_speed: 0.5            # m/s [MPC_LAND_SPEED]
  cruise_speed: 1.0          # m/s, horizontal legs without their own speed [MPC_XY_CRUISE]
  accel: 1.0                 # m/s^2, peak acceleration of those legs
  yaw_rate: 0.5              # rad/s
  rtl_alt: 3.0               # m above home [RTL_RETURN_ALT]
  acceptance_radius: 0.2     # m, waypoint reached [NAV_ACC_RAD]
  offboard_timeout: 1.0      # s of wall time without setpoints: offboard -> hold [COM_OF_LOSS_T]
  disarm_land: 2.0           # s after landing: disarm; 0 never [COM_DISARM_LAND]
  disarm_preflight: 10.0     # s armed on the ground without taking off: disarm; 0 never [COM_DISARM_PRFLT]
  arm_speed: 0.1             # m/s, tool moves commanded from the ground station
failsafe:                # onboard process link timeouts
  # odometry_timeout: s without odometry in flight: failsafe descent; not given: nav.dead_reckoning_s
  arm_timeout: 0.2           # s without arm state: arm setpoint held
  plant_timeout: 1.0         # s (wall) with the vehicle link down: plant lost
wrist_ft:                # wrist force sensor handling (uam_fc.control.wrist_ft): contact force =
                         # reading - tool load - bias (sensor frame)
  compensate_tool: true      # subtract m_tool (g - a_tool_com) predicted from vehicle.arm.wrist and the IMU
  tare: true                 # bias = mean reading - load in free air before each contact (ee_path approach)
  track_bias: true           # while pressing: bias follows the I&I force residual along the normal
  tare_window: 0.5           # s, free-air averaging window
  tare_guard: 0.1            # s, averaging block; the newest block (and a free run's first) is left out
  tare_max_joint_speed: 0.5  # rad/s, joints slower than this while taring
  tare_max_spread: 0.3       # N, a block whose residual spans more (a bump, fast motion) is skipped
  track_rate: 0.2            # 1/s, tracking gain (well below position.estimator_rate)
  track_max_rate: 0.05       # N/s, tracking rate limit
  track_max: 1.0             # N, largest tracked correction from the tare
