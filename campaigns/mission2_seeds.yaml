# Mission 2 (square and circle traced on a table, pressing 2 N) over 20 plant seeds.
# Seeds 10000-10019 are report seeds: no tuning looked at them. Format: docs/campaigns.md.
name: mission2_seeds
description: mission 2, the full controller, nominal plant, 20 report seeds
base: ../config/missions/mission2.yaml
runs: 20
seed: 10000
ablation: full
plant: ../config/plants/nominal.yaml
rank_by: ee_rms_error_m
keep: worst:3
pass:
  - success_rate >= 1.0
  - median(ee_rms_error_m) <= 0.003
  - p95(ee_max_error_m) <= 0.010
  - p95(contact_force_rms_error_n) <= 0.15
  - p95(settle_max_deviation_m) <= 0.011      # tuning seeds 0-4: 9.0-9.4 mm
  - p95(hold_max_deviation_m) <= 0.004        # tuning seeds 0-4: 2.8-3.3 mm
