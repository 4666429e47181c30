# Controller overlay for visual-inertial odometry class sensing (the plant's
# `world.sensors.preset: vio`: odometry at 30 Hz, 25 ms late, 3 mm / 0.3 deg noise, dropouts
# of 0.2 s now and then, IMU biases). Only the navigation filter's settings change; merge it
# over config/controller.yaml with `--controller-overlay config/controller/vio.yaml` (uam-fc,
# uam-sitl) or `controller_overlays:` in a campaign. Tuned on campaign seeds 0-4 of
# campaigns/sensing.yaml and campaigns/contact_sensing.yaml.
nav:
  odometry_rate: 30.0        # Hz, the VIO's rate
  position_noise: 0.003      # m
  velocity_noise: 0.01       # m/s
  attitude_noise: 0.0052     # rad (0.3 deg)
  attitude_tau: 0.3          # s, the attitude filter trusts the gyro longer
  accel_noise: 0.08          # m/s^2, process noise
  gyro_bias_noise: 0.0005    # rad/s/sqrt(s)
  accel_bias_noise: 0.02     # m/s^2/sqrt(s)
  dead_reckoning_s: 1.5      # s: a 0.2 s mean dropout (bursts to ~1 s) must not end a flight
contact:
  touch_latency: 0.015       # s, the wrist sample's age on arrival + its period: 5 ms arm state + 1 ms jitter, rounded to 8 ms in lockstep, + 5 ms F/T filter + 2 ms period
