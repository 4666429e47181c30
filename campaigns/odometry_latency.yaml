# EE and force RMS against odometry latency: mission 2 under the `vio` sensor suite
# with the odometry's latency swept from 0 to 60 ms in 15 ms steps (no jitter, so the axis is the latency), with
# the navigation filter's delay compensation on and off, over 10 report seeds (draw i flies plant
# seed 10000 + i in every variant). Tune on seeds 0-999 only. The figure: bench/sensing.py.
name: odometry_latency
description: mission 2 under vio, odometry latency 0-60 ms, delay compensation on and off
base: ../config/missions/mission2.yaml
runs: 10
seed: 10000
ablation: full
plant: ../config/plants/nominal.yaml
keep: none
controller_overlays: [../config/controller/vio.yaml]   # the navigation filter's vio settings, every case
matrix:
  case:                # delay compensation on/off x odometry latency (ms)
    on_0ms:
      set: {world.sensors: {preset: vio, odometry_jitter_ms: 0.0, odometry_latency_ms: 0.0}, controller.nav.delay_compensation: true}
    on_15ms: {set: {world.sensors: {preset: vio, odometry_jitter_ms: 0.0, odometry_latency_ms: 15.0}, controller.nav.delay_compensation: true}}
    on_30ms: {set: {world.sensors: {preset: vio, odometry_jitter_ms: 0.0, odometry_latency_ms: 30.0}, controller.nav.delay_compensation: true}}
    on_45ms: {set: {world.sensors: {preset: vio, odometry_jitter_ms: 0.0, odometry_latency_ms: 45.0}, controller.nav.delay_compensation: true}}
    on_60ms: {set: {world.sensors: {preset: vio, odometry_jitter_ms: 0.0, odometry_latency_ms: 60.0}, controller.nav.delay_compensation: true}}
    off_0ms: {set: {world.sensors: {preset: vio, odometry_jitter_ms: 0.0, odometry_latency_ms: 0.0}, controller.nav.delay_compensation: false}}
    off_15ms: {set: {world.sensors: {preset: vio, odometry_jitter_ms: 0.0, odometry_latency_ms: 15.0}, controller.nav.delay_compensation: false}}
    off_30ms: {set: {world.sensors: {preset: vio, odometry_jitter_ms: 0.0, odometry_latency_ms: 30.0}, controller.nav.delay_compensation: false}}
    off_45ms: {set: {world.sensors: {preset: vio, odometry_jitter_ms: 0.0, odometry_latency_ms: 45.0}, controller.nav.delay_compensation: false}}
    off_60ms: {set: {world.sensors: {preset: vio, odometry_jitter_ms: 0.0, odometry_latency_ms: 60.0}, controller.nav.delay_compensation: false}}
