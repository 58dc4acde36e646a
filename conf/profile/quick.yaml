# @package _global_
# quick (the default): every table and figure at reduced size, well under an hour on 2 cores.
profile: quick
data:
  scenes: 60
  snapshots_per_scene: 8
  shards: 2
trainer:
  max_epochs: 15
  patience: 4
model:
  encoder_channels: [4, 8, 16]
eval:
  maps_per_task: 60
  shards: 2
