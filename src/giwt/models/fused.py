"""Early fusion (docs/design.md#models): the team's maps drawn on one canvas, then the CNN.

:func:`fuse_maps` draws the occupied and free cells of node 0 and of every neighbour onto
one map in node 0's goal frame, and :class:`FusedCNNNet` runs the CNN's encoder and mapper
on that map. The rule, exactly:

- The canvas is in node 0's goal frame at the map resolution ``res``, centred on node 0:
  ``S' = S + 2 e`` cells per side, with ``S`` the node maps' size and
  ``e = round((r_com - r_fov) / res)`` (round half away from zero), so that it spans
  ``[-r_com, r_com]`` when the node maps span ``[-r_fov, r_fov]``; at ``r_com = r_fov``
  the canvas is a node map's size and the encoder is the CNN's. ``r_com < r_fov`` crops
  node 0's own map too.
- Axes are the local map's (:mod:`giwt.sensing.localmap`): the column index grows along
  +x (toward the goal), the row index along +y (to the left); canvas pixel ``(R, C)``
  covers ``x = (C - S' // 2) res``, ``y = (R - S' // 2) res``.
- Neighbour j (the source of edge j -> 0) is at ``(dx, dy) = (dist cos(bearing),
  dist sin(bearing))`` [m], computed in float64. Its map is shifted by whole cells,
  ``(round(dy / res), round(dx / res))`` rows and columns, rounding half away from zero
  (``sign(v) floor(|v| + 1/2)``, symmetric in left and right), then cropped to the canvas
  (cells that fall off are dropped, never wrapped). Node 0 is not shifted.
- Cells combine per cell as "occupied wins over free wins over unknown":
  ``occupied = max over nodes of occupied``,
  ``free = max over nodes of free where occupied == 0, else 0``.
  A cell no node covers is unknown (0, 0). On valid local maps (channels exclusive, as
  the rasteriser makes them) a graph without neighbours gives node 0's map unchanged, so
  the model equals the CNN with the same weights there.

The fused model shares maps, not features: there is no per-robot message, so
``encode`` and ``forward_encoded`` (the ROS nodes' shared-feature split,
:mod:`giwt.ros.features`) raise :class:`NoSharedFeaturesError`. The simulator's model
policies call the model on the live star graph (:class:`giwt.planner.policies.ModelTurn`)
and work unchanged, as do training, evaluation and the t-SNE features.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor
from torch_geometric.data import Data

from giwt.models.nets import TurnNet, root_index


#: Why the shared-feature split cannot run an early-fusion model.
class NoSharedFeaturesError(TypeError):
    """A model that fuses maps before its encoder was asked for a per-robot feature."""


_NO_SHARED_FEATURES = (
    "cnn_fused fuses the teammates' local maps before the encoder, so it has no per-robot "
    "feature to share: encode/forward_encoded (the ROS shared-feature split, "
    "giwt.ros.features) cannot run it; call the model on the whole star graph instead "
    "(model(batch), as the simulator's ModelTurn policy does)"
)


def round_half_away(v: Tensor) -> Tensor:
    """Round to the nearest integer, halves away from zero: ``sign(v) floor(|v| + 1/2)``."""
    return torch.sign(v) * torch.floor(v.abs() + 0.5)


def canvas_cells(map_size: int, r_fov: float, r_com: float, map_resolution: float) -> int:
    """Cells per side of the fused canvas: ``S + 2 round((r_com - r_fov) / res)``.

    Raises:
        ValueError: a non-positive size, radius or resolution, or a canvas of no cell.
    """
    if int(map_size) != map_size or map_size < 1:
        raise ValueError(f"map_size={map_size!r}: must be a positive integer")
    for key, value in (("r_fov", r_fov), ("r_com", r_com), ("map_resolution", map_resolution)):
        if not (math.isfinite(float(value)) and float(value) > 0):
            raise ValueError(f"{key}={value!r}: must be a finite value > 0")
    v = (float(r_com) - float(r_fov)) / float(map_resolution)
    extra = int(math.copysign(math.floor(abs(v) + 0.5), v))
    size = int(map_size) + 2 * extra
    if size < 1:
        raise ValueError(
            f"r_com={r_com} is {-extra} cells inside r_fov={r_fov} at {map_resolution} m: "
            f"the canvas of a {map_size}-cell map would have {size} cells"
        )
    return size


def _node_graph(batch: Data, n_nodes: int, device: torch.device) -> Tensor:
    """The graph of every node: ``batch.batch``, or zeros for a single ``Data``."""
    vec = getattr(batch, "batch", None)
    if vec is None:
        return torch.zeros(n_nodes, dtype=torch.long, device=device)
    return vec


def _node_shifts(batch: Data, graph_of: Tensor, roots: Tensor, res: float) -> Tensor:
    """(nodes, 2) whole-cell (row, column) shift of every node map; node 0 of each graph
    is not shifted, neighbour j moves by its edge j -> 0's offset.

    Raises:
        ValueError: edges without ``dist``/``bearing`` (or of another length, or not
            finite), or a batch that is not star graphs j -> 0 with one edge per neighbour.
    """
    n_nodes = graph_of.numel()
    shifts = torch.zeros(n_nodes, 2, dtype=torch.long, device=graph_of.device)
    edge_index = batch.edge_index
    n_edges = int(edge_index.size(1))
    if n_edges == 0:
        if n_nodes != roots.numel():
            raise ValueError(
                f"fuse_maps: {n_nodes - roots.numel()} neighbour node(s) but no edge j -> 0: "
                "a neighbour's offset comes from its edge's dist and bearing"
            )
        return shifts
    dist, bearing = getattr(batch, "dist", None), getattr(batch, "bearing", None)
    missing = [k for k, v in (("dist", dist), ("bearing", bearing)) if v is None]
    if missing:
        raise ValueError(
            f"fuse_maps: the batch has {n_edges} neighbour edge(s) but no "
            f"{' or '.join(missing)}: early fusion places each neighbour's map by the "
            "edge's dist [m] and bearing [rad] in node 0's goal frame (giwt.data.build_graph)"
        )
    if dist.shape != (n_edges,) or bearing.shape != (n_edges,):
        raise ValueError(
            f"fuse_maps: dist {tuple(dist.shape)} and bearing {tuple(bearing.shape)} must "
            f"have one value per edge ({n_edges},)"
        )
    in_range = ((edge_index >= 0) & (edge_index < n_nodes)).all()
    src, dst = edge_index.clamp(0, n_nodes - 1)
    once = torch.ones(n_nodes, dtype=torch.long, device=src.device)
    once[roots] = 0  # every neighbour is the source of exactly one edge, a root of none
    counts = torch.bincount(src, minlength=n_nodes)
    star = in_range & (dst == roots[graph_of[src]]).all() & (counts == once).all()
    d, b = dist.double(), bearing.double()
    finite = torch.isfinite(d).all() & torch.isfinite(b).all()
    if not bool(star & finite):  # one host sync for both checks
        if not bool(finite):
            raise ValueError("fuse_maps: dist and bearing must be finite")
        raise ValueError(
            "fuse_maps: the batch must be star graphs whose every neighbour j has exactly "
            "one edge j -> 0 to the root of its own graph (giwt.data.build_graph)"
        )
    offset = torch.stack([d * torch.sin(b), d * torch.cos(b)], dim=1) / res  # (row=y, col=x)
    # any shift this large is off every canvas; the bound keeps the int64 cast defined
    shifts[src] = round_half_away(offset.clamp(-(2.0**40), 2.0**40)).long()
    return shifts


def fuse_maps(batch: Data, map_resolution: float, canvas_size: int | None = None) -> Tensor:
    """Draw every graph's node maps onto one canvas in node 0's goal frame (module rule).

    Args:
        batch: a PyG ``Batch`` (or one ``Data``) of star graphs in the data stage's format:
            ``x`` (nodes, 2, S, S) occupied/free maps, edges j -> 0 with ``dist`` [m] and
            ``bearing`` [rad] in node 0's goal frame.
        map_resolution: cell size [m] of the maps and of the canvas.
        canvas_size: cells per side S' of the canvas (:func:`canvas_cells`); default S.

    Returns:
        (num_graphs, 2, S', S') fused maps, of ``x``'s dtype and device.

    Raises:
        ValueError: maps that are not (nodes, 2, S, S), or what :func:`_node_shifts` refuses.
    """
    x = batch.x
    if x.dim() != 4 or x.shape[1] != 2 or x.shape[2] != x.shape[3]:
        raise ValueError(
            f"fuse_maps: maps must be (nodes, 2, S, S) occupied/free, got {tuple(x.shape)}"
        )
    n_nodes, _, s, _ = x.shape
    size = s if canvas_size is None else int(canvas_size)
    if size < 1:
        raise ValueError(f"fuse_maps: canvas_size={canvas_size!r} must be >= 1")
    roots = root_index(batch)
    graph_of = _node_graph(batch, n_nodes, x.device)
    if graph_of.numel() != n_nodes:
        raise ValueError(f"fuse_maps: {graph_of.numel()} batch entries for {n_nodes} maps")
    shifts = _node_shifts(batch, graph_of, roots, float(map_resolution))
    # pull: canvas cell (R, C) of node n reads its map at (R - shift_row, C - shift_col)
    # moved from the canvas centre to the map's; out-of-map cells are unknown (0)
    base = torch.arange(size, device=x.device) + (s // 2 - size // 2)
    rows = base[None, :] - shifts[:, :1]  # (nodes, S')
    cols = base[None, :] - shifts[:, 1:]
    rows_in, cols_in = (rows >= 0) & (rows < s), (cols >= 0) & (cols < s)
    rows, cols = rows.clamp(0, s - 1), cols.clamp(0, s - 1)
    drawn = x.gather(2, rows[:, None, :, None].expand(n_nodes, 2, size, s))
    drawn = drawn.gather(3, cols[:, None, None, :].expand(n_nodes, 2, size, size))
    drawn = drawn.masked_fill(~(rows_in[:, None, :, None] & cols_in[:, None, None, :]), 0)
    fused = torch.zeros(roots.numel(), 2, size, size, dtype=x.dtype, device=x.device)
    index = graph_of.view(n_nodes, 1, 1, 1).expand_as(drawn)
    fused.scatter_reduce_(0, index, drawn, reduce="amax", include_self=True)
    fused[:, 1].masked_fill_(fused[:, 0] > 0, 0)  # occupied wins over free
    return fused


class FusedCNNNet(TurnNet):
    """CNN on the early-fused map (:func:`fuse_maps`): the CNN's encoder and mapper on one
    canvas per graph holding every node's occupied and free cells in node 0's frame.

    Args:
        in_channels: channels of each local map; must be 2 (occupied, free).
        map_size: cells per side S of each node's local map (101).
        r_fov: the node maps' half-width [m] (``sensor.r_fov``).
        r_com: the canvas' half-width [m] (``comm.r_com``).
        map_resolution: cell size [m] of the maps and the canvas (``sensor.map_resolution``).
        **kwargs: the other :class:`TurnNet` arguments (encoder widths, F, mapper width).

    The encoder reads ``S' x S'`` maps (:func:`canvas_cells`), ``S`` at ``r_com = r_fov``.
    """

    #: The team shares maps, not encoded features: the ROS nodes' split cannot run it.
    shares_features = False

    def __init__(
        self,
        *,
        in_channels: int,
        map_size: int,
        r_fov: float,
        r_com: float,
        map_resolution: float,
        **kwargs,
    ) -> None:
        if in_channels != 2:
            raise ValueError(f"in_channels={in_channels}: early fusion needs (occupied, free)")
        size = canvas_cells(map_size, r_fov, r_com, map_resolution)
        super().__init__(in_channels=in_channels, map_size=size, **kwargs)
        self.node_map_size = int(map_size)
        self.canvas_size = size
        self.r_fov = float(r_fov)
        self.r_com = float(r_com)
        self.map_resolution = float(map_resolution)

    def fuse(self, batch: Data) -> Tensor:
        """The fused maps ``(num_graphs, 2, S', S')`` of the batch."""
        if batch.x.shape[-1] != self.node_map_size:
            raise ValueError(
                f"expected node maps of {self.node_map_size} cells per side, got "
                f"{tuple(batch.x.shape)}"
            )
        return fuse_maps(batch, self.map_resolution, self.canvas_size)

    def encode(self, batch: Data) -> Tensor:
        """Refused: early fusion has no per-robot feature (module docstring)."""
        raise NoSharedFeaturesError(_NO_SHARED_FEATURES)

    def forward_encoded(self, features: Tensor, batch: Data) -> Tensor:
        """Refused: early fusion has no per-robot feature (module docstring)."""
        raise NoSharedFeaturesError(_NO_SHARED_FEATURES)

    def graph(self, features: Tensor, batch: Data) -> Tensor:
        """No graph layer: the fusion happened before the encoder."""
        return features

    def root_features(self, batch: Data) -> tuple[Tensor, Tensor]:
        """The encoder on each graph's fused map; the graph stage repeats it."""
        encoded = self.encoder(self.fuse(batch))
        return encoded, encoded

    def forward_features(self, batch: Data) -> dict[str, Tensor]:
        """As :meth:`TurnNet.forward_features`, with ``input`` the flattened fused map
        (``2 S'^2`` wide) and ``graph`` repeating ``encoder``.
        """
        fused = self.fuse(batch)
        encoded = self.encoder(fused)
        final = self.mapper.hidden(encoded)
        return {
            "input": fused.float().flatten(1),
            "encoder": encoded,
            "graph": encoded,
            "final": final,
            "logits": self.mapper.lin2(final),
        }

    def extra_repr(self) -> str:
        """The fusion geometry ``repr`` shows."""
        return (
            f"map_size={self.node_map_size}, canvas={self.canvas_size}, r_fov={self.r_fov}, "
            f"r_com={self.r_com}, res={self.map_resolution}"
        )
