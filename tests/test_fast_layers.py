"""The encoder's CPU-fast layers against their torch.nn parents: the same values,
gradients, running statistics and state-dict keys, ties and odd sizes included.
"""

from __future__ import annotations

import copy

import pytest
import torch
import torch.nn.functional as F
from torch import nn

from giwt.models.encoder import MiniVGG
from giwt.models.fast_layers import (
    NARROW_CHANNELS,
    LayoutBatchNorm2d,
    PairMaxPool2d,
    relayout,
)

CL = torch.channels_last


def _tied(shape, dtype, seed=0):
    """Values drawn from {0, 1, 2}: most 2 x 2 windows hold ties, as binary maps do."""
    g = torch.Generator().manual_seed(seed)
    return torch.randint(0, 3, shape, generator=g).to(dtype)


class TestPairMaxPool:
    """Pair maxima equal max_pool2d: values and the gradient's chosen cell."""

    @pytest.mark.parametrize("side", [2, 3, 12, 25, 50, 101])
    @pytest.mark.parametrize("dtype", [torch.float32, torch.bfloat16])
    def test_values_and_gradient_equal_native(self, side, dtype):
        x = _tied((3, 4, side, side), dtype)
        ref, got = x.clone().requires_grad_(), x.clone().requires_grad_()
        pool = PairMaxPool2d()
        pool.use_pairs = True
        y_ref, y_got = F.max_pool2d(ref, 2), pool(got)
        grad = torch.randn(y_ref.shape).to(dtype)
        y_ref.backward(grad)
        y_got.backward(grad)
        assert torch.equal(y_got, y_ref)
        assert torch.equal(got.grad, ref.grad)  # ties go to the same (first) cell

    @pytest.mark.parametrize("side", [2, 7, 101])
    def test_inference_equals_native(self, side):
        """Without a gradient (evaluation, rollouts) the pair maxima keep no index."""
        x = _tied((2, 4, side, side), torch.bfloat16, seed=1)
        pool = PairMaxPool2d()
        pool.use_pairs = True
        with torch.no_grad():
            assert torch.equal(pool(x), F.max_pool2d(x, 2))
        assert torch.equal(pool(x), F.max_pool2d(x, 2))  # no grad needed: same path

    def test_rectangular_and_negative(self):
        x = torch.randn(2, 3, 7, 10) - 5.0
        pool = PairMaxPool2d()
        pool.use_pairs = True
        assert torch.equal(pool(x), F.max_pool2d(x, 2))

    def test_off_or_channels_last_takes_native(self, monkeypatch):
        """The flag off, or channels-last input, never reaches the pair path."""
        from giwt.models import fast_layers

        def boom(*_):
            raise AssertionError("pair path taken")

        monkeypatch.setattr(fast_layers._MaxPool2x2, "apply", boom)
        pool = PairMaxPool2d()
        x = torch.randn(2, 4, 9, 9)
        assert torch.equal(pool(x), F.max_pool2d(x, 2))
        pool.use_pairs = True
        xc = x.contiguous(memory_format=CL)
        assert torch.equal(pool(xc), F.max_pool2d(xc, 2))


class TestLayoutBatchNorm:
    """A relaid batch norm is nn.BatchNorm2d in every respect but the layout."""

    @pytest.mark.parametrize("restore", [False, True])
    def test_same_as_batchnorm(self, restore):
        torch.manual_seed(0)
        ref = nn.BatchNorm2d(4)
        got = LayoutBatchNorm2d(4)
        got.load_state_dict(ref.state_dict())
        got.run_contiguous, got.restore_channels_last = True, restore
        x = torch.randn(6, 4, 11, 11).contiguous(memory_format=CL)
        xr, xg = x.clone().requires_grad_(), x.clone().requires_grad_()
        yr, yg = ref(xr), got(xg)
        assert yg.is_contiguous(memory_format=CL) == restore
        torch.testing.assert_close(yg, yr)
        grad = torch.randn(yr.shape)
        yr.backward(grad)
        yg.backward(grad)
        torch.testing.assert_close(xg.grad, xr.grad)
        assert xg.grad.is_contiguous(memory_format=CL)  # back in the input's layout
        torch.testing.assert_close(got.weight.grad, ref.weight.grad)
        torch.testing.assert_close(got.running_mean, ref.running_mean)
        torch.testing.assert_close(got.running_var, ref.running_var)
        assert list(got.state_dict()) == list(ref.state_dict())

    def test_relayout_gradient_keeps_input_layout(self):
        x = torch.randn(2, 3, 5, 5, requires_grad=True)
        y = relayout(x, CL)
        assert y.is_contiguous(memory_format=CL)
        y.backward(torch.ones_like(y))
        assert x.grad.is_contiguous()
        assert relayout(x, torch.contiguous_format) is x  # nothing to copy


class TestEncoderLayouts:
    """Only narrow layers of a channels-last encoder run contiguous; values do not move."""

    def test_flags_follow_width_and_layout(self):
        enc = MiniVGG(2, 21, [4, 8, 16], 32)
        bns = [m for m in enc.features if isinstance(m, LayoutBatchNorm2d)]
        pools = [m for m in enc.features if isinstance(m, PairMaxPool2d)]
        assert [b.run_contiguous for b in bns] == [b.num_features < NARROW_CHANNELS for b in bns]
        assert [p.use_pairs for p in pools] == [True, False, False]
        # the narrow block's second batch norm feeds a channels-last conv again
        assert [b.restore_channels_last for b in bns] == [False, True] + [False] * 4
        enc.set_channels_last(False)
        assert not any(b.run_contiguous for b in bns)
        assert not any(p.use_pairs for p in pools)

    @pytest.mark.parametrize("train_mode", [True, False])
    def test_channels_last_equals_contiguous(self, train_mode):
        torch.manual_seed(0)
        contiguous = MiniVGG(2, 21, [4, 8, 8], 32).set_channels_last(False)
        fast = copy.deepcopy(contiguous).set_channels_last(True)
        x = (torch.rand(5, 2, 21, 21) < 0.3).to(torch.uint8)
        contiguous.train(train_mode)
        fast.train(train_mode)
        y_ref, y_fast = contiguous(x), fast(x)
        torch.testing.assert_close(y_fast, y_ref, rtol=1e-4, atol=1e-5)
        y_ref.sum().backward()
        y_fast.sum().backward()
        for (name, p), q in zip(contiguous.named_parameters(), fast.parameters(), strict=True):
            torch.testing.assert_close(q.grad, p.grad, rtol=1e-3, atol=1e-4, msg=name)

    def test_state_dict_keys_of_the_plain_layers(self):
        """Checkpoints written before the fast layers load: the keys are nn's own."""
        enc = MiniVGG(2, 21, [4, 8, 16], 32)
        plain = copy.deepcopy(enc)
        for i, m in enumerate(plain.features):
            if isinstance(m, LayoutBatchNorm2d):
                bn = nn.BatchNorm2d(m.num_features)
                bn.load_state_dict(m.state_dict())
                plain.features[i] = bn
            elif isinstance(m, PairMaxPool2d):
                plain.features[i] = nn.MaxPool2d(2)
        assert list(plain.state_dict()) == list(enc.state_dict())
        enc.load_state_dict(plain.state_dict())
