"""The GIWT message-passing layer and its self-term variants (docs/design.md#giwt-self-term)."""

from __future__ import annotations

from typing import Optional, Tuple, Union

import torch
import torch.nn.functional as F
from torch import Tensor
from torch.nn import Embedding, Parameter
from torch_geometric.nn.conv import MessagePassing
from torch_geometric.nn.dense.linear import Linear
from torch_geometric.nn.inits import glorot, zeros
from torch_geometric.nn.resolver import activation_resolver
from torch_geometric.typing import Adj, OptTensor
from torch_geometric.utils import add_self_loops, remove_self_loops, softmax

from giwt.model_options import GIWT_BETAS, SELF_TERMS
from giwt.models.info_gain import info_gain_weight


class GIWTConv(MessagePassing):
    r"""The graph attention with information gain weight operator from the
    `"Efficient Collaborative Navigation via Perception Fusion for Multi-Robots in
    Unknown Environments" <https://arxiv.org/abs/2411.01274>`_ paper (the arXiv
    link is our best identification of the paper; the title is the reference).

    Each node carries an encoded local map :math:`f_i` and the index :math:`P(i)`
    of its cell in the 7 x 7 grid over the deciding robot's field of view. The
    positional feature adds a learnable positional embedding to the projected map
    feature:

    .. math::
        PF(i) = \mathbf{W} f_i + PE(P(i)).

    The attention over the node itself and its neighbours is

    .. math::
        \alpha(i,j) = \frac{\exp\left(\mathrm{LeakyReLU}\left(\mathbf{a}^{\top}
        [PF(i) \, \Vert \, PF(j)]\right)\right)}{\sum_{k \in \{i\} \cup
        \mathcal{N}(i)} \exp\left(\mathrm{LeakyReLU}\left(\mathbf{a}^{\top}
        [PF(i) \, \Vert \, PF(k)]\right)\right)},

    the information gain weight of a neighbour at distance :math:`r_{ij}`, with
    :math:`q = r_{ij} / R_{FOV}` (:obj:`beta="paper"`; see
    :func:`giwt.models.info_gain_weight` for the other variants), is

    .. math::
        \beta(i,j) = 1 - \frac{2 \arccos(q)}{\pi} + \frac{2 q \sqrt{1 - q^2}}{\pi},
        \qquad \beta(i,i) = 0,

    and the output aggregates the positional features with both weights. How node
    :math:`i`'s own feature enters is :obj:`self_term` (docs/design.md#giwt-self-term). With
    :obj:`"paper"` (the literal equations, "GIWT (as published)"):

    .. math::
        h_i = \sigma\left(\sum_{k \in \{i\} \cup \mathcal{N}(i)}
        \left(\alpha(i,k) + \beta(i,k)\right) \mathbf{W}_2 PF(k) + \mathbf{b}\right),

    where :math:`\sigma` is ELU by default. Since :math:`\beta(i,i) = 0` while every
    neighbour gets :math:`\alpha + \beta`, node :math:`i` keeps at most
    :math:`1 / (1 + \sum_j \beta(i,j))` of its own term. :obj:`"skip"` adds a learned
    linear map of the node's own input feature to that output (a residual, outside
    :math:`\sigma`, so the node's own view reaches the mapper whatever weight its
    neighbours get):

    .. math::
        h_i^{\mathrm{skip}} = h_i + \mathbf{W}_s f_i.

    :obj:`"root"` gives the node itself a separate weight, as ``SAGEConv``'s
    ``lin_root``, and aggregates only the neighbours with :math:`\mathbf{W}_2`:

    .. math::
        h_i^{\mathrm{root}} = \sigma\left(\mathbf{W}_r PF(i) + \sum_{j \in
        \mathcal{N}(i)} \left(\alpha(i,j) + \beta(i,j)\right) \mathbf{W}_2 PF(j)
        + \mathbf{b}\right),

    with :math:`\alpha` still normalised over :math:`\{i\} \cup \mathcal{N}(i)`: the
    self score :math:`\alpha(i,i)` no longer carries a message but lets the node
    discount its neighbours (an attention sink), and the attention is the same as in
    :obj:`"paper"`. :obj:`beta="learned"` scales the paper's weight (:math:`q = r_{ij} /
    R_{FOV}`) by a learnable scalar :math:`s`, initialised at 1:
    :math:`\beta_s(i,j) = s \, \beta(i,j)`.

    Self loops are added inside the layer (existing ones are removed first), so
    :math:`\beta(i,i) = 0` holds exactly. The extra weights of :obj:`"skip"`,
    :obj:`"root"` and :obj:`"learned"` exist only in those variants, so the default
    layer has the parameters, initial values and outputs of the literal equations.

    Args:
        in_channels (int): Size F of each input feature :math:`f_i`.
        out_channels (int): Size of :math:`PF(i)` and of each output :math:`h_i`.
        r_fov (float, optional): Perception radius :math:`R_{FOV}` [m] that scales
            the distances in :math:`\beta`. (default: :obj:`2.5`)
        beta (str, optional): Information gain variant, one of :obj:`"paper"`,
            :obj:`"taylor"`, :obj:`"geometric"` or :obj:`"none"`
            (docs/design.md#information-gain-beta; with :obj:`"none"` the layer is plain
            positional attention), or :obj:`"learned"`, the paper's formula times a
            learnable scalar (docs/design.md#giwt-self-term). (default: :obj:`"paper"`)
        pos_embedding (bool, optional): If set to :obj:`False`, the layer uses
            :math:`PF(i) = \mathbf{W} f_i` (an ablation). (default: :obj:`True`)
        self_term (str, optional): How node :math:`i`'s own feature enters
            :math:`h_i` (docs/design.md#giwt-self-term): :obj:`"paper"` (the literal equations),
            :obj:`"skip"` (plus :math:`\mathbf{W}_s f_i`) or :obj:`"root"` (a
            separate weight :math:`\mathbf{W}_r`). (default: :obj:`"paper"`)
        num_cells (int, optional): Number of grid cells embedded by :math:`PE`.
            (default: :obj:`49`)
        negative_slope (float, optional): LeakyReLU angle of the negative slope.
            (default: :obj:`0.2`)
        dropout (float, optional): Dropout probability of the normalized attention
            coefficients during training. (default: :obj:`0.0`)
        act (str or Callable, optional): The non-linearity :math:`\sigma`.
            (default: :obj:`"elu"`)
        bias (bool, optional): If set to :obj:`False`, the layer will not learn the
            additive bias :math:`\mathbf{b}`. (default: :obj:`True`)
        **kwargs (optional): Additional arguments of
            :class:`torch_geometric.nn.conv.MessagePassing`.

    Shapes:
        - **inputs:**
          node features :math:`(|\mathcal{V}|, F_{in})`,
          edge indices :math:`(2, |\mathcal{E}|)`,
          cell indices :math:`(|\mathcal{V}|)` (needed when
          :obj:`pos_embedding=True`),
          edge distances :math:`(|\mathcal{E}|)` [m] (needed unless
          :obj:`beta="none"`)
        - **outputs:** node features :math:`(|\mathcal{V}|, F_{out})` or
          :math:`((|\mathcal{V}|, F_{out}), ((2, |\mathcal{E}| + |\mathcal{V}|),
          (|\mathcal{E}| + |\mathcal{V}|)))` if :obj:`return_attention_weights=True`
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        r_fov: float = 2.5,
        beta: str = "paper",
        pos_embedding: bool = True,
        self_term: str = "paper",
        num_cells: int = 49,
        negative_slope: float = 0.2,
        dropout: float = 0.0,
        act: Union[str, torch.nn.Module] = "elu",
        bias: bool = True,
        **kwargs,
    ):
        kwargs.setdefault("aggr", "add")
        super().__init__(node_dim=0, **kwargs)
        if beta not in GIWT_BETAS:
            raise ValueError(
                f"unknown beta variant {beta!r}: choose one of {', '.join(GIWT_BETAS)}"
            )
        if self_term not in SELF_TERMS:
            raise ValueError(
                f"unknown self_term {self_term!r}: choose one of {', '.join(SELF_TERMS)}"
            )
        if not r_fov > 0:
            raise ValueError(f"r_fov must be > 0, got {r_fov!r}")

        self.in_channels = in_channels
        self.out_channels = out_channels
        self.r_fov = float(r_fov)
        self.beta = beta
        self.beta_formula = "paper" if beta == "learned" else beta  # learned: paper's q
        self.self_term = self_term
        self.pos_embedding = bool(pos_embedding)
        self.num_cells = num_cells
        self.negative_slope = negative_slope
        self.dropout = dropout

        self.lin = Linear(in_channels, out_channels, bias=False, weight_initializer="glorot")
        self.pos_emb = Embedding(num_cells, out_channels) if self.pos_embedding else None
        self.att_dst = Parameter(torch.empty(1, out_channels))
        self.att_src = Parameter(torch.empty(1, out_channels))
        self.lin2 = Linear(out_channels, out_channels, bias=False, weight_initializer="glorot")
        if bias:
            self.bias = Parameter(torch.empty(out_channels))
        else:
            self.register_parameter("bias", None)
        self.act = activation_resolver(act)
        # self-term extras, built after the paper's weights so that "paper" draws the
        # same initial values as before they existed
        self.lin_skip = (
            Linear(in_channels, out_channels, bias=False, weight_initializer="glorot")
            if self_term == "skip"
            else None
        )
        self.lin_root = (
            Linear(out_channels, out_channels, bias=False, weight_initializer="glorot")
            if self_term == "root"
            else None
        )
        if beta == "learned":
            self.beta_scale = Parameter(torch.empty(1))
        else:
            self.register_parameter("beta_scale", None)

        self.reset_parameters()

    def reset_parameters(self):
        """Re-draw every weight: glorot attention vectors, zero bias, unit beta scale."""
        super().reset_parameters()
        self.lin.reset_parameters()
        if self.pos_emb is not None:
            torch.nn.init.normal_(self.pos_emb.weight, std=self.out_channels**-0.5)
        glorot(self.att_dst)
        glorot(self.att_src)
        self.lin2.reset_parameters()
        zeros(self.bias)
        for lin in (self.lin_skip, self.lin_root):
            if lin is not None:
                lin.reset_parameters()
        if self.beta_scale is not None:
            torch.nn.init.ones_(self.beta_scale)

    def forward(
        self,
        x: Tensor,
        edge_index: Adj,
        cell: OptTensor = None,
        dist: OptTensor = None,
        return_attention_weights: Optional[bool] = None,
    ) -> Union[Tensor, Tuple[Tensor, Tuple[Tensor, Tensor]]]:
        r"""Runs the forward pass of the module.

        Args:
            x (torch.Tensor): The node features :math:`f_i`.
            edge_index (torch.Tensor): The edge indices, source row 0, target
                row 1.
            cell (torch.Tensor, optional): The grid cell :math:`P(i)` of each
                node, long in :obj:`[0, num_cells)`. (default: :obj:`None`)
            dist (torch.Tensor, optional): The distance :math:`r_{ij}` [m] of each
                edge. (default: :obj:`None`)
            return_attention_weights (bool, optional): If set to :obj:`True`,
                also returns :obj:`(edge_index, alpha)` with the self loops that
                the layer added (they come last). (default: :obj:`None`)
        """
        num_nodes = x.size(0)
        pf = self.lin(x)
        if self.pos_emb is not None:
            if cell is None:
                raise ValueError("GIWTConv with pos_embedding=True needs the node cells")
            pf = pf + self.pos_emb(cell)

        if self.beta != "none" and dist is None:
            raise ValueError(f"GIWTConv with beta={self.beta!r} needs the edge distances")
        if dist is None:
            dist = x.new_zeros(edge_index.size(1))
        edge_index, dist = remove_self_loops(edge_index, dist)
        edge_index, _ = add_self_loops(edge_index, num_nodes=num_nodes)
        beta = self.edge_beta(dist, pf.dtype)
        # beta(i, i) = 0 on the self loops, which come last
        beta = torch.cat([beta, pf.new_zeros(num_nodes)])

        alpha_dst = (pf * self.att_dst).sum(dim=-1)
        alpha_src = (pf * self.att_src).sum(dim=-1)
        alpha = self.edge_updater(edge_index, alpha=(alpha_src, alpha_dst))

        if self.lin_root is None:
            out = self.propagate(edge_index, x=self.lin2(pf), coef=alpha + beta)
        else:  # root: the neighbours through W2, node i itself through W_r
            num_edges = edge_index.size(1) - num_nodes
            out = self.propagate(
                edge_index[:, :num_edges], x=self.lin2(pf), coef=(alpha + beta)[:num_edges]
            )
            out = out + self.lin_root(pf)
        if self.bias is not None:
            out = out + self.bias
        out = self.act(out)
        if self.lin_skip is not None:  # skip: a residual of f_i
            out = out + self.lin_skip(x)

        if return_attention_weights:
            return out, (edge_index, alpha)
        return out

    def edge_beta(self, dist: Tensor, dtype: Optional[torch.dtype] = None) -> Tensor:
        """Information gain weight beta(i, j) of edges at distances ``dist`` [m], learned
        scale included: the coefficient that forward adds to alpha (also read by reports).
        """
        beta = info_gain_weight(dist, self.r_fov, self.beta_formula)
        beta = beta.to(dtype) if dtype is not None else beta
        if self.beta_scale is not None:
            beta = beta * self.beta_scale
        return beta

    def edge_update(
        self,
        alpha_j: Tensor,
        alpha_i: Tensor,
        index: Tensor,
        ptr: OptTensor,
        dim_size: Optional[int],
    ) -> Tensor:
        """Attention alpha(i, j) of each edge: LeakyReLU, softmax over the target, dropout."""
        alpha = F.leaky_relu(alpha_j + alpha_i, self.negative_slope)
        alpha = softmax(alpha, index, ptr, dim_size)
        return F.dropout(alpha, p=self.dropout, training=self.training)

    def message(self, x_j: Tensor, coef: Tensor) -> Tensor:
        """Neighbour j's projected feature weighted by its coefficient alpha + beta."""
        return coef.unsqueeze(-1) * x_j

    def __repr__(self) -> str:
        return (
            f"{self.__class__.__name__}({self.in_channels}, {self.out_channels}, "
            f"beta={self.beta!r}, pos_embedding={self.pos_embedding}, "
            f"self_term={self.self_term!r})"
        )
