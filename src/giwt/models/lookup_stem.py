"""The encoder's first ``Conv3x3-BN-MaxPool2-ReLU`` on binary maps, by table lookup: the
same values and gradients as the four layers, in a fraction of their CPU time.

A local map is 0/1 in each channel, so a 3 x 3 convolution's output at a cell depends
only on the 9-bit pattern of each input channel around it: ``conv = b + sum_i T_i[p_i]``,
with ``T_i = bits @ W_i`` a table of 512 rows. Batch norm is affine per channel, so it
folds into the tables, and its batch statistics follow from the histogram of the
patterns (the joint one of two channels for the variance). What is left per cell is two
lookups, an add, the 2 x 2 maximum and the ReLU, one pass in a numba kernel; the backward pass adds
each pooled gradient into the table rows of its chosen cell, and autograd carries the
small tables back to the convolution and batch-norm parameters.
"""

from __future__ import annotations

import numpy as np
import torch
from numba import njit
from torch import Tensor, nn

#: input channels the stem handles: one or two 9-bit patterns a cell
MAX_CHANNELS = 2
PATTERNS = 512  # 2 ** 9: one 3 x 3 window of one binary channel
CLIPPED = 255  # a window's chosen cell where the ReLU cut its maximum to zero

# (512, 9): bit k of pattern p, k = 3 * dy + dx, the order of ``Conv2d.weight[c, i].flatten()``
_BITS = torch.tensor(
    [[(p >> k) & 1 for k in range(9)] for p in range(PATTERNS)], dtype=torch.float64
)


@njit(cache=True)
def _patterns(maps: np.ndarray, with_hist: bool):
    """Each cell's 3 x 3 pattern id (channel i's 9 bits at ``9 i``, zero padding), whether
    every value is 0 or 1, and (``with_hist``) the pattern histogram of each channel and
    the joint one of the first two.
    """
    n, c, s, _ = maps.shape
    ids = np.zeros((n, s, s), dtype=np.int32)
    hist = np.zeros((c, PATTERNS), dtype=np.int64)
    joint = np.zeros((PATTERNS, PATTERNS) if with_hist and c == 2 else (1, 1), dtype=np.int32)
    column = np.zeros(s + 2, dtype=np.int32)  # a column's 3 bits (rows y-1, y, y+1) at 3 dy
    for g in range(n):
        for ch in range(c):
            for y in range(s):
                for x in range(s):
                    v = 0
                    for dy in range(3):
                        yy = y + dy - 1
                        if 0 <= yy < s:
                            b = maps[g, ch, yy, x]
                            if b > 1:
                                return ids, False, hist, joint
                            v |= b << (3 * dy)
                    column[x + 1] = v
                for x in range(s):
                    p = column[x] | (column[x + 1] << 1) | (column[x + 2] << 2)
                    ids[g, y, x] |= p << (9 * ch)
                    if with_hist:
                        hist[ch, p] += 1
        if with_hist and c == 2:
            for y in range(s):
                for x in range(s):
                    code = ids[g, y, x]
                    joint[code & 511, code >> 9] += 1
    return ids, True, hist, joint


@njit(cache=True)
def _gather_pool(tables: np.ndarray, ids: np.ndarray):
    """``relu(max)`` over each 2 x 2 window (floor mode) of ``sum_i tables[i, :, p_i]``,
    and the chosen cell of each window (0-3, the first maximum in scan order, as
    ``max_pool2d``; :data:`CLIPPED` where the ReLU cut it, so no gradient flows).
    """
    c_in, c_out, _ = tables.shape
    n, s, _ = ids.shape
    ho = s // 2
    out = np.empty((n, c_out, ho, ho), dtype=np.float32)
    pick = np.empty((n, c_out, ho, ho), dtype=np.uint8)
    vals = np.empty(4, dtype=np.float32)
    for g in range(n):
        for i in range(ho):
            for j in range(ho):
                c0 = ids[g, 2 * i, 2 * j]
                c1 = ids[g, 2 * i, 2 * j + 1]
                c2 = ids[g, 2 * i + 1, 2 * j]
                c3 = ids[g, 2 * i + 1, 2 * j + 1]
                for k in range(c_out):
                    vals[0] = tables[0, k, c0 & 511]
                    vals[1] = tables[0, k, c1 & 511]
                    vals[2] = tables[0, k, c2 & 511]
                    vals[3] = tables[0, k, c3 & 511]
                    for ch in range(1, c_in):
                        sh = 9 * ch
                        vals[0] += tables[ch, k, (c0 >> sh) & 511]
                        vals[1] += tables[ch, k, (c1 >> sh) & 511]
                        vals[2] += tables[ch, k, (c2 >> sh) & 511]
                        vals[3] += tables[ch, k, (c3 >> sh) & 511]
                    best = 0
                    for q in range(1, 4):
                        if vals[q] > vals[best]:
                            best = q
                    if vals[best] > 0:
                        out[g, k, i, j] = vals[best]
                        pick[g, k, i, j] = best
                    else:
                        out[g, k, i, j] = 0.0
                        pick[g, k, i, j] = CLIPPED
    return out, pick


