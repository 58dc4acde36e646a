# SLURM workflow profile (snakemake-executor-plugin-slurm):
#   GIWT_SLURM_ACCOUNT=myaccount GIWT_SLURM_PARTITION=gpu \
#     snakemake --workflow-profile profiles/slurm all --config profile=paper
# Account and partition come from those two variables (a job without them is refused before
# any submission, see workflow/slurm/preflight.smk). Per-rule resources: a GPU, 8 CPUs and
# 16 GB per training job at the paper profile (train, fov_train, ablation_train, train_planner,
# train_dagger), one CPU for the rest.
# On a CPU-only cluster, or for the tiny profile, drop the per-rule sizes on the command line:
#   --set-resources train:gpu=0 fov_train:gpu=0
# (a command-line --set-resources replaces this whole block, so every job then gets the
# default-resources below: 1 CPU, 4 GB, 60 minutes, no GPU).
executor: slurm
jobs: 100
latency-wait: 60
rerun-incomplete: true
retries: 1
default-resources:
  runtime: 60
  mem_mb: 4000
  cpus_per_task: 1
  # quoted so that a name like `all` stays a string when Snakemake evaluates resources
  slurm_account: "'$GIWT_SLURM_ACCOUNT'"
  slurm_partition: "'$GIWT_SLURM_PARTITION'"
set-resources:
  expert_shard:
    runtime: 120
    mem_mb: 8000
  train:
    runtime: 240
    mem_mb: 16000
    cpus_per_task: 8
    gpu: 1
  fov_train:
    runtime: 240
    mem_mb: 16000
    cpus_per_task: 8
    gpu: 1
  ablation_train:
    runtime: 240
    mem_mb: 16000
    cpus_per_task: 8
    gpu: 1
  train_planner:
    runtime: 240
    mem_mb: 16000
    cpus_per_task: 8
    gpu: 1
  train_dagger:
    runtime: 240
    mem_mb: 16000
    cpus_per_task: 8
    gpu: 1
  rollout:
    runtime: 180
    mem_mb: 8000
  planner_shard:
    runtime: 180
    mem_mb: 8000
  dagger_round:
    runtime: 180
    mem_mb: 8000
  tsne_features:
    mem_mb: 8000
