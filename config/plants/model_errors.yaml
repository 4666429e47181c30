# Plant overlay: model errors. The plant flies a vehicle that differs from the one the
# controller believes in (config/vehicle.yaml, the mission's), which is not told about any
# of this: a body 12 % heavier with 15 % more inertia and its CoM 6 mm off, an arm 25 %
# heavier holding an 80 g payload at the tool for the whole flight, and motors 5 % weaker
# and slower (30 ms instead of 20 ms). Use: uam-sitl MISSION --plant config/plants/model_errors.yaml
# Each key below replaces the mission's world: key of the same name (format:
# config/missions/README.md, "Plant overlay"); the mission's other world: keys stay.
world:
  vehicle_errors:
    mass_scale: 1.12                     # body mass (quadrotor without the arm)
    inertia_scale: [1.15, 1.15, 1.15]    # body inertia, per FRD axis
    com_offset_frd: [0.005, -0.004, 0.0] # m, true body CoM relative to the believed one
    arm_mass_scale: 1.25                 # every link's mass
    thrust_scale: [0.95, 0.95, 0.95, 0.95]
    motor_time_constant: 0.03            # s (the vehicle file says 0.02)
  payloads:
    - {t_grasp: 0.0, t_release: null, mass: 0.08, com: [0.0, 0.0, 0.0], inertia: [2.0e-5, 2.0e-5, 2.0e-5]}
