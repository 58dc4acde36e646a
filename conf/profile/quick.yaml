# @package _global_
# quick (the default): every table and figure at reduced size on 2 cores, with the power
# issue 10 asks for: 3 training seeds and at least 600 test graphs per dataset. 100 maps x 14
# robot redraws gave 516 (ds5) to 744 (ds1) test graphs on 2026-12-16: each redraw adds 37
# (ds5) to 53 (ds1) test graphs, so 17 redraws give about 630 and more. Cut to fit the time
# (issue 10): the FOV sweep runs one seed and
# three models, the GIWT ablation 6 of its 30 cells, and the planner-key-point / DAgger rows
# of Table II cover CNN and the val-chosen GIWT.
profile: quick
data:
  scenes: 100
  snapshots_per_scene: 17
  shards: 2
trainer:
  max_epochs: 10
  patience: 3          # validation accuracy peaks within 2-5 epochs at these sizes
  seeds: [0, 1, 2]
model:
  encoder_channels: [4, 8, 16]
eval:
  # The paper's 500 maps per task. Task I scores one robot a map: at 60 maps its paired APL
  # intervals spanned hundreds of percent (2026-12-17). Task II's gap-closed intervals were
  # +-19 points at 60 maps and +-5 at 500 (2026-12-18), enough to place the 75 % target.
  maps_per_task: {I: 500, II: 500}
  shards: 2
  policies: [left, right, random, cnn, sage, gat, giwt, giwt_best, cnn_planner,
             giwt_best_planner, giwt_best_dagger, astar]
report:
  ablation:
    grid:
      self_term: [paper, skip, root]
      beta: [paper, learned]
      pos_embedding: [true]
fov:
  models: [cnn, giwt, giwt_best]
  seeds: [0]
