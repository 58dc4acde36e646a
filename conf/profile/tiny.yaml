# @package _global_
# tiny: the whole DAG in a few minutes, for the tests and CI.
profile: tiny
data:
  scenes: 10
  snapshots_per_scene: 3
  shards: 1
trainer:
  max_epochs: 2
  patience: 1
model:
  encoder_channels: [4, 8, 8]
eval:
  maps_per_task: 3
  shards: 1
  # GraphSAGE and GAT stay in Table I; their rollouts (and task pools) are the same rules
  # as CNN's and GIWT's, so tiny leaves them out to keep CI short (issue 11)
  policies: [left, right, random, cnn, giwt, giwt_best, giwt_best_planner, giwt_best_dagger,
             astar]
report:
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
