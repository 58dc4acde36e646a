# Expert dataset 5 of the paper's Table I.
defaults:
  - default
  - _self_
name: ds5
datasets: [ds5]
