# Hold against a tip wrench (format: docs/campaign-generators.md).
# Mission 1 (fly to a point, reach forward, hold), its 0.3 N m step replaced by one random
# tip wrench: a torque of 0-0.5 N m about any axis and a force of 0-2 N along any direction,
# stepped on while the arm moves (12-14 s; from 11.5 s) and off 0.5-4 s later, during the arm
# motion or the hold after it; in a wind of 0-2 m/s from any direction with gusts.
# Seeds 10000.. are report seeds; tune on 0-999 only.
name: disturbance_hold
description: tip torque 0-0.5 N m, tip force 0-2 N, stepped on and off during the arm motion, wind 0-2 m/s with gusts
base: ../config/missions/mission1.yaml
runs: 100
seed: 10000
rank_by: hold_max_deviation_m
keep: worst:5
vary:
  disturbance:
    torque: {uniform: [0.0, 0.5]}         # N m
    force: {uniform: [0.0, 2.0]}          # N
    axis: random                          # uniform on the sphere, torque and force each
    t_start: {uniform: [11.5, 14.0]}      # s: the arm moves 12-14 s
    duration: {uniform: [0.5, 4.0]}       # s, then off
    at: end_effector
  wind:
    speed: {uniform: [0.0, 2.0]}          # m/s
    azimuth_deg: {uniform: [0.0, 360.0]}  # the direction the air moves towards
    gust_std: {uniform: [0.0, 0.6]}       # m/s
    gust_time_constant: {uniform: [0.5, 3.0]}  # s
# The targets: max deviation p95 <= 15 mm over the runs whose yaw torque is within the vehicle's
# authority, <= 5 cm in every run. The split by yaw authority needs the summary's help (the
# drawn vary.disturbance.torque_z is in every row); here the p95 is taken over every run.
pass:
  - success_rate >= 0.98
  - p95(hold_max_deviation_m) <= 0.015
  - max(hold_max_deviation_m) <= 0.05
  - p95(settle_max_deviation_m) <= 0.012      # tuning seeds 0-11: 4.4-10.6 mm
