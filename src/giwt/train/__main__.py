"""``python -m giwt.train``: the Hydra training app (single runs and ``-m`` multiruns)."""

import logging
import sys
from collections.abc import Callable

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from giwt.config import CONF_DIR, ConfigError, validate_cfg
from giwt.data.dataset import DatasetMismatchError
from giwt.train.checkpoint import CheckpointError

log = logging.getLogger("giwt.train")


def run_app(cfg: DictConfig, job: Callable[[DictConfig, str, str | None], float]) -> float:
    """Validate ``cfg``, then run ``job(cfg, run_dir, group)``; bad input exits 2 with the
    message, not a traceback.
    """
    OmegaConf.resolve(cfg)
    try:
        validate_cfg(cfg)
    except ConfigError as err:
        log.error("%s", err)
        sys.exit(2)
    hc = HydraConfig.get()
    group = cfg.trainer.group
    if group is None and hc.mode == RunMode.MULTIRUN:
        group = f"multirun:{hc.sweep.dir}"  # runs of one sweep share this tag
    try:
        return job(cfg, hc.runtime.output_dir, group)
    except (ConfigError, DatasetMismatchError, CheckpointError) as err:
        log.error("%s", err)  # bad input: a clear message, not a deep traceback
        sys.exit(2)


def _train_one(cfg: DictConfig, run_dir: str, group: str | None) -> float:
    from giwt.train.loop import train

    metrics, _ = train(cfg, run_dir, group=group)
    log.info("test_acc=%.4f", metrics["test_acc"])
    return metrics["test_acc"]


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> float:
    """Validate, train, and return the test accuracy (the metric a sweeper optimises)."""
    return run_app(cfg, _train_one)


if __name__ == "__main__":
    main()
