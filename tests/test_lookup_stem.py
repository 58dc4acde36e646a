"""The encoder's lookup stem against the layers it replaces, run in float64: the same
values, gradients and running statistics, in training and evaluation, on ties, odd and
even sizes, one and two channels; non-binary maps run the layers themselves.
"""

from __future__ import annotations

import copy

import pytest
import torch
import torch.nn.functional as F
from omegaconf import open_dict
from torch import nn

from giwt.config import ConfigError
from giwt.models import build_model
from giwt.models.encoder import MiniVGG
from giwt.models.lookup_stem import lookup_stem, stem_applies
from giwt.train.runtime import Runtime, resolve_runtime


def _maps(n: int, channels: int, side: int, density: float, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return (torch.rand(n, channels, side, side, generator=g) < density).to(torch.uint8)


def _layers(channels: int, seed: int = 0) -> tuple[nn.Conv2d, nn.BatchNorm2d]:
    """A first convolution and batch norm with non-trivial affine parameters."""
    torch.manual_seed(seed)
    conv, bn = nn.Conv2d(channels, 5, 3, padding=1), nn.BatchNorm2d(5)
    with torch.no_grad():
        bn.weight.uniform_(-1.5, 1.5)  # negative scales too: max and BN do not commute
        bn.bias.normal_()
        bn.running_mean.normal_()
        bn.running_var.uniform_(0.5, 2.0)
    return conv, bn


def _reference(conv, bn, x):
    """relu(max_pool2d(bn(conv(x)))) in float64 on copies of the layers."""
    conv64, bn64 = copy.deepcopy(conv).double(), copy.deepcopy(bn).double()
    return F.relu(F.max_pool2d(bn64(conv64(x.double())), 2)), conv64, bn64


def _grads(*modules) -> list[torch.Tensor]:
    return [p.grad.double() for m in modules for p in m.parameters() if p.grad is not None]


@pytest.mark.parametrize("channels", [1, 2])
@pytest.mark.parametrize("side", [9, 10, 21])
@pytest.mark.parametrize("density", [0.0, 0.1, 0.5, 1.0])  # 0 and 1: every window a tie
def test_training_step_matches_the_layers(channels, side, density):
    x = _maps(6, channels, side, density, seed=side)
    conv, bn = _layers(channels)
    assert stem_applies(conv, bn, x)
    ref, conv64, bn64 = _reference(conv, bn, x)
    got = lookup_stem(conv, bn, x)
    assert got.dtype == torch.float32 and got.shape == ref.shape
    torch.testing.assert_close(got.double(), ref, rtol=1e-5, atol=1e-5)
    weights = torch.randn(
        ref.shape, dtype=torch.float64, generator=torch.Generator().manual_seed(1)
    )
    (ref * weights).sum().backward()
    (got * weights.float()).sum().backward()
    # the conv bias cancels in training-mode batch norm: its gradient is zero in both
    assert float(conv.bias.grad.abs().max()) == 0.0
    assert float(conv64.bias.grad.abs().max()) < 1e-9
    for mine, theirs in zip(
        (conv.weight, bn.weight, bn.bias), (conv64.weight, bn64.weight, bn64.bias), strict=True
    ):
        scale = float(theirs.grad.abs().max()) + 1e-6
        assert float((mine.grad.double() - theirs.grad).abs().max()) <= 1e-4 * scale
    for name in ("running_mean", "running_var"):
        torch.testing.assert_close(
            getattr(bn, name).double(), getattr(bn64, name), rtol=1e-5, atol=1e-6
        )
    assert int(bn.num_batches_tracked) == int(bn64.num_batches_tracked) == 1


@pytest.mark.parametrize("channels", [1, 2])
def test_evaluation_uses_the_running_statistics(channels):
    x = _maps(4, channels, 13, 0.3)
    conv, bn = _layers(channels)
    conv.eval(), bn.eval()
    kept = bn.running_mean.clone()
    with torch.no_grad():
        ref = _reference(conv, bn, x)[0]
        got = lookup_stem(conv, bn, x)
    torch.testing.assert_close(got.double(), ref, rtol=1e-5, atol=1e-5)
    assert torch.equal(bn.running_mean, kept) and int(bn.num_batches_tracked) == 0


def test_non_binary_maps_run_the_layers():
    """A cell holding 2 is not a pattern bit: the stem declines and the encoder's
    layers give the output, equal to the stem-less encoder's.
    """
    x = _maps(3, 2, 21, 0.3)
    x[1, 0, 4, 4] = 2
    conv, bn = _layers(2)
    assert lookup_stem(conv, bn, x) is None
    torch.manual_seed(0)
    enc = MiniVGG(2, 21, [4, 8, 8], 16)
    plain = copy.deepcopy(enc)
    plain.use_lookup_stem = False
    torch.testing.assert_close(enc(x), plain(x))


def test_stem_declines_what_it_cannot_compute():
    conv, bn = _layers(2)
    x = _maps(2, 2, 9, 0.5)
    assert not stem_applies(conv, bn, x.float())  # float maps: the layers
    assert not stem_applies(conv, bn, _maps(2, 3, 9, 0.5))  # three channels: 27 bits
    assert not stem_applies(nn.Conv2d(2, 5, 3, padding=1, stride=2), bn, x)
    assert not stem_applies(nn.Conv2d(2, 5, 3, padding=1, bias=False), bn, x)
    assert not stem_applies(conv, nn.BatchNorm2d(5, momentum=None), x)


@pytest.mark.parametrize("train_mode", [True, False])
def test_encoder_with_and_without_the_stem(train_mode):
    """The whole encoder: same features and parameter gradients either way (float32)."""
    torch.manual_seed(3)
    fast = MiniVGG(2, 25, [4, 8, 8], 16).train(train_mode)
    slow = copy.deepcopy(fast)
    slow.use_lookup_stem = False
    x = _maps(8, 2, 25, 0.2, seed=5)
    out_fast, out_slow = fast(x), slow(x)
    torch.testing.assert_close(out_fast, out_slow, rtol=1e-4, atol=1e-5)
    if train_mode:
        out_fast.square().sum().backward()
        out_slow.square().sum().backward()
        convs = {
            f"features.{k}.bias" for k, m in enumerate(fast.features) if isinstance(m, nn.Conv2d)
        }
        for (name, a), b in zip(fast.named_parameters(), slow.parameters(), strict=True):
            if name in convs:  # a batch norm follows and cancels it: rounding noise against ~0
                continue
            scale = float(b.grad.abs().max()) + 1e-6
            assert float((a.grad - b.grad).abs().max()) <= 2e-3 * scale, name


def test_runtime_sets_the_stem_and_refuses_a_non_boolean(cfg):
    model = Runtime(torch.device("cpu"), "fp32", True, "test", False).prepare(
        build_model("cnn", map_size=21, encoder_channels=[4, 8, 8], feature_dim=16)
    )
    assert model.encoder.use_lookup_stem is False
    with open_dict(cfg):
        cfg.trainer.device, cfg.trainer.lookup_stem = "cpu", "yes"
    with pytest.raises(ConfigError, match=r"trainer\.lookup_stem"):
        resolve_runtime(cfg)
