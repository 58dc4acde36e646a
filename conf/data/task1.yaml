# Task I pooled: the three map types together, for the rollout policies
# (docs/design.md#planner-and-rollouts).
defaults:
  - default
  - _self_
name: task1
datasets: ${data.pools.task1}
