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
report:
  bootstrap: 200
  table3_maps: 3
fov:
  radii: [1.5, 2.5]
  datasets: [ds4]
  max_epochs: 2
arena:
  maps: 3
