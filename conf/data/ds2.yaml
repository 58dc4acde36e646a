# Expert dataset 2 of the paper's Table I.
defaults:
  - default
  - _self_
name: ds2
datasets: [ds2]
