# @package _global_
# GIWT ablation (docs/design.md#information-gain-beta, #giwt-self-term): self term x
# information-gain weight x positional embedding, 3 x 5 x 2 = 30 runs on one dataset; choose
# among them on val_acc only.
#   python -m giwt.train -m +experiment=giwt_ablation data=ds4
# A smaller grid replaces a sweep axis on the command line, e.g. 3 x 2 x 1 = 6 runs:
#   python -m giwt.train -m +experiment=giwt_ablation data=ds4 model.beta=paper,learned \
#     model.pos_embedding=true
defaults:
  - override /model: giwt
trainer:
  group: giwt_ablation
hydra:
  sweeper:
    params:
      model.self_term: paper,skip,root
      model.beta: paper,learned,taylor,geometric,none
      model.pos_embedding: true,false
