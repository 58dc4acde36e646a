"""Models stage (docs/design.md#models): encoder, mapper, the CNN / SAGE / GAT / GIWT networks
and the early-fusion CNN.

``build_model(name, **overrides)`` builds a network from ``conf/model/<name>.yaml``;
every network maps a PyG batch of star graphs to the (left, right) logits of node 0.
"""

from giwt.models.build import build_model, build_model_from_cfg, model_cfg, model_names
from giwt.models.encoder import MiniVGG
from giwt.models.fused import FusedCNNNet, fuse_maps
from giwt.models.giwt_conv import GIWTConv
from giwt.models.info_gain import VARIANTS, info_gain_weight
from giwt.models.mapper import DirectionMapper
from giwt.models.nets import CNNNet, GATNet, GIWTNet, SAGENet, TurnNet, root_index
from giwt.models.synthetic_graphs import grid_cell, random_graph, star_graph

__all__ = [
    "CNNNet",
    "DirectionMapper",
    "FusedCNNNet",
    "GATNet",
    "GIWTConv",
    "GIWTNet",
    "MiniVGG",
    "SAGENet",
    "TurnNet",
    "VARIANTS",
    "build_model",
    "build_model_from_cfg",
    "fuse_maps",
    "grid_cell",
    "info_gain_weight",
    "model_cfg",
    "model_names",
    "random_graph",
    "root_index",
    "star_graph",
]
