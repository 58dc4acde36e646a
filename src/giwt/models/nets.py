"""The four turn-direction networks (docs/design.md#models): CNN, GraphSAGE, GAT and GIWT.

Each network reads a PyG ``Batch`` (or one ``Data``) of star graphs in the data stage's
sample format (node 0 of every graph is the deciding robot, edges j -> 0, ``x`` uint8
maps, ``cell`` per node, ``dist`` [m] per edge) and returns the logits (num_graphs, 2)
of node 0 of each graph: column 0 = left, column 1 = right.
"""

from __future__ import annotations

import abc
from collections.abc import Sequence

import torch
from torch import Tensor, nn
from torch_geometric.data import Data
from torch_geometric.nn import GATConv, SAGEConv
from torch_geometric.nn.resolver import activation_resolver

from giwt.config.base import GRID_CELLS
from giwt.model_options import POSITION_INPUTS
from giwt.models.encoder import MiniVGG
from giwt.models.giwt_conv import GIWTConv
from giwt.models.mapper import DirectionMapper


def root_index(batch: Data) -> Tensor:
    """Index of node 0 (the deciding robot) of every graph: ``batch.ptr[:-1]``.

    A single ``Data`` (no ``ptr``) is one graph whose root is node 0.
    """
    ptr = getattr(batch, "ptr", None)
    if ptr is None:
        return torch.zeros(1, dtype=torch.long, device=batch.x.device)
    return ptr[:-1]


class TurnNet(nn.Module, abc.ABC):
    """Encoder, graph layer and direction mapper; subclasses define the graph layer.

    Args:
        in_channels: channels of each local map (2).
        map_size: cells per side of a local map (101).
        encoder_channels: widths of the three mini-VGG blocks.
        feature_dim: size F of the encoded and fused features (128).
        mapper_hidden: width of the mapper's middle layer (16).
    """

    def __init__(
        self,
        in_channels: int,
        map_size: int,
        encoder_channels: Sequence[int],
        feature_dim: int,
        mapper_hidden: int,
    ) -> None:
        super().__init__()
        self.feature_dim = feature_dim
        self.encoder = MiniVGG(in_channels, map_size, encoder_channels, feature_dim)
        self.mapper = DirectionMapper(feature_dim, mapper_hidden)

    def encode(self, batch: Data) -> Tensor:
        """Encoded features ``(nodes, F)`` of every node: the message a robot shares.

        All nodes of the batch go through the encoder in one call; the uint8 maps are
        converted there, once, to the compute dtype.
        """
        return self.encoder(batch.x)

    @abc.abstractmethod
    def graph(self, features: Tensor, batch: Data) -> Tensor:
        """The graph layer on the encoded features of every node, ``(nodes, F)``."""

    def root_features(self, batch: Data) -> tuple[Tensor, Tensor]:
        """Encoder and graph-layer outputs of node 0 of each graph, ``(num_graphs, F)``."""
        roots = root_index(batch)
        features = self.encode(batch)
        return features[roots], self.graph(features, batch)[roots]

    def forward_encoded(self, features: Tensor, batch: Data) -> Tensor:
        """Logits from already encoded node features (the planner's shared messages)."""
        return self.mapper(self.graph(features, batch)[root_index(batch)])

    def forward(self, batch: Data) -> Tensor:
        """Logits ``(num_graphs, 2)`` of (left, right) for node 0 of each graph."""
        return self.mapper(self.root_features(batch)[1])

    def forward_features(self, batch: Data) -> dict[str, Tensor]:
        """Node-0 features at every stage, for the t-SNE figure.

        See docs/design.md#experiments-and-outputs.

        Returns:
            ``input`` (flattened map), ``encoder``, ``graph`` (the graph layer's output;
            the CNN has none and repeats ``encoder``), ``final`` (the mapper's hidden
            layer) and ``logits``, each with one row per graph.
        """
        encoded, fused = self.root_features(batch)
        final = self.mapper.hidden(fused)
        return {
            "input": batch.x[root_index(batch)].float().flatten(1),
            "encoder": encoded,
            "graph": fused,
            "final": final,
            "logits": self.mapper.lin2(final),
        }


class CNNNet(TurnNet):
    """CNN baseline: the encoder on node 0 only, then the mapper; neighbours are ignored.

    Args: as :class:`TurnNet`.
    """

    def graph(self, features: Tensor, batch: Data) -> Tensor:
        """No graph layer: the encoded features pass through unchanged."""
        return features

    def root_features(self, batch: Data) -> tuple[Tensor, Tensor]:
        """Encode node 0 of each graph only (the other nodes would be thrown away)."""
        encoded = self.encoder(batch.x[root_index(batch)])
        return encoded, encoded


def cell_embedding(position_input: str, feature_dim: int) -> nn.Embedding | None:
    """The learnable embedding of the 49 grid cells for ``position_input=embedding``, as
    GIWT's (docs/design.md#models), or None for ``none`` (the baselines as published).
    """
    if position_input not in POSITION_INPUTS:
        raise ValueError(f"position_input={position_input!r}: must be one of {POSITION_INPUTS}")
    if position_input == "none":
        return None
    emb = nn.Embedding(GRID_CELLS * GRID_CELLS, feature_dim)
    nn.init.normal_(emb.weight, std=feature_dim**-0.5)
    return emb


