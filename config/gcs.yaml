# uam-fc ground-station link (MAVLink 2 over UDP, PX4 conventions): docs/gcs.md.
# Every key is optional; missing keys take the values shown.
system_id: 1
component_id: 1
endpoints:                       # udp://REMOTE?bind=LOCAL sends to REMOTE; udpin://ADDR listens
  - udp://127.0.0.1:14550?bind=0.0.0.0:18570   # ground station (QGroundControl, MAVProxy), as PX4 SITL
  - udp://127.0.0.1:14540?bind=0.0.0.0:14580   # API / offboard (MAVSDK), as PX4 SITL
home:                            # geodetic point of the NED origin (PX4 SITL's default)
  lat_deg: 47.397742
  lon_deg: 8.545594
  alt_m: 488.0                   # AMSL
signing_key: null                # MAVLink 2 signing key file (32 bytes or 64 hex digits); null: off
params_overlay: null             # PREFLIGHT_STORAGE saves changed parameters here (YAML)
max_rx_frames_per_s: 2000        # datagrams parsed per second; the excess is dropped and counted
request_queue: 64                # commands/parameters/missions waiting for the control loop
stream_rates_hz:                 # Hz, 0 = off; SET_MESSAGE_INTERVAL changes them per endpoint
  HEARTBEAT: 1
  SYS_STATUS: 1
  EXTENDED_SYS_STATE: 1
  ATTITUDE: 20
  ATTITUDE_QUATERNION: 10
  LOCAL_POSITION_NED: 10
  GLOBAL_POSITION_INT: 5
  HOME_POSITION: 0.5
  BATTERY_STATUS: 0.5
  VFR_HUD: 4
  MISSION_CURRENT: 1
  NAMED_VALUE_FLOAT: 5           # the arm: ARM_Q1..3 (rad), EE_N/E/D (m), F_CONTACT (N)
