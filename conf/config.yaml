# Root config of every giwt stage. Snakemake composes it (giwt.config.compose_cfg) and
# passes only override strings; the apps use @hydra.main on it. Single source of truth.
defaults:
  - _self_
  - paths: default
  - world: default
  - robot: default
  - task: default
  - sensor: default
  - comm: default
  - expert: default
  - data: ds1
  - model: giwt
  - trainer: default
  - logger: mlflow
  - planner: default
  - sim: default
  - ros: default
  - eval: default
  - arena: default
  - fov: default
  - fusion: default
  - report: default
  - profile: quick
  - optional local: default
  - debug: null

# Experiments are appended with +experiment=NAME, so the defaults list has no
# `experiment: null` entry (Hydra refuses + on an existing entry).

# Seeds python, numpy and torch in every stage.
seed: 0

hydra:
  job:
    chdir: false           # never change the working directory (docs/design.md#tool-pitfalls)
  run:
    dir: ${paths.output_dir}/train/${data.name}/${model.name}/seed${seed}
  sweep:
    dir: ${paths.output_dir}/multirun
    subdir: ${hydra.job.override_dirname}
