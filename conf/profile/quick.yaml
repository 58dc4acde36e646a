# @package _global_
# quick (the default): a newcomer's first run, every table and figure in about half an hour
# on 2 cores, at reduced power. Its cuts against `study`: one training seed (Table I's
# intervals then cover the test graphs only, not the spread between seeds), 60 maps x 6 robot
# redraws a dataset (about a fifth of study's graphs), 8 epochs at most, 50 evaluation maps
# per task (study: 500), one seed per ablation cell, the planner's own key points from 4
# exploration episodes a Task I map and 1 a Task II map (study: 12 and 2), the FOV sweep at
# three radii and two models, and 5 arena maps. The verdicts are printed from these
# intervals, so they claim only what this power shows; the reported numbers come from `study`.
profile: quick
data:
  scenes: 60
  snapshots_per_scene: 6
  shards: 1
  planner_episodes: {I: 4, II: 1}
trainer:
  max_epochs: 8
  patience: 3
  seeds: [0]
model:
  encoder_channels: [4, 8, 16]
eval:
  maps_per_task: {I: 50, II: 50}
  shards: 1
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
  models: [cnn, giwt_best]
  seeds: [0]
arena:
  maps: 5
fusion:
  baselines:
    datasets: [ds1, ds4]   # one dataset a task: the fusion target's 20-minute budget
