# The evaluation ladder (uam_fc.control.ablation) on both missions and both plants, over
# 10 report seeds: 2 missions x 7 presets x 2 plants x 10 seeds = 280 runs, paired (draw i
# flies plant seed 10000 + i in every variant). bench/results.py turns it into the README's
# tables. Format: docs/campaigns.md.
name: ablation
description: ablation ladder x {nominal, model_errors} x {mission 1, mission 2}, 10 report seeds
base: ../config/missions/mission1.yaml
runs: 10
seed: 10000
keep: none
matrix:
  mission:
    mission1: {base: ../config/missions/mission1.yaml}
    mission2: {base: ../config/missions/mission2.yaml}
  ablation:
    pd: {ablation: pd}
    pid: {ablation: pid}
    kf: {ablation: kf}
    ii: {ablation: ii}
    thesis: {ablation: thesis}
    thesis+ff: {ablation: thesis+ff}
    full: {ablation: full}
  plant:
    nominal: {plant: ../config/plants/nominal.yaml}
    model_errors: {plant: ../config/plants/model_errors.yaml}
