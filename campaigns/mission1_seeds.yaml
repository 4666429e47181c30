# Mission 1 (hold against a tip torque) over 20 plant seeds: sensor noise and nothing else
# changes from run to run. Seeds 10000-10019 are report seeds: no tuning looked at them
# (tune on seeds 0-999: copy this file with seed: 0). Format: docs/campaigns.md.
name: mission1_seeds
description: mission 1, the full controller, nominal plant, 20 report seeds
base: ../config/missions/mission1.yaml
runs: 20
seed: 10000
ablation: full
plant: ../config/plants/nominal.yaml
rank_by: hold_max_deviation_m
keep: worst:3
pass:
  - success_rate >= 1.0
  - median(hold_max_deviation_m) <= 0.002
  - p95(hold_max_deviation_m) <= 0.003
  - p95(settle_max_deviation_m) <= 0.007      # tuning seeds 0-4: 4.8-5.9 mm
