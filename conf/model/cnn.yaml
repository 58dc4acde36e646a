# CNN baseline (docs/design.md#models): same encoder and mapper as GIWT, node 0 only.
defaults:
  - shared/turnnet@_here_
  - _self_
_target_: giwt.models.nets.CNNNet
name: cnn
