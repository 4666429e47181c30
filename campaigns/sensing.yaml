# Sensing as flown (issue 15): missions 1 and 2 under three sensor suites, and under `vio` with
# each part of the controller's sensing switched off in turn, over 10 report seeds (draw i flies
# plant seed 10000 + i in every variant: a paired comparison). Tune on seeds 0-999 only.
#
# Each variant replaces the mission's `world.sensors` whole by a preset (the missions' own sensor
# keys are today's mocap values, and a key beside `preset` would override the preset's). The
# controller's noise settings are its own (`controller.nav.*`, set per variant, tuned for the
# preset on seeds 0-999); they never read the world. Format: docs/campaigns.md; the table: bench/sensing.py.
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
    vio:
      set: &vio {world.sensors: {preset: vio},
             controller.nav.odometry_rate: 30.0, controller.nav.position_noise: 0.003,
             controller.nav.velocity_noise: 0.01, controller.nav.attitude_noise: 0.0052,
             controller.nav.attitude_tau: 0.3, controller.nav.accel_noise: 0.08,
             controller.nav.gyro_bias_noise: 0.0005, controller.nav.accel_bias_noise: 0.02,
             controller.nav.dead_reckoning_s: 1.5}
    vio_no_delay_comp: {set: {<<: *vio, controller.nav.delay_compensation: false}}
    vio_no_bias_est: {set: {<<: *vio, controller.nav.bias_estimation: false}}
    vio_no_ft_handling:
      set: {<<: *vio, controller.wrist_ft.compensate_tool: false, controller.wrist_ft.tare: false,
            controller.wrist_ft.track_bias: false}
    degraded:
      set: {world.sensors: {preset: degraded},
            controller.nav.odometry_rate: 20.0, controller.nav.position_noise: 0.005,
            controller.nav.velocity_noise: 0.02, controller.nav.attitude_noise: 0.0087,
            controller.nav.attitude_tau: 0.3, controller.nav.accel_noise: 0.1,
            controller.nav.gyro_bias_noise: 0.001, controller.nav.accel_bias_noise: 0.04,
            controller.nav.dead_reckoning_s: 2.0}
