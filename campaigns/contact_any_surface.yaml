# Contact on any surface (campaign format: docs/campaign-generators.md).
# Mission 2's tool path, moved onto a random surface and replaced by a random chain of lines
# and arcs, pressed with a random force at a random speed, on a surface of random stiffness,
# damping and friction. Seeds 10000.. are report seeds; tune on seeds below 10000 only.
#
# Surfaces: three in four runs a slope tilted 0-45 deg, one in four a vertical wall, each
# facing any azimuth. The vehicle turns to face the surface (the contact's normal force in
# the arm's plane) and, where the straight way in would cross the surface, crosses above it
# first (vary.surface rules). Paths stay 3 cm inside the 0.6 m x 0.6 m patch.
name: contact_any_surface
description: slopes 0-45 deg and walls facing any azimuth, 0.5-5 N, up to 0.15 m/s, random paths, nominal and model-error plants
base: ../config/missions/mission2.yaml
runs: 150
seed: 10000
rank_by: ee_rms_error_m
keep: worst:5
vary:
  surface:
    tilt_deg: {uniform: [0.0, 45.0]}
    wall_fraction: 0.25                    # these runs are a vertical wall (tilt 90) instead
    azimuth_deg: {uniform: [0.0, 360.0]}   # the direction the surface faces
    offset: 0.0
    stiffness: {loguniform: [1000.0, 20000.0]}   # N/m
    damping: {uniform: [5.0, 50.0]}              # N s/m
    friction: {uniform: [0.0, 0.6]}              # Coulomb
  path:
    segments: {integers: [2, 5]}
    arc_fraction: 0.5
    length: {uniform: [0.04, 0.2]}         # m, lines
    turn_deg: {uniform: [-150.0, 150.0]}   # corner before a line
    radius: {uniform: [0.03, 0.12]}        # m, arcs (tangent to the segment before)
    arc_angle_deg: {uniform: [45.0, 300.0]}
    margin: 0.03                           # m inside the patch
    max_length: 1.5                        # m, the whole path (mission 2's is 1.43 m)
    speed: {uniform: [0.03, 0.15]}         # m/s
    force: {uniform: [0.5, 5.0]}           # N
matrix:
  plant:
    nominal: {plant: ../config/plants/nominal.yaml}
    model_errors: {plant: ../config/plants/model_errors.yaml}
# The targets: success (completed, no guard trip), the tracking figures, the impact peak
# relative to the commanded force, and the guard's promise: the true normal force never more than
# 1 N above the guard's limit, in any run, the failed ones included.
pass:
  - success_rate >= 0.98
  - p95(ee_rms_error_m) <= 0.006
  - p95(contact_force_rms_error_n) <= 0.4
  - p95(contact_impact_ratio) <= 1.5
  - max(contact_force_over_guard_n) <= 1.0
  - p95(settle_max_deviation_m) <= 0.025      # tuning seeds 0-29: p95 21.8 mm
  - p95(hold_max_deviation_m) <= 0.03         # tuning seeds 0-29: p95 21.5 mm
