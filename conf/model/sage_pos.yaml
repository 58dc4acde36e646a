# GraphSAGE given the neighbour position that GIWT has (docs/design.md#fair-baselines): the
# grid cell embedding added to the features, as GIWT does.
#   python -m giwt.train model=sage_pos data=ds4
defaults:
  - sage
  - _self_
name: sage_pos
position_input: embedding
