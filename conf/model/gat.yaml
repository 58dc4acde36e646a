# GAT baseline (docs/design.md#models): same encoder and mapper as GIWT, GATConv with self loops.
defaults:
  - shared/turnnet@_here_
  - _self_
_target_: giwt.models.nets.GATNet
name: gat
heads: 1                        # attention heads, averaged to keep F
act: elu                        # sigma after the graph layer, as GIWT's
negative_slope: 0.2             # LeakyReLU of the attention
attn_dropout: 0.0               # dropout of the attention coefficients
position_input: none             # none (as published) | embedding: the grid cell embedding GIWT has, as edge attributes
