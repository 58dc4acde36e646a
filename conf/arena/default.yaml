# Table IV (docs/design.md#experiments-and-outputs): a simulated analogue of the paper's
# physical test. Five robots cross an 8 m x 10 m arena on 10 random maps, each robot with
# the 2.5 m lidar of sensor.r_fov. Built by giwt.sim.arena: `scene` is merged over the root
# config for the arena's scenes and rollouts, so world.size and robot.count come from here,
# never from code defaults.
maps: 10
# Scene seed of arena map k: seed + k. Expert data use data.seed + 1e6 * dataset + k
# (1.1e6..6.1e6 + k) and evaluation maps eval.seed + 1e6 * task + k (9.01e8.. + k): disjoint.
seed: 950000000
policies: [left, right, random, cnn, giwt, giwt_best]   # Table IV columns, in order
scene:
  world:
    # x is the traversal axis of the Task II generator (column at task.column_x, goals at
    # task.goal_x), so the robots stand side by side across the 8 m and cross the 10 m,
    # as the paper's robots 1-5 cross its field.
    size: [10.0, 8.0]        # [m]
    # The training maps' density: 10-30 obstacles on 20 m x 20 m = 400 m^2, scaled by area
    # to 80 m^2 (x 0.2) gives 2-6.
    min_obstacles: 2
    max_obstacles: 6
  robot:
    count: 5
  task:
    column_x: 1.0            # [m] start column, 1 m in from the near edge (as Task II)
    goal_x: 9.0              # [m] goals 1 m in from the far edge (world.size[0] - 1 m)
