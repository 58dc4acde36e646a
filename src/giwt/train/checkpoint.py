"""Model checkpoints that carry their model config (issue 3, item 5).

A checkpoint is a ``torch.save`` dict: ``format``, ``model_cfg`` (the resolved model
config, ``_target_`` included), ``state_dict`` and ``meta`` (dataset, seed, metrics).
Loading into a mismatched config fails with a message naming both configs.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

from giwt.utils import atomic_path

FORMAT = "giwt-checkpoint/1"
#: Model-config keys that must agree between a checkpoint and the config that loads it.
ARCH_KEYS = ("name", "in_channels", "map_size", "r_fov", "encoder_channels", "feature_dim",
             "mapper_hidden", "beta", "pos_embedding", "act", "heads", "aggr")


class CheckpointError(ValueError):
    """The file is not a giwt checkpoint, or it does not match the requested model."""


def save_checkpoint(path: str | os.PathLike, model: torch.nn.Module, model_cfg: dict,
                    meta: dict | None = None) -> None:
    """Write a checkpoint atomically."""
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    with atomic_path(path) as tmp:
        torch.save({"format": FORMAT, "model_cfg": dict(model_cfg), "state_dict": state,
                    "meta": dict(meta or {})}, tmp)


def read_checkpoint(path: str | os.PathLike) -> dict[str, Any]:
    """Read and check the raw checkpoint dict."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"{path}: no such checkpoint file")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:  # noqa: BLE001 - any unpickling failure means "not a checkpoint"
        raise CheckpointError(f"{path}: not a readable checkpoint ({err})") from err
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a {FORMAT} checkpoint")
    return ckpt


def check_model_cfg(path, have: dict, want: dict) -> None:
    """Refuse a checkpoint whose architecture keys differ from the requested config."""
    diff = {k: (have.get(k), want.get(k)) for k in ARCH_KEYS
            if k in want and _norm(have.get(k)) != _norm(want.get(k))}
    if diff:
        raise CheckpointError(
            f"{path}: checkpoint model config does not match the requested one; "
            f"differing keys {sorted(diff)}; checkpoint config: "
            f"{ {k: have.get(k) for k in ARCH_KEYS} }; requested config: "
            f"{ {k: want.get(k) for k in ARCH_KEYS if k in want} }")


def _norm(v):
    return list(v) if isinstance(v, (list, tuple)) or type(v).__name__ == "ListConfig" else v


def load_checkpoint(path: str | os.PathLike, expected_model: str | None = None,
                    model_cfg: dict | None = None, device: str = "cpu"
                    ) -> tuple[torch.nn.Module, dict]:
    """Rebuild the model of a checkpoint in eval mode; returns (model, model_cfg).

    Args:
        path: the checkpoint file.
        expected_model: refuse a checkpoint of another model (e.g. policy ``giwt`` given a
            ``cnn`` checkpoint).
        model_cfg: refuse a checkpoint whose architecture differs from this config.
        device: where to put the model.
    """
    from giwt.models import build_model_from_cfg

    ckpt = read_checkpoint(path)
    have = ckpt["model_cfg"]
    if expected_model is not None and have.get("name") != expected_model:
        raise CheckpointError(
            f"{path}: checkpoint holds model {have.get('name')!r}, but {expected_model!r} was "
            f"requested (checkpoint config: {have})")
    if model_cfg is not None:
        check_model_cfg(path, have, dict(model_cfg))
    model = build_model_from_cfg(have)
    try:
        model.load_state_dict(ckpt["state_dict"])
    except RuntimeError as err:
        raise CheckpointError(f"{path}: weights do not fit model config {have}: {err}") from err
    return model.to(device).eval(), have
