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
