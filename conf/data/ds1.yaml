# Expert dataset 1 of the paper's Table I.
defaults:
  - default
  - _self_
name: ds1
datasets: [ds1]
