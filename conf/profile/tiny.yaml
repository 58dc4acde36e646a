# @package _global_
# tiny: the whole DAG in a few minutes, for the tests and CI.
profile: tiny
data:
  scenes: 10
  snapshots_per_scene: 3
  shards: 1
  planner_episodes: {I: 2, II: 1}   # the planner's exploration episodes a map (default 12 and 2)
trainer:
  max_epochs: 2
  patience: 1
model:
  encoder_channels: [4, 8, 8]
eval:
  maps_per_task: 3
  shards: 1
  # the learned policies of report.models, their planner-key-point and DAgger rows, fixed turns
  policies: [left, right, random, cnn, giwt, giwt_best, giwt_best_planner, giwt_best_dagger,
             astar]
report:
  # Table I rows: CNN and the two GIWT rows. GraphSAGE and GAT train by the same rules (and
  # in the unit tests); tiny leaves them out because every job costs its start-up, and the
  # test suite runs this DAG end to end. The other profiles keep all five.
  models: [cnn, giwt, giwt_best]
  bootstrap: 200
  table3_maps: 3
  ablation:
    grid:
      self_term: [paper, root]
      beta: [learned]
      pos_embedding: [true]
fov:
  radii: [1.5, 2.5]
  datasets: [ds4]
  models: [cnn, giwt_best]   # CNN and the val-chosen GIWT exercise both kinds of fov job
  max_epochs: 2
arena:
  maps: 3
fusion:
  cylinders:
    datasets: [ds5]
  leave_rule:
    policies: [left]
  baselines:
    models: [cnn_fused, gat_pos]
    datasets: [ds4]
  split_protocol:
    datasets: [ds4]
    models: [cnn, giwt_best]
  rcom:
    radii: [2.5, 5.0]
    pools: [task2]
    max_epochs: 2
