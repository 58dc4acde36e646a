# GIWT with a separate weight for the node itself (self_term root,
# docs/design.md#giwt-self-term), as SAGEConv's lin_root:
# h_0 = sigma(W_r PF(0) + sum over neighbours j of (alpha + beta) W2 PF(j)).
#   python -m giwt.train model=giwt_root data=ds4
defaults:
  - giwt
  - _self_
name: giwt_root
self_term: root
