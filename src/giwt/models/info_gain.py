"""The information gain weight beta of GIWT (paper eqs. 9-10, docs/design.md#information-gain-beta).

For two robots whose sensing discs of radius ``R`` lie ``r`` apart, the share of robot j's
disc that robot i does not see is

    1 - 2 arccos(q) / pi + 2 q sqrt(1 - q^2) / pi,   q = r / (2 R).

The paper writes the same expression with q = r / R (variant ``paper``, the default), and
its third-order Taylor expansion 4 q / pi - 2 q^3 / (3 pi) (variant ``taylor``). The config
offers the geometric value (``geometric``) and no weight at all (``none``) for ablations.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TypeVar

import numpy as np
import torch

from giwt.config import BETA_VARIANTS

#: The beta variants (the list the config validation uses).
VARIANTS = BETA_VARIANTS

ArrayT = TypeVar("ArrayT", np.ndarray, torch.Tensor, float)


def _disc_gain(q, lib):
    """1 - 2 arccos(q)/pi + 2 q sqrt(1-q^2)/pi for q in [0, 1]."""
    return 1.0 - 2.0 * lib.arccos(q) / math.pi + 2.0 * q * lib.sqrt(1.0 - q * q) / math.pi


def _paper(r, r_fov, lib):
    return _disc_gain(lib.clip(r / r_fov, 0.0, 1.0), lib)


def _taylor(r, r_fov, lib):
    q = lib.clip(r / r_fov, 0.0, 1.0)
    return 4.0 * q / math.pi - 2.0 * q**3 / (3.0 * math.pi)


def _geometric(r, r_fov, lib):
    # two discs of radius R at distance r; j's share outside i's disc
    return _disc_gain(lib.clip(r / (2.0 * r_fov), 0.0, 1.0), lib)


def _none(r, r_fov, lib):
    return r * 0.0


_FORMULAS: dict[str, Callable] = {
    "paper": _paper,
    "taylor": _taylor,
    "geometric": _geometric,
    "none": _none,
}


def info_gain_weight(r: ArrayT, r_fov: float, variant: str = "paper") -> ArrayT:
    """Information gain weight beta(i, j) of a neighbour at distance ``r``.

    See docs/design.md#information-gain-beta.

    Args:
        r: distances r_ij [m]; a numpy array, a torch tensor or a float.
        r_fov: the perception radius R_FOV [m], > 0.
        variant: ``paper`` (q = r / R_FOV, the default), ``taylor`` (its third-order
            expansion), ``geometric`` (q = r / (2 R_FOV), the true share of j's disc
            outside i's) or ``none`` (0).

    Returns:
        beta with the type and shape of ``r`` (a float tensor keeps its dtype and device;
        q is clipped to [0, 1], so beta(0) = 0 and the paper's beta(R_FOV) = 1).

    Raises:
        ValueError: unknown variant or r_fov <= 0.
    """
    if variant not in _FORMULAS:
        raise ValueError(f"unknown beta variant {variant!r}: choose one of {', '.join(VARIANTS)}")
    if not r_fov > 0:
        raise ValueError(f"r_fov must be > 0, got {r_fov!r}")
    formula = _FORMULAS[variant]
    if isinstance(r, torch.Tensor):
        r = r if r.is_floating_point() else r.float()
        return formula(r, float(r_fov), _TorchOps)
    if isinstance(r, np.ndarray):
        return formula(r.astype(np.float64, copy=False), float(r_fov), np)
    return float(formula(np.float64(r), float(r_fov), np))


class _TorchOps:
    """The numpy names used above, on torch tensors."""

    arccos = staticmethod(torch.arccos)
    sqrt = staticmethod(torch.sqrt)

    @staticmethod
    def clip(x: torch.Tensor, lo: float, hi: float) -> torch.Tensor:
        return torch.clamp(x, lo, hi)
