# Expert dataset 6 of the paper's Table I.
defaults:
  - default
  - _self_
name: ds6
datasets: [ds6]
