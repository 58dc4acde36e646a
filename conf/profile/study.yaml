# @package _global_
# study: the power the reported results need, on 2 cores: 3 training seeds, at least 600 test
# graphs per dataset (100 maps x 17 robot redraws; each redraw adds about 40-50 test graphs a
# dataset), the paper's 500 evaluation maps per task, the 6-cell GIWT ablation (self term x
# beta, embedding on), and the FOV sweep of every Table I model at 3 seeds on three radii
# (the default's 1.0, 2.0 cut: the sweep trains every model at every radius); the
# planner-key-point and DAgger rows of Table II cover CNN and the val-chosen GIWT. The fusion
# target's fair baselines (GraphSAGE and GAT with the neighbour position, the early-fusion CNN)
# train on one dataset a task, as at quick, to fit its 100-minute budget on 2 cores.
profile: study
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
  # the paper's 500 maps per task: Task I scores one robot a map, and at 60 maps its paired
  # APL intervals span hundreds of percent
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
  radii: [1.5, 2.5, 3.0]
  models: [cnn, sage, gat, giwt, giwt_best]
  seeds: [0, 1, 2]
fusion:
  baselines:
    datasets: [ds1, ds4]   # one dataset a task (the fusion target's budget)
