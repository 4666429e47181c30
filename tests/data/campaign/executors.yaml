# The executor tests' campaign (tests/test_campaign_run.py): 3 draws x 2 variants = 6 runs of
# the short_hold mission with its holds cut to 0.3 s and 0.5 s (1.8 s in all; the tip torque
# from 1.6 s to the end), enough rounds on 2 workers to stop or kill it half-way. The runs are
# short because the test file flies this campaign ten times.
name: executors
base: short_hold.yaml
runs: 3
seed: 21
keep: none
rank_by: disturbance_max_deviation_m
vary:
  mission.steps[0].duration: 0.3
  mission.steps[2].duration: 0.5
  world.disturbances[0].torque_ned[0]: {uniform: [0.0, 0.2]}
  world.wind.mean_ned[1]: {normal: [0.0, 0.5]}
matrix:
  ablation:
    thesis: {ablation: thesis}
    full: {ablation: full}
pass:
  - success_rate >= 0.5
