"""Build a model from its config group ``conf/model/<name>.yaml`` (docs/design.md#models)."""

from __future__ import annotations

import copy
import functools
import inspect
import logging
from collections.abc import Mapping
from typing import Any

from omegaconf import DictConfig, OmegaConf
from torch import nn

log = logging.getLogger(__name__)

#: Keys that describe a model config but are no constructor argument.
_CONFIG_ONLY_KEYS = ("name",)


def model_names() -> list[str]:
    """The models with a config file in ``conf/model/`` (cnn, gat, giwt, sage)."""
    from giwt.registry import model_names as names

    return names()


def model_cfg(name: str, **overrides: Any) -> dict[str, Any]:
    """The resolved config of model ``name`` with ``overrides`` replacing its keys.

    Raises:
        ValueError: unknown model name (the message lists the valid ones), or an override
            key that the model config does not have.
    """
    names = model_names()
    if name not in names:
        raise ValueError(f"unknown model {name!r}: choose one of {', '.join(names)}")
    cfg = copy.deepcopy(_composed_model_cfg(name))
    unknown = sorted(set(overrides) - set(cfg))
    if unknown:
        raise ValueError(
            f"unknown model config key(s) {', '.join(unknown)} for model {name!r}; "
            f"known keys: {', '.join(sorted(cfg))}"
        )
    cfg.update(overrides)
    return cfg


@functools.lru_cache(maxsize=None)
def _composed_model_cfg(name: str) -> dict[str, Any]:
    """``compose_cfg([f"model={name}"]).model`` as a plain dict, composed once per process."""
    from giwt.config import compose_cfg

    return OmegaConf.to_container(compose_cfg([f"model={name}"]).model, resolve=True)


def build_model(name: str, **overrides: Any) -> nn.Module:
    """Build model ``name`` (cnn | sage | gat | giwt) from ``conf/model/<name>.yaml``.

    Args:
        name: the model config to compose.
        **overrides: replacements for keys of that config, e.g. ``encoder_channels=[4, 8,
            16]`` or ``beta="none"``.

    Raises:
        ValueError: unknown name or override key.
    """
    return build_model_from_cfg(model_cfg(name, **overrides))


def build_model_from_cfg(cfg: Mapping[str, Any] | DictConfig) -> nn.Module:
    """Instantiate the ``_target_`` of a model config (a dict or a ``DictConfig``).

    Strict: every key but ``_target_`` and ``name`` must be a constructor argument of the
    target, so a key that would silently do nothing (``model=cnn model.beta=none``) is
    refused by name.

    Raises:
        ValueError: the config has no ``_target_``, or a key the target does not take.
    """
    from hydra.utils import get_class, instantiate

    from giwt.model_options import resolve_variant

    if isinstance(cfg, DictConfig):
        cfg = OmegaConf.to_container(cfg, resolve=True)
    cfg = resolve_variant(cfg)  # model=giwt_best: the variant the ablation chose on val
    target = cfg.get("_target_")
    if not target:
        raise ValueError(f"model config has no _target_: {cfg}")
    accepted = _constructor_params(get_class(target))
    unused = sorted(
        k for k in cfg if k not in accepted and k not in ("_target_", *_CONFIG_ONLY_KEYS)
    )
    if unused:
        raise ValueError(
            f"model {cfg.get('name', '?')!r} ({target}) takes no config key(s) "
            f"{', '.join(f'model.{k}' for k in unused)}; it takes {', '.join(sorted(accepted))}"
        )
    kwargs = {k: v for k, v in cfg.items() if k in accepted}
    log.info("building model %s: %s", cfg.get("name", "?"), target)
    return instantiate({"_target_": target, **kwargs}, _convert_="all")


def _constructor_params(cls: type) -> set[str]:
    """Keyword names that ``cls(...)`` accepts, following ``**kwargs`` up the MRO."""
    names: set[str] = set()
    for klass in cls.__mro__:
        if "__init__" not in vars(klass):
            continue
        params = inspect.signature(vars(klass)["__init__"]).parameters.values()
        names.update(
            p.name
            for p in params
            if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and p.name != "self"
        )
        if not any(p.kind == p.VAR_KEYWORD for p in params):
            break
    return names - set(_CONFIG_ONLY_KEYS)
