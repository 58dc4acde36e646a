# GIWT with a residual of the node's own feature (self_term skip,
# docs/design.md#giwt-self-term): h_0 + W_s f_0.
#   python -m giwt.train model=giwt_skip data=ds4
defaults:
  - giwt
  - _self_
name: giwt_skip
self_term: skip
