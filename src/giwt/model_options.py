"""The GIWT layer's option names and their parse-time check (SPEC D9, D11).

It lives beside :mod:`giwt.config` (the common stage) and imports no torch, so that
:func:`giwt.config.validate_cfg`, and with it the Snakefile's parse, can refuse a bad
model option before any job starts without importing the models stage.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from giwt.config import BETA_VARIANTS, ConfigError

#: SPEC D11: how node i's own feature enters its output.
SELF_TERMS = ("paper", "skip", "root")
#: SPEC D9 formulas, plus ``learned`` (the paper's formula times a learnable scalar, D11).
GIWT_BETAS = (*BETA_VARIANTS, "learned")


def validate_model_cfg(model_cfg: Mapping[str, Any]) -> None:
    """Refuse an unknown ``self_term`` or ``beta``, or a non-boolean ``pos_embedding``.

    Keys a model config does not have (the CNN has no ``beta``) are not checked.

    Args:
        model_cfg: the ``model`` section of a composed config (a dict or a DictConfig).

    Raises:
        ConfigError: the message names the field ``model.<key>``, the value and the
            valid choices.
    """
    for key, allowed, spec in (("self_term", SELF_TERMS, "SPEC D11"),
                               ("beta", GIWT_BETAS, "SPEC D9, D11")):
        if key in model_cfg and model_cfg[key] not in allowed:
            raise ConfigError(f"config field model.{key}={model_cfg[key]!r}: must be one of "
                              f"{', '.join(allowed)} ({spec})")
    if "pos_embedding" in model_cfg and not isinstance(model_cfg["pos_embedding"], bool):
        raise ConfigError(f"config field model.pos_embedding={model_cfg['pos_embedding']!r}: "
                          "must be true or false")
