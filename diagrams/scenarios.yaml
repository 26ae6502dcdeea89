# Dressing scenarios (schema: diagrams/scenarios.py). Each top-level key not starting with
# "_" is a task; they share `_base` through YAML anchors and merge keys (a merge is shallow,
# so nested blocks merge their own anchors).
#
# F_max [N] per garment: measured with `python diagrams/calibrate.py --task <task>` (see
# that module: a capsule is pushed into the settled, pinned garment until an edge reaches
# the tear strain `strain_limit`; F_max is the largest binned sensor force seen before).

_base: &base
  controller: haptic
  seed: 0
  strain_limit: 1.0
  cloth: &cloth
    time_step: 0.01
    substeps: 10
    friction: 0.2
    self_collision: true
  control: &control
    time_step: 0.01
    leading_weight: 40.0
    lookahead: 0.1
    exit_offset: 0.1
    advance_radius: 0.1
    advance_step: 0.01
  timing:
    settle: 2.0
    interpolation: 2.0
    control: 10.0

# A sphere through a cloth tube pinned at both rings; the tube's orientation is uniform on
# the sphere, the path the fixed straight line from before the entry ring to past the exit.
tube:
  <<: *base
  task: tube
  f_max: 40.0
  limb:
    model: sphere
    sensor_spacing: 0.05
  garment:
    generator: tube
    random_orientation: true
  control:
    <<: *control
    straight_path: true
    start_offset: 0.15
    length_scale: 0.4
    linear_speed: 0.2
