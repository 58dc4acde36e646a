# @package _global_
# GIWT ablation (SPEC D9): information-gain weight variants x positional embedding on/off.
#   python -m giwt.train -m +experiment=giwt_ablation data=ds1
defaults:
  - override /model: giwt
trainer:
  group: giwt_ablation
hydra:
  sweeper:
    params:
      model.beta: paper,taylor,geometric,none
      model.pos_embedding: true,false
