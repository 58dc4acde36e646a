# Expert dataset 4 of the paper's Table I.
defaults:
  - default
  - _self_
name: ds4
datasets: [ds4]
