# Hydra multiruns on a SLURM cluster through submitit:
#   python -m giwt.train -m hydra/launcher=slurm profile=paper model=cnn,sage,gat,giwt data=ds1,ds4
defaults:
  - submitit_slurm
timeout_min: 120
cpus_per_task: 4
gpus_per_node: 1
tasks_per_node: 1
mem_gb: 16
nodes: 1
partition: null            # set your partition, e.g. hydra.launcher.partition=gpu
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
