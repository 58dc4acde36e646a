# @package _global_
# Smallest sensible run for a smoke test of the whole DAG or one training.
#   snakemake -j2 all --config profile=tiny overrides='[+experiment=smoke]'
defaults:
  - override /profile: tiny
trainer:
  max_epochs: 1
