# SLURM workflow profile (snakemake-executor-plugin-slurm):
#   snakemake --workflow-profile profiles/slurm all --config profile=paper
# Per-rule resources: GPUs for training at the paper profile, CPUs for the rest. Set your
# account/partition with --default-resources slurm_account=... slurm_partition=...
executor: slurm
jobs: 100
latency-wait: 60
rerun-incomplete: true
retries: 1
default-resources:
  runtime: 60
  mem_mb: 4000
  cpus_per_task: 1
set-resources:
  expert_shard:
    runtime: 120
    mem_mb: 8000
  train:
    runtime: 240
    mem_mb: 16000
    cpus_per_task: 8
    slurm_extra: "'--gres=gpu:1'"
  fov_train:
    runtime: 240
    mem_mb: 16000
    cpus_per_task: 8
    slurm_extra: "'--gres=gpu:1'"
  rollout:
    runtime: 180
    mem_mb: 8000
  tsne_features:
    mem_mb: 8000
