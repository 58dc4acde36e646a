# @package _global_
# paper: the paper's sizes (500 evaluation maps per task, several seeds); GPU or cluster.
profile: paper
data:
  scenes: 500
  snapshots_per_scene: 10
  shards: 16
trainer:
  max_epochs: 60
  patience: 10
  seeds: [0, 1, 2]
  device: auto
  cuda_batch_size: 256     # larger batches keep a GPU busy; the CPU keeps data.batch_size
model:
  encoder_channels: [16, 32, 64]
eval:
  maps_per_task: 500
  shards: 20
report:
  ablation:
    seeds: [0, 1, 2]       # the full 30-cell grid, 3 seeds: the choice of giwt_best averages them
fov:
  seeds: [0, 1, 2]
fusion:
  rcom:
    max_epochs: ${trainer.max_epochs}  # the sweep's epoch cut (conf/fusion) is for 2 cores
