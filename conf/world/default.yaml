# docs/design.md#world: a 20 m x 20 m walled map with 10-30 overlapping boxes and/or cylinders.
size: [20.0, 20.0]          # [m]
resolution: 0.05            # [m] occupancy-grid cell
wall_thickness: 0.2         # [m] boundary walls; inner faces lie on the map edges
min_obstacles: 10
max_obstacles: 30
box_min: 0.5                # [m] box side length range
box_max: 3.0
cylinder_min: 0.5           # [m] cylinder size range (diameter or radius, see below)
cylinder_max: 3.0
cylinder_size: diameter     # diameter|radius (docs/design.md#cylinder-size)
mix_box_prob: 0.5           # map C: probability that an obstacle is a box
max_resample: 200           # attempts to place a robot / reachable goal before giving up
