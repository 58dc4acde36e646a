"""The feature encoder f_i = Encoder(Input_i) (paper eq. 3, docs/design.md#models): a mini VGG."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn

from giwt.models.fast_layers import NARROW_CHANNELS, LayoutBatchNorm2d, PairMaxPool2d
from giwt.models.lookup_stem import lookup_stem, stem_applies


class MiniVGG(nn.Module):
    r"""Mini VGG encoder of a local map: three blocks, a flatten and a linear layer.

    Each block is ``Conv3x3-BN-ReLU-MaxPool2`` then ``Conv3x3-BN-ReLU``, as in the paper.
    The first half runs as ``Conv3x3-BN-MaxPool2-ReLU``: ReLU and max commute, so the
    output is identical and the ReLU touches a quarter of the cells. Convolutions run in
    the channels-last layout (:meth:`set_channels_last`), which oneDNN executes faster on
    the CPU; a batch norm of fewer than :data:`NARROW_CHANNELS` channels runs on a
    contiguous copy instead (:class:`LayoutBatchNorm2d`), and so does the max pooling
    right after it (:class:`PairMaxPool2d`). Values and gradients are the same in every
    layout. uint8 maps are converted once, straight to the compute dtype (bf16 inside a
    bf16 autocast region, else float32) and memory format, in one copy. With
    :attr:`use_lookup_stem` set, binary uint8 maps on the CPU skip that copy: the first
    ``Conv3x3-BN-MaxPool2-ReLU`` runs by table lookup (:mod:`giwt.models.lookup_stem`), with
    the same values and gradients.

    Args:
        in_channels (int): channels of the local map (occupied, observed free).
        map_size (int): cells per side of the square map (101); the flattened size is
            ``channels[-1] * (map_size // 8) ** 2`` (101 -> 50 -> 25 -> 12).
        channels (Sequence[int]): widths of the three blocks.
        feature_dim (int): size F of the output feature (128).

    Shapes:
        - **input:** maps :math:`(N, C_{in}, S, S)`, uint8 or float
        - **output:** features :math:`(N, F)`
    """

    def __init__(
        self,
        in_channels: int,
        map_size: int,
        channels: Sequence[int],
        feature_dim: int,
    ) -> None:
        super().__init__()
        channels = [int(c) for c in channels]
        if len(channels) != 3 or min(channels) < 1:
            raise ValueError(f"encoder_channels must be three positive widths, got {channels}")
        if map_size < 8:
            raise ValueError(f"map_size must be >= 8 for three 2x2 poolings, got {map_size}")
        self.in_channels = in_channels
        self.map_size = map_size
        self.channels = channels
        self.feature_dim = feature_dim
        layers: list[nn.Module] = []
        width_in = in_channels
        for width in channels:
            layers += [
                nn.Conv2d(width_in, width, 3, padding=1),
                LayoutBatchNorm2d(width),
                PairMaxPool2d(),
                nn.ReLU(inplace=True),
                nn.Conv2d(width, width, 3, padding=1),
                LayoutBatchNorm2d(width),
                nn.ReLU(inplace=True),
            ]
            width_in = width
        self.features = nn.Sequential(*layers)
        self.flat_dim = channels[-1] * self.out_side(map_size) ** 2
        self.fc = nn.Linear(self.flat_dim, feature_dim)
        self.channels_last = True
        self.set_channels_last(True)
        self.use_lookup_stem = True

    def set_channels_last(self, enabled: bool) -> MiniVGG:
        """Run the convolutions (inputs and weights) channels-last, or contiguous; narrow
        batch norms (and a max pooling right after one) then run contiguous.
        """
        self.channels_last = bool(enabled)
        fmt = torch.channels_last if self.channels_last else torch.contiguous_format
        self.features.to(memory_format=fmt)
        layers = list(self.features)
        for layer, after in zip(layers, layers[1:] + [None], strict=True):
            if isinstance(layer, LayoutBatchNorm2d):
                narrow = self.channels_last and layer.num_features < NARROW_CHANNELS
                layer.run_contiguous = narrow
                layer.restore_channels_last = narrow and not isinstance(after, PairMaxPool2d)
                if isinstance(after, PairMaxPool2d):
                    after.use_pairs = narrow
        return self

    def input_tensor(self, x: Tensor) -> Tensor:
        """Maps in the compute dtype and memory format, converted in one copy."""
        dtype = torch.float32
        if torch.is_autocast_enabled(x.device.type):
            dtype = torch.get_autocast_dtype(x.device.type)
        fmt = torch.channels_last if self.channels_last else torch.contiguous_format
        return x.to(dtype=dtype, memory_format=fmt)

    @staticmethod
    def out_side(map_size: int) -> int:
        """Side of the last feature map: three floor halvings (101 -> 12)."""
        return map_size // 2 // 2 // 2

    def forward(self, x: Tensor) -> Tensor:
        """Encode maps ``(N, C, S, S)`` into features ``(N, F)``."""
        if x.shape[1:] != (self.in_channels, self.map_size, self.map_size):
            raise ValueError(
                f"expected maps of shape (N, {self.in_channels}, {self.map_size}, "
                f"{self.map_size}), got {tuple(x.shape)}"
            )
        conv, bn = self.features[0], self.features[1]
        if self.use_lookup_stem and stem_applies(conv, bn, x):
            stem = lookup_stem(conv, bn, x)
            if stem is not None:  # None: a value not 0 or 1, the layers run instead
                return self.fc(self.features[4:](stem).flatten(1))
        return self.fc(self.features(self.input_tensor(x)).flatten(1))

    def extra_repr(self) -> str:
        """The sizes ``repr`` shows: map side, block widths and feature size F."""
        return f"map_size={self.map_size}, channels={self.channels}, F={self.feature_dim}"
