# Mission 1 (thesis section 3-1): fly to a point, move the arm to a point of its workspace,
# then a torque is applied at the end effector and the vehicle must hold its position.
# Format: config/missions/README.md. SI units, NED world, FRD body, radians.
#
# Nominal timeline (every step is time-based, so it is fixed):
#   0-6 s takeoff, 6-10 s goto, 10-12 s hold, 12-14 s arm move, 14-26 s hold;
#   the torque step starts at 17 s (3 s into the hold, after the arm move has settled)
#   and stays on: 9 s of holding against it are measured before the mission ends hovering.
mission:
  name: mission1
  description: fly to a point, reach forward with the arm, hold against a 0.3 N m tip torque
  vehicle: ../vehicle.yaml
  start: ground
  steps:
    - {type: takeoff, altitude: 1.5, duration: 6.0}                       # to NED z = -1.5
    - {type: goto, position: [1.0, 0.0, -1.5], yaw: 0.0, duration: 4.0}  # peak 0.47 m/s
    - {type: hold, duration: 2.0}
    # from hanging (FRD [0, 0, 0.41]) to 0.2 m forward: 0.244 m from the shoulder (reach 0.3)
    - {type: arm_move, target_frd: [0.2, 0.0, 0.25], duration: 2.0}
    - {type: hold, duration: 12.0}
world:
  seed: 1
  initial: {p_ned: [0.0, 0.0, 0.0], yaw: 0.0, q_arm: [0.0, 0.0, 0.0]}
  contact_planes: []
  disturbances:
    # about NED x (roll): a torque about y would nearly cancel the forward arm's gravity torque
    - {t_start: 17.0, t_end: null, torque_ned: [0.3, 0.0, 0.0], force_ned: [0.0, 0.0, 0.0], at: end_effector}
  sensors: {odometry_rate: 250, position_noise: 0.001, velocity_noise: 0.005, attitude_noise_deg: 0.1,
            gyro_rate: 500, gyro_noise: 0.005, accel_noise: 0.05, arm_rate: 100, joint_noise: 0.001,
            force_noise: 0.05}
  wind: {mean_ned: [0.0, 0.0, 0.0], gust_std: 0.0}
