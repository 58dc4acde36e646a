# @package _global_
# Debug: one epoch on the CPU, MLflow off.
trainer:
  max_epochs: 1
  device: cpu
logger:
  enabled: false