@njit(cache=True)
def _table_grad(grad: np.ndarray, ids: np.ndarray, pick: np.ndarray, c_in: int):
    """The gradient of the tables: each pooled gradient added into the rows of the
    patterns of its window's chosen cell (float64 sums).
    """
    n, c_out, ho, _ = grad.shape
    out = np.zeros((c_in, c_out, PATTERNS), dtype=np.float64)
    for g in range(n):
        for i in range(ho):
            for j in range(ho):
                for k in range(c_out):
                    q = pick[g, k, i, j]
                    if q == CLIPPED:
                        continue
                    code = ids[g, 2 * i + (q >> 1), 2 * j + (q & 1)]
                    v = grad[g, k, i, j]
                    for ch in range(c_in):
                        out[ch, k, (code >> (9 * ch)) & 511] += v
    return out


class _GatherPool(torch.autograd.Function):
    """Lookup, add, 2 x 2 max and ReLU of :func:`_gather_pool`, with its table gradient."""

    @staticmethod
    def forward(ctx, tables: Tensor, ids: np.ndarray) -> Tensor:
        out, pick = _gather_pool(tables.detach().numpy(), ids)
        ctx.ids, ctx.pick, ctx.shape = ids, pick, tables.shape
        return torch.from_numpy(out)

    @staticmethod
    def backward(ctx, grad: Tensor) -> tuple[Tensor, None]:
        g = grad.contiguous().numpy()
        table_grad = _table_grad(g, ctx.ids, ctx.pick, ctx.shape[0])
        return torch.from_numpy(table_grad).to(grad.dtype), None


def stem_applies(conv: nn.Conv2d, bn: nn.BatchNorm2d, x: Tensor) -> bool:
    """Whether the lookup stem computes ``relu(pool(bn(conv(x))))``: a CPU uint8 input of at most
    two channels, a 3 x 3, stride-1, padding-1 convolution, and a batch norm with a momentum.
    """
    return (
        x.dtype == torch.uint8
        and x.device.type == "cpu"
        and x.dim() == 4
        and x.shape[1] <= MAX_CHANNELS
        and min(x.shape[-2:]) >= 2
        and x.shape[-1] == x.shape[-2]
        and conv.kernel_size == (3, 3)
        and conv.stride == (1, 1)
        and conv.padding == (1, 1)
        and conv.dilation == (1, 1)
        and conv.groups == 1
        and conv.bias is not None
        and bn.momentum is not None
        and bn.affine
        and bn.track_running_stats
        and not torch.is_autocast_enabled("cpu")
    )


def lookup_stem(conv: nn.Conv2d, bn: nn.BatchNorm2d, x: Tensor) -> Tensor | None:
    """``relu(max_pool2d(bn(conv(x)), 2))`` of binary maps ``x`` (uint8, ``(N, C, S, S)``) by table
    lookup, in ``bn``'s mode (batch statistics and a running-stats update in training);
    ``None`` when a value of ``x`` is not 0 or 1 (the caller runs the layers instead).
    """
    training = bn.training
    ids, binary, hist, joint = _patterns(x.contiguous().numpy(), training)
    if not binary:
        return None
    c_in = x.shape[1]
    weight = conv.weight.double().flatten(2)  # (C_out, C_in, 9)
    tables = torch.einsum("pk,oik->iop", _BITS, weight)  # (C_in, C_out, 512): T_i[p]
    if training:
        cells = float(hist[0].sum())
        h = torch.from_numpy(hist).double()
        mean = torch.einsum("ip,iop->o", h, tables) / cells  # of conv(x) - bias
        second = torch.einsum("ip,iop->o", h, tables.square())
        if c_in == 2:
            second = second + 2 * torch.einsum(
                "op,pq,oq->o", tables[0], torch.from_numpy(joint).double(), tables[1]
            )
        var = (second / cells - mean.square()).clamp_min(0.0)
        bias = conv.bias.double()
        batch_mean = mean + bias
        with torch.no_grad():  # what BatchNorm2d keeps: unbiased variance, momentum
            m = float(bn.momentum)
            bn.running_mean.mul_(1 - m).add_(m * batch_mean.float())
            bn.running_var.mul_(1 - m).add_(m * (var * cells / max(cells - 1, 1)).float())
            bn.num_batches_tracked.add_(1)
        shift = bias - batch_mean  # the bias cancels, with a zero gradient as in the layers
    else:
        var = bn.running_var.double()
        shift = conv.bias.double() - bn.running_mean.double()
    scale = bn.weight.double() / torch.sqrt(var + bn.eps)
    folded = tables * scale[None, :, None]
    offset = (shift * scale + bn.bias.double())[:, None]
    folded = torch.cat([folded[:1] + offset, folded[1:]]).float().contiguous()
    return _GatherPool.apply(folded, ids)
