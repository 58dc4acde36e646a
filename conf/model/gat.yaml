# GAT baseline (SPEC 5): same encoder and mapper as GIWT, GATConv with self loops.
defaults:
  - giwt
  - _self_
_target_: giwt.models.nets.GATNet
name: gat
heads: 1                        # attention heads, averaged to keep F
