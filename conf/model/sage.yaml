# SAGE baseline (docs/design.md#models): same encoder and mapper as GIWT, SAGEConv with its
# root weight.
defaults:
  - shared/turnnet@_here_
  - _self_
_target_: giwt.models.nets.SAGENet
name: sage
aggr: mean                      # SAGEConv neighbour aggregation
act: elu                        # sigma after the graph layer, as GIWT's
position_input: none             # none (as published) | embedding: the grid cell embedding GIWT has, added to the features
