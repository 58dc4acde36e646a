"""The GIWT layer's option names and their parse-time check.

See docs/design.md#information-gain-beta and docs/design.md#giwt-self-term.

It lives beside :mod:`giwt.config` (the common stage) and imports no torch, so that
:func:`giwt.config.validate_cfg`, and with it the Snakefile's parse, can refuse a bad
model option before any job starts without importing the models stage.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from giwt.config.base import BETA_VARIANTS, ConfigError

#: How node i's own feature enters its output (docs/design.md#giwt-self-term).
SELF_TERMS = ("paper", "skip", "root")
#: The beta formulas (docs/design.md#information-gain-beta), plus ``learned`` (the paper's
#: formula times a learnable scalar).
GIWT_BETAS = (*BETA_VARIANTS, "learned")
#: How GraphSAGE and GAT see where a neighbour stands: not at all (as published), or through
#: the embedding of its grid cell that GIWT has (docs/design.md#models).
POSITION_INPUTS = ("none", "embedding")


def validate_model_cfg(model_cfg: Mapping[str, Any]) -> None:
    """Refuse an unknown ``self_term``, ``beta`` or ``position_input``, or a non-boolean
    ``pos_embedding``.

    Keys a model config does not have (the CNN has no ``beta``) are not checked.

    Args:
        model_cfg: the ``model`` section of a composed config (a dict or a DictConfig).

    Raises:
        ConfigError: the message names the field ``model.<key>``, the value and the
            valid choices.
    """
    for key, allowed in (
        ("self_term", SELF_TERMS),
        ("beta", GIWT_BETAS),
        ("position_input", POSITION_INPUTS),
    ):
        if key in model_cfg and model_cfg[key] not in allowed:
            raise ConfigError(
                f"config field model.{key}={model_cfg[key]!r}: must be one of {', '.join(allowed)}"
            )
    if "pos_embedding" in model_cfg and not isinstance(model_cfg["pos_embedding"], bool):
        raise ConfigError(
            f"config field model.pos_embedding={model_cfg['pos_embedding']!r}: "
            "must be true or false"
        )


#: The GIWT options the ablation chooses among (``+experiment=giwt_ablation``;
#: docs/design.md#giwt-self-term).
VARIANT_KEYS = ("self_term", "beta", "pos_embedding")


def read_variant(path: str | Path) -> dict[str, Any]:
    """The GIWT variant chosen on validation accuracy, from the ablation's choice file (JSON
    with a ``variant`` object of :data:`VARIANT_KEYS`), checked like any model option.

    Raises:
        ConfigError: a missing or unreadable file, or a variant with other keys or a bad
            value; the message names the file and the field.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(
            f"model.variant_file={path} does not exist: the workflow's "
            f"giwt_ablation rule writes it (snakemake -j2 {path})"
        )
    try:
        choice = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ConfigError(f"model.variant_file={path}: not a JSON choice file ({err})") from err
    variant = choice.get("variant") if isinstance(choice, dict) else None
    if not isinstance(variant, dict) or set(variant) != set(VARIANT_KEYS):
        raise ConfigError(
            f"model.variant_file={path}: field 'variant' must be an object with "
            f"exactly the keys {', '.join(VARIANT_KEYS)}, got {variant!r}"
        )
    try:
        validate_model_cfg(variant)
    except ConfigError as err:
        raise ConfigError(f"model.variant_file={path}: {err}") from err
    return dict(variant)


def resolve_variant(model_cfg: Mapping[str, Any]) -> dict[str, Any]:
    """``model_cfg`` with its ``variant_file`` (``model=giwt_best``) replaced by the variant
    it names, so that the network and its checkpoint hold concrete options only.
    """
    cfg = dict(model_cfg)
    path = cfg.pop("variant_file", None)
    if path is not None:
        cfg.update(read_variant(path))
    return cfg
