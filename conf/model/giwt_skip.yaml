# GIWT with a residual of the node's own feature (SPEC D11 skip): h_0 + W_s f_0.
#   python -m giwt.train model=giwt_skip data=ds4
defaults:
  - giwt
  - _self_
name: giwt_skip
self_term: skip
