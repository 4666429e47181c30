# Sensing as flown: missions 1 and 2 under three sensor suites, and under `vio` with
# each part of the controller's sensing switched off in turn, over 10 report seeds (draw i flies
# plant seed 10000 + i in every variant: a paired comparison). Tune on seeds 0-999 only.
#
# Each variant replaces the mission's `world.sensors` whole by a preset (the missions' own sensor
# keys are today's mocap values, and a key beside `preset` would override the preset's). The
# controller's noise settings are its own (the overlays config/controller/vio.yaml and
# degraded.yaml, tuned for the presets on seeds 0-4); they never read the world.
# Format: docs/campaigns.md; the table: bench/sensing.py.
name: sensing
description: missions 1 and 2 under mocap, vio and degraded sensing; vio without delay compensation, bias estimation or F/T handling
base: ../config/missions/mission1.yaml
runs: 10
seed: 10000
ablation: full
plant: ../config/plants/nominal.yaml
keep: none
matrix:
  mission:
    mission1: {base: ../config/missions/mission1.yaml}
    mission2: {base: ../config/missions/mission2.yaml}
  sensing:
    mocap: {set: {world.sensors: {preset: mocap}}}
    vio: {controller_overlays: &vio_nav [../config/controller/vio.yaml], set: &vio {world.sensors: {preset: vio}}}
    vio_no_delay_comp: {controller_overlays: *vio_nav, set: {<<: *vio, controller.nav.delay_compensation: false}}
    vio_no_bias_est: {controller_overlays: *vio_nav, set: {<<: *vio, controller.nav.bias_estimation: false}}
    vio_no_ft_handling:
      controller_overlays: *vio_nav
      set: {<<: *vio, controller.wrist_ft.compensate_tool: false, controller.wrist_ft.tare: false,
            controller.wrist_ft.track_bias: false}
    degraded: {controller_overlays: [../config/controller/degraded.yaml], set: {world.sensors: {preset: degraded}}}
