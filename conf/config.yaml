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
  - eval: default
  - fov: default
  - report: default
  - profile: quick
  - experiment: null
  - optional local: default
  - debug: null

# Seeds python, numpy and torch in every stage (STYLE 10).
seed: 0

hydra:
  job:
    chdir: false           # SPEC 10: never change the working directory
  run:
    dir: ${paths.output_dir}/train/${data.name}/${model.name}/seed${seed}
  sweep:
    dir: ${paths.output_dir}/multirun
    subdir: ${hydra.job.override_dirname}
