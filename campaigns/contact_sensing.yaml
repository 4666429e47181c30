# Contact on any surface under the sensor suites: the first 30 draws of
# campaigns/contact_any_surface.yaml (the same vary block, the same seeds: draw i is the same
# surface, path and force as there) under mocap, vio, vio without delay compensation, vio without bias
# estimation, and degraded, each on the nominal plant and on the model-error plant
# (config/plants/model_errors.yaml): 30 draws x 5 suites x 2 plants = 300 runs.
# Seeds 10000.. are report seeds; tune on seeds below 10000 only. The table: bench/sensing.py.
name: contact_sensing
description: contact_any_surface's first 30 draws under mocap, vio (delay compensation or bias estimation off) and degraded sensing, nominal and model-error plants
base: ../config/missions/mission2.yaml
runs: 30
seed: 10000
rank_by: ee_rms_error_m
keep: none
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
  sensing:
    mocap: {set: {world.sensors: {preset: mocap}}}
    vio: {controller_overlays: &vio_nav [../config/controller/vio.yaml], set: &vio {world.sensors: {preset: vio}}}
    vio_no_delay_comp: {controller_overlays: *vio_nav, set: {<<: *vio, controller.nav.delay_compensation: false}}
    vio_no_bias_est: {controller_overlays: *vio_nav, set: {<<: *vio, controller.nav.bias_estimation: false}}
    degraded: {controller_overlays: [../config/controller/degraded.yaml], set: {world.sensors: {preset: degraded}}}
  plant:
    nominal: {plant: ../config/plants/nominal.yaml}
    model_errors: {plant: ../config/plants/model_errors.yaml}
