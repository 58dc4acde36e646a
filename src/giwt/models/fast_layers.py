"""Drop-in encoder layers that run faster on the CPU: same parameters, state-dict keys,
values and gradients as their ``torch.nn`` parents; only the layout and kernels change.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

aten = torch.ops.aten

#: below this many channels a channels-last batch norm is slower than a contiguous one:
#: its CPU kernel vectorises over the channels (measured 2-3x slower at 4 channels)
NARROW_CHANNELS = 8


def _layout_of(x: Tensor) -> torch.memory_format:
    """The memory format ``x`` is stored in (channels-last or contiguous)."""
    if (
        x.dim() == 4
        and not x.is_contiguous()
        and x.is_contiguous(memory_format=torch.channels_last)
    ):
        return torch.channels_last
    return torch.contiguous_format


class _Relayout(torch.autograd.Function):
    """A copy into another memory format whose gradient goes back into the input's.

    ``Tensor.contiguous`` hands the gradient on in the new format, and a batch-norm
    backward with its input and gradient in different formats takes a slow path
    (measured 3x at 4 channels).
    """

    @staticmethod
    def forward(ctx, x: Tensor, fmt: torch.memory_format) -> Tensor:
        ctx.back = _layout_of(x)
        return x.contiguous(memory_format=fmt)

    @staticmethod
    def backward(ctx, grad: Tensor) -> tuple[Tensor, None]:
        return grad.contiguous(memory_format=ctx.back), None


def relayout(x: Tensor, fmt: torch.memory_format) -> Tensor:
    """``x`` in memory format ``fmt``; its gradient flows back in ``x``'s own format."""
    if x.is_contiguous(memory_format=fmt):
        return x
    return _Relayout.apply(x, fmt)


class LayoutBatchNorm2d(nn.BatchNorm2d):
    r"""``BatchNorm2d`` that may run in the contiguous layout inside a channels-last net.

    Same parameters, buffers and state-dict keys as ``nn.BatchNorm2d``, and the same
    values in every layout; only where the copy to the faster layout happens changes.

    Attributes:
        run_contiguous (bool): normalise a contiguous copy of a CPU input (measured on
            the CPU only; a CUDA input stays in its layout).
        restore_channels_last (bool): hand the output on channels-last again.
    """

    run_contiguous: bool = False
    restore_channels_last: bool = False

    def forward(self, x: Tensor) -> Tensor:
        """Batch-normalise ``x`` in the layout the flags choose."""
        relaid = self.run_contiguous and x.is_cpu
        if relaid:
            x = relayout(x, torch.contiguous_format)
        y = super().forward(x)
        if relaid and self.restore_channels_last:
            y = relayout(y, torch.channels_last)
        return y


def _quarters(x: Tensor) -> tuple[tuple[Tensor, ...], tuple[Tensor, Tensor]]:
    """The four strided cells of every 2 x 2 window (floor mode) and the top and bottom
    pair maxima.
    """
    h, w = x.shape[-2] // 2 * 2, x.shape[-1] // 2 * 2
    a, b = x[..., 0:h:2, 0:w:2], x[..., 0:h:2, 1:w:2]
    c, d = x[..., 1:h:2, 0:w:2], x[..., 1:h:2, 1:w:2]
    return (a, b, c, d), (torch.maximum(a, b), torch.maximum(c, d))


class _MaxPool2x2(torch.autograd.Function):
    """2 x 2, stride-2 max pooling (floor mode) of a contiguous tensor from strided pair
    maxima: the values, the chosen index (the first maximum in scan order, as
    ``max_pool2d``) and so the gradient are identical to ``max_pool2d``'s, in about two thirds
    of its time, forward and backward, on narrow contiguous maps (measured 40 against 59 ms
    at 192 x 4 x 101 x 101 in bf16: the native kernel loops per output cell).
    """

    @staticmethod
    def forward(ctx, x: Tensor) -> Tensor:
        (a, b, c, d), (top, bottom) = _quarters(x)
        out = torch.maximum(top, bottom)
        # flat index of the maximum in the (H, W) plane, as max_pool2d_with_indices keeps it
        width = x.shape[-1]
        ho, wo = out.shape[-2], out.shape[-1]
        low = bottom > top
        dt = torch.int16 if width < 2**14 else torch.int64
        offset = low.to(dt).mul_(width).add_(torch.where(low, d > c, b > a))
        base = torch.arange(ho, device=x.device).mul_(2 * width).view(ho, 1) + torch.arange(
            wo, device=x.device
        ).mul_(2).view(1, wo)
        ctx.save_for_backward(x, torch.add(base, offset))
        return out

    @staticmethod
    def backward(ctx, grad: Tensor) -> Tensor:
        x, index = ctx.saved_tensors
        return aten.max_pool2d_with_indices_backward(
            grad, x, [2, 2], [2, 2], [0, 0], [1, 1], False, index
        )


class PairMaxPool2d(nn.MaxPool2d):
    r"""``MaxPool2d(2)`` that, with :attr:`use_pairs` set, pools a contiguous 4-d input by
    pair maxima (:class:`_MaxPool2x2`): identical values and gradients, about two thirds of
    the time on narrow contiguous maps (a fifth, without a gradient). Channels-last input,
    whose native kernel is fast, and the flag off go to ``MaxPool2d`` itself.

    Attributes:
        use_pairs (bool): take the pair-maxima path for contiguous input.
    """

    use_pairs: bool = False

    def __init__(self) -> None:
        super().__init__(2)

    def forward(self, x: Tensor) -> Tensor:
        """Max-pool ``x`` 2 x 2 with stride 2 (floor mode)."""
        if self.use_pairs and x.dim() == 4 and x.is_contiguous() and min(x.shape[-2:]) >= 2:
            if torch.is_grad_enabled() and x.requires_grad:
                return _MaxPool2x2.apply(x)
            return torch.maximum(*_quarters(x)[1])  # no gradient: no index to keep
        return super().forward(x)
