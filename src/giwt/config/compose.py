"""Composing the config: ``conf/`` with Hydra overrides, resolved and validated.

Scripts, the Snakefile and the tests compose through :func:`compose_cfg`; apps use
``@hydra.main`` on the same directory. :func:`validate_cfg` refuses bad values before any
heavy work starts.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

from omegaconf import DictConfig, OmegaConf

import giwt.config.fusion_checks  # noqa: F401 - registers the fusion study's section checks
import giwt.config.stage_checks  # noqa: F401 - registers the stages' section checks
from giwt.config.base import CONF_DIR, ConfigError, available
from giwt.config.checks import SECTION_CHECKS


def compose_cfg(overrides: Sequence[str] = (), validate: bool = True) -> DictConfig:
    """Compose ``conf/config.yaml`` with Hydra override strings, resolve and validate it.

    Args:
        overrides: Hydra overrides, e.g. ``["profile=tiny", "data=ds4"]``.
        validate: run :func:`validate_cfg` on the result.
    """
    import yaml
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException

    overrides = list(overrides)
    profile = _profile_override(overrides)
    if profile is not None and profile not in available("profile"):
        raise ConfigError(
            f"unknown profile {profile!r}: choose one of {', '.join(available('profile'))}"
        )
    if GlobalHydra.instance().is_initialized():
        GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = compose(config_name="config", overrides=overrides)
    except (
        HydraException,
        ValueError,
        yaml.YAMLError,
    ) as err:  # unknown option, bad syntax, bad YAML
        raise ConfigError(f"invalid config override {overrides}: {err}") from err
    OmegaConf.resolve(cfg)
    if validate:
        validate_cfg(cfg)
    return cfg


def _profile_override(overrides: Sequence[str]) -> str | None:
    for item in overrides:
        key, _, value = item.partition("=")
        if key.lstrip("+~") == "profile":
            return value
    return None


def validate_cfg(cfg: DictConfig) -> None:
    """Refuse invalid values with a :class:`ConfigError` naming field and value.

    Every section a job reads has a registered check (:func:`section_check`), so a bad
    value fails ``snakemake -n`` at parse time, before any job runs.
    """
    for section, check in SECTION_CHECKS.items():
        if section in cfg:
            check(cfg)


@functools.lru_cache(maxsize=1)
def default_cfg() -> DictConfig:
    """The repository's default config, composed once and read-only: the one convenience
    for interactive use, demos and tests. Pipeline functions take ``cfg`` and never fall
    back to it.
    """
    cfg = compose_cfg()
    OmegaConf.set_readonly(cfg, True)
    return cfg


def script_config(smk) -> DictConfig:
    """Set up a Snakemake script: stderr and logging to its log, then the config.

    ``smk`` is the ``snakemake`` object; the config comes from ``smk.params.overrides``.
    """
    import logging
    import sys

    if smk.log:
        sys.stderr = open(smk.log[0], "w", buffering=1)  # noqa: SIM115 (lives with the job)
    logging.basicConfig(
        stream=sys.stderr,
        level=logging.INFO,
        format="%(asctime)s %(name)s %(levelname)s: %(message)s",
        force=True,
    )
    overrides = list(getattr(smk.params, "overrides", []))
    logging.getLogger("giwt").info("overrides: %s", overrides)
    return compose_cfg(overrides)
