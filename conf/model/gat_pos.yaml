# GAT given the neighbour position that GIWT has (docs/design.md#fair-baselines): the grid
# cell embedding as GATConv's edge attributes (edge_dim).
#   python -m giwt.train model=gat_pos data=ds4
defaults:
  - gat
  - _self_
name: gat_pos
position_input: embedding
