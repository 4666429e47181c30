# Controller overlay for degraded sensing (the plant's `world.sensors.preset: degraded`:
# odometry at 20 Hz, 50 ms late, 5 mm / 0.5 deg noise, dropouts of 0.5 s, twice vio's IMU
# biases). Only the navigation filter's settings change; merge it over
# config/controller.yaml with `--controller-overlay config/controller/degraded.yaml` or
# `controller_overlays:` in a campaign. Tuned on campaign seeds 0-4.
nav:
  odometry_rate: 20.0        # Hz
  position_noise: 0.005      # m
  velocity_noise: 0.02       # m/s
  attitude_noise: 0.0087     # rad (0.5 deg)
  attitude_tau: 0.3          # s
  accel_noise: 0.1           # m/s^2, process noise
  gyro_bias_noise: 0.001     # rad/s/sqrt(s)
  accel_bias_noise: 0.04     # m/s^2/sqrt(s)
  dead_reckoning_s: 2.0      # s
contact:
  touch_latency: 0.026       # s, the wrist sample's age on arrival + its period: 10 ms arm state + 3 ms jitter, 14 ms in lockstep, + 10 ms F/T filter + 2 ms period
