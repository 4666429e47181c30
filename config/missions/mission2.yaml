# Mission 2 (thesis section 3-1): vehicle and arm move together so that the end effector
# follows a chain of lines and circles on a plane while pressing on it with a normal force.
# Format: config/missions/README.md. SI units, NED world, FRD body, radians.
#
# A horizontal work surface (a table top 1.0 m above the take-off point, NED z = -1.0, facing
# up) spans north 0.7..1.3 m, east -0.3..0.3 m. In its plane coordinates (u, v) = (north,
# east) relative to its centre [1.0, 0.0, -1.0] the tool traces, at 0.1 m/s pressing 2 N:
# a 0.2 m square centred on the table (starting at the middle of its south side, stopping
# smoothly at each corner), then, passing that start point at speed (the junction is
# tangent), the inscribed circle of radius 0.1 m. The vehicle keeps the arm posture
# FRD [0.15, 0, 0.25]: it hovers ~0.25 m above the surface, 0.15 m behind the tool.
mission:
  name: mission2
  description: square and circle traced on a table while pressing 2 N
  vehicle: ../vehicle.yaml
  start: ground
  steps:
    - {type: takeoff, altitude: 1.6, speed: 0.5}          # hanging tool stays above the table
    - {type: goto, position: [0.75, 0.0, -1.6], yaw: 0.0, speed: 0.5}
    - {type: arm_move, target_frd: [0.15, 0.0, 0.25], duration: 2.0}  # 0.205 m from the shoulder
    - {type: goto, position: [0.75, 0.0, -1.32], speed: 0.2}         # tool 7 cm above the table
    - {type: hold, duration: 1.0}
    - type: ee_path
      plane: {point: [1.0, 0.0, -1.0], normal: [0.0, 0.0, -1.0]}
      start: [-0.1, 0.0]
      speed: 0.1
      force: 2.0
      approach_speed: 0.02
      standoff: 0.03
      search_depth: 0.05
      posture_frd: [0.15, 0.0, 0.25]
      segments:
        - {line: {to: [-0.1, 0.1]}}
        - {line: {to: [0.1, 0.1]}}
        - {line: {to: [0.1, -0.1]}}
        - {line: {to: [-0.1, -0.1]}}
        - {line: {to: [-0.1, 0.0]}}
        - {arc: {center: [0.0, 0.0], angle: -6.283185307179586}}   # full circle, r = 0.1
    - {type: goto, position: [0.75, 0.0, -1.5], speed: 0.2}          # lift away from the table
    - {type: hold, duration: 3.0}
world:
  seed: 2
  initial: {p_ned: [0.0, 0.0, 0.0], yaw: 0.0, q_arm: [0.0, 0.0, 0.0]}
  contact_planes:
    - {point: [1.0, 0.0, -1.0], normal: [0.0, 0.0, -1.0], stiffness: 3000.0, damping: 20.0,
       friction: 0.25, size: [0.6, 0.6], thickness: 0.1}
  disturbances: []
  wind: {mean_ned: [0.0, 0.0, 0.0], gust_std: 0.0}