class SAGENet(TurnNet):
    """GraphSAGE baseline: ``SAGEConv`` (F -> F, with its root weight) then the mapper.

    Args:
        aggr: neighbour aggregation of ``SAGEConv`` (``mean``).
        act: non-linearity after the graph layer (``elu``, as GIWT's sigma).
        position_input: ``none`` (as published) or ``embedding``: the embedding of each
            node's grid cell added to its features before the layer, as GIWT adds it.
        **kwargs: the :class:`TurnNet` arguments.
    """

    def __init__(
        self, *, aggr: str = "mean", act: str = "elu", position_input: str = "none", **kwargs
    ) -> None:
        super().__init__(**kwargs)
        self.conv = SAGEConv(self.feature_dim, self.feature_dim, aggr=aggr, root_weight=True)
        self.act = activation_resolver(act)
        self.pos_emb = cell_embedding(position_input, self.feature_dim)

    def graph(self, features: Tensor, batch: Data) -> Tensor:
        """``act(SAGEConv(f))``, with ``f + PE(cell)`` where positions are input."""
        if self.pos_emb is not None:
            features = features + self.pos_emb(batch.cell)
        return self.act(self.conv(features, batch.edge_index))


class GATNet(TurnNet):
    """GAT baseline: ``GATConv`` (F -> F, self loops added) then the mapper.

    Args:
        heads: attention heads, averaged (``concat=False``) so the output stays F wide.
        attn_dropout: dropout of the attention coefficients.
        negative_slope: LeakyReLU slope of the attention.
        act: non-linearity after the graph layer (``elu``, as GIWT's sigma).
        position_input: ``none`` (as published) or ``embedding``: each edge j -> i carries
            the embedding of j's grid cell as its attribute (``edge_dim``), a self loop
            that of the node's own cell.
        **kwargs: the :class:`TurnNet` arguments.
    """

    def __init__(
        self,
        *,
        heads: int = 1,
        attn_dropout: float = 0.0,
        negative_slope: float = 0.2,
        act: str = "elu",
        position_input: str = "none",
        **kwargs,
    ) -> None:
        super().__init__(**kwargs)
        self.pos_emb = cell_embedding(position_input, self.feature_dim)
        self.conv = GATConv(
            self.feature_dim,
            self.feature_dim,
            heads=heads,
            concat=False,
            negative_slope=negative_slope,
            dropout=attn_dropout,
            add_self_loops=self.pos_emb is None,
            edge_dim=None if self.pos_emb is None else self.feature_dim,
        )
        self.act = activation_resolver(act)

    def graph(self, features: Tensor, batch: Data) -> Tensor:
        """``act(GATConv(f))``; with positions, on edges and self loops carrying PE(cell)."""
        if self.pos_emb is None:
            return self.act(self.conv(features, batch.edge_index))
        nodes = torch.arange(features.size(0), device=features.device)
        edge_index = torch.cat([batch.edge_index, torch.stack([nodes, nodes])], dim=1)
        edge_attr = self.pos_emb(batch.cell[edge_index[0]])
        return self.act(self.conv(features, edge_index, edge_attr))


class GIWTNet(TurnNet):
    """GIWT: :class:`~giwt.models.giwt_conv.GIWTConv` on the encoded features, then the mapper.

    Args:
        r_fov: perception radius R_FOV [m] of the information gain weight.
        beta: information gain variant, ``paper|taylor|geometric|none``
            (docs/design.md#information-gain-beta) or ``learned`` (the paper's times a
            learnable scalar, docs/design.md#giwt-self-term).
        pos_embedding: learnable embedding of the 7 x 7 cell index (ablation: false).
        self_term: how node 0 keeps its own view, ``paper|skip|root``
            (docs/design.md#giwt-self-term).
        attn_dropout: dropout of the attention coefficients.
        negative_slope: LeakyReLU slope of the attention.
        act: the layer's sigma (``elu``).
        **kwargs: the :class:`TurnNet` arguments.
    """

    def __init__(
        self,
        *,
        r_fov: float,
        beta: str = "paper",
        pos_embedding: bool = True,
        self_term: str = "paper",
        attn_dropout: float = 0.0,
        negative_slope: float = 0.2,
        act: str = "elu",
        **kwargs,
    ) -> None:
        super().__init__(**kwargs)
        self.conv = GIWTConv(
            self.feature_dim,
            self.feature_dim,
            r_fov=r_fov,
            beta=beta,
            pos_embedding=pos_embedding,
            self_term=self_term,
            negative_slope=negative_slope,
            dropout=attn_dropout,
            act=act,
        )

    def graph(self, features: Tensor, batch: Data) -> Tensor:
        """``GIWTConv(f, edge_index, cell, dist)``."""
        return self.conv(
            features,
            batch.edge_index,
            cell=getattr(batch, "cell", None),
            dist=getattr(batch, "dist", None),
        )
