# A 3 s mission for the campaign tests: start hovering, move the arm, hold against a tip torque.
mission:
  name: short_hold
  vehicle: ../../../config/vehicle.yaml
  start: air
  steps:
    - {type: hold, duration: 0.5}
    - {type: arm_move, target_frd: [0.15, 0.0, 0.25], duration: 1.0}
    - {type: hold, duration: 1.5}
world:
  seed: 0
  initial: {p_ned: [0.0, 0.0, -1.0], yaw: 0.0, q_arm: [0.0, 0.0, 0.0]}
  disturbances:
    - {t_start: 1.6, t_end: 2.6, torque_ned: [0.1, 0.0, 0.0], force_ned: [0.0, 0.0, 0.0], at: end_effector}
  wind: {mean_ned: [0.0, 0.0, 0.0], gust_std: 0.0}
