# The campaign tests' campaign: 3 draws x 2 grid points x 2 variants = 12 runs of 3 s.
name: small
base: short_hold.yaml
runs: 3
seed: 7
keep: none
rank_by: disturbance_max_deviation_m
vary:
  world.disturbances[0].torque_ned[0]: {uniform: [0.0, 0.2]}
  world.wind.mean_ned[1]: {normal: [0.0, 0.5]}
  controller.position.k_p[0]: {grid: [2.0, 2.5]}
matrix:
  ablation:
    thesis: {ablation: thesis}
    full: {ablation: full}
pass:
  - success_rate >= 0.5
  - p95(disturbance_max_deviation_m) <= 0.05
