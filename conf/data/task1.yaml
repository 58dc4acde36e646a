# Task I pooled: the three map types together, for the rollout policies (SPEC 6).
defaults:
  - default
  - _self_
name: task1
datasets: ${data.pools.task1}
