"""Model checkpoints that carry their model config.

A checkpoint is a ``torch.save`` dict: ``format``, ``model_cfg`` (the resolved model
config, ``_target_`` included), ``state_dict`` and ``meta`` (dataset, seed, metrics).
Loading into a mismatched config fails with a message naming both configs.

A checkpoint is data, never code: it holds only tensors and plain containers
(dicts, lists, strings, numbers, booleans, None), it is read with
``torch.load(weights_only=True)``, and a file that needs anything else to unpickle (an
object with ``__reduce__``, a class instance) is refused with :class:`CheckpointError`
before any of it runs. The writer converts numpy scalars and tuples to plain values, so
what it writes always reads back.
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import torch

from giwt.utils import atomic_path

FORMAT = "giwt-checkpoint/1"
#: Model-config keys that must agree between a checkpoint and the config that loads it.
ARCH_KEYS = (
    "name",
    "in_channels",
    "map_size",
    "r_fov",
    "encoder_channels",
    "feature_dim",
    "mapper_hidden",
    "beta",
    "pos_embedding",
    "act",
    "heads",
    "aggr",
    "position_input",
    "r_com",
    "map_resolution",
)


class CheckpointError(ValueError):
    """The file is not a giwt checkpoint, or it does not match the requested model."""


def save_checkpoint(
    path: str | os.PathLike, model: torch.nn.Module, model_cfg: dict, meta: dict | None = None
) -> None:
    """Write a checkpoint atomically."""
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    with atomic_path(path) as tmp:
        torch.save(
            {
                "format": FORMAT,
                "model_cfg": plain(dict(model_cfg)),
                "state_dict": state,
                "meta": plain(dict(meta or {})),
            },
            tmp,
        )


def plain(value: Any) -> Any:
    """``value`` as plain containers and scalars, the only things a checkpoint may hold.

    Raises:
        CheckpointError: a value that is neither (it would need code to read back).
    """
    if isinstance(value, dict) or type(value).__name__ == "DictConfig":
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)) or type(value).__name__ == "ListConfig":
        return [plain(v) for v in value]
    if isinstance(value, (np.generic, np.ndarray)) and np.ndim(value) == 0:
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str, torch.Tensor)):
        return value
    raise CheckpointError(
        f"checkpoint value {value!r} of type {type(value).__name__} is not "
        "a tensor, number, string or plain container"
    )


def read_checkpoint(path: str | os.PathLike) -> dict[str, Any]:
    """Read and check the raw checkpoint dict."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"{path}: no such checkpoint file")
    try:  # weights_only: tensors and plain containers only; nothing in the file runs
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        raise CheckpointError(
            f"{path}: refused: the file needs code to load (only tensors and plain "
            f"containers are allowed in a checkpoint): {_reason(err)}"
        ) from err
    except Exception as err:  # noqa: BLE001 - any other read failure means "not a checkpoint"
        raise CheckpointError(f"{path}: not a readable checkpoint ({err})") from err
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a {FORMAT} checkpoint")
    return ckpt


def _reason(err: Exception) -> str:
    """The line of torch's weights-only error that names what the file needed."""
    lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
    named = [ln for ln in lines if "Unsupported" in ln or "global" in ln.lower()]
    return (named or lines or ["unpickling refused"])[0]


def check_model_cfg(path, have: dict, want: dict) -> None:
    """Refuse a checkpoint whose architecture keys differ from the requested config."""
    diff = {
        k: (have.get(k), want.get(k))
        for k in ARCH_KEYS
        if k in want and _norm(have.get(k)) != _norm(want.get(k))
    }
    if diff:
        raise CheckpointError(
            f"{path}: checkpoint model config does not match the requested one; "
            f"differing keys {sorted(diff)}; checkpoint config: "
            f"{ {k: have.get(k) for k in ARCH_KEYS} }; requested config: "
            f"{ {k: want.get(k) for k in ARCH_KEYS if k in want} }"
        )


def _norm(v):
    return list(v) if isinstance(v, (list, tuple)) or type(v).__name__ == "ListConfig" else v


def load_checkpoint(
    path: str | os.PathLike,
    expected_model: str | None = None,
    model_cfg: dict | None = None,
    device: str = "cpu",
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
            f"requested (checkpoint config: {have})"
        )
    if model_cfg is not None:
        check_model_cfg(path, have, dict(model_cfg))
    model = build_model_from_cfg(have)
    try:
        model.load_state_dict(ckpt["state_dict"])
    except RuntimeError as err:
        raise CheckpointError(f"{path}: weights do not fit model config {have}: {err}") from err
    return model.to(device).eval(), have
