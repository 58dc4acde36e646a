# Expert dataset 3 of the paper's Table I.
defaults:
  - default
  - _self_
name: ds3
datasets: [ds3]
