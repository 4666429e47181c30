# uam-fc default vehicle: an F450-class quadrotor (X layout, PX4 motor order) carrying a
# 3-DOF serial arm underneath. SI units: kg, m, s, rad, N. Frames: body FRD at the
# vehicle CoM (quadrotor without the arm); arm in Craig's modified DH convention.
vehicle:
  name: f450-arm3
  mass: 1.5                          # kg, quadrotor without the arm
  inertia: [0.029, 0.029, 0.055]     # kg m^2 about its CoM in FRD: 3 (diagonal) or 3x3
  rotors:                            # PX4 quad X order; thrust along -z FRD
    - {position: [0.159, 0.159, 0.0], spin: ccw}     # 1 front right
    - {position: [-0.159, -0.159, 0.0], spin: ccw}   # 2 rear left
    - {position: [0.159, -0.159, 0.0], spin: cw}     # 3 front left
    - {position: [-0.159, 0.159, 0.0], spin: cw}     # 4 rear right
  motor:
    thrust_coefficient: 8.5e-6       # N / (rad/s)^2: thrust = k * speed^2
    torque_coefficient: 0.016        # m: rotor drag torque = k * thrust
    min_speed: 0.0                   # rad/s at command 0
    max_speed: 1100.0                # rad/s at command 1 (10.3 N per rotor)
    time_constant: 0.02              # s, first-order motor response
arm:
  mount_position: [0.0, 0.0, 0.08]   # origin of arm frame 0 in FRD, relative to vehicle CoM, m
  mount_rpy: [0.0, 0.0, 0.0]         # orientation of frame 0 in the body frame, rad (roll, pitch, yaw)
  joints:                            # Craig modified DH, one row per joint i = 1..3
    # joint 1: yaw about the body's down axis; q1 = 0 points the arm forward
    - {alpha: 0.0, a: 0.0, d: 0.03, theta_offset: 0.0, limits: [-3.14, 3.14]}
    # joint 2: shoulder pitch; q2 = 0 hangs link 2 straight down, q2 < 0 swings it forward
    - {alpha: 1.5707963267948966, a: 0.0, d: 0.0, theta_offset: 1.5707963267948966, limits: [-2.6, 1.2]}
    # joint 3: elbow pitch, parallel to joint 2; q3 = 0 is a straight arm
    - {alpha: 0.0, a: 0.15, d: 0.0, theta_offset: 0.0, limits: [-2.6, 2.6]}
  links:                             # link i: mass kg, CoM in frame i (m), inertia about its CoM in frame i
    - {mass: 0.12, com: [0.0, 0.0, 0.0], inertia: [4.0e-5, 4.0e-5, 3.0e-5, 0.0, 0.0, 0.0]}
    - {mass: 0.13, com: [0.075, 0.0, 0.0], inertia: [1.5e-5, 2.6e-4, 2.6e-4, 0.0, 0.0, 0.0]}
    - {mass: 0.10, com: [0.08, 0.0, 0.0], inertia: [1.0e-5, 2.1e-4, 2.1e-4, 0.0, 0.0, 0.0]}
  tool: [0.15, 0.0, 0.0]             # end-effector point in frame 3, m
  wrist:                             # wrist force/torque sensor and the tool beyond it, frame 3
    sensor_position: [0.10, 0.0, 0.0]    # m, sensor origin (its axes are frame 3's)
    tool_mass: 0.04                      # kg, part of links[2].mass (changes no dynamics)
    tool_com: [0.125, 0.0, 0.0]          # m
    tool_inertia: [2.0e-6, 4.0e-6, 4.0e-6, 0.0, 0.0, 0.0]  # kg m^2 about its CoM: xx yy zz xy xz yz
servos:                              # joint position servos (Dynamixel XM430 class)
  kp: 12.0                           # N m / rad
  kd: 0.4                            # N m s / rad
  max_torque: 3.0                    # N m
  max_speed: 5.0                     # rad/s
  armature: 2.0e-4                   # kg m^2, rotor inertia reflected to the joint
  damping: 0.01                      # N m s / rad, joint viscous friction
gravity: 9.81                        # m/s^2
