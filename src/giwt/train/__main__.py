"""``python -m giwt.train``: the Hydra training app (single runs and ``-m`` multiruns)."""

import logging

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from giwt.config import CONF_DIR, validate_cfg

log = logging.getLogger("giwt.train")


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> float:
    """Validate, train, and return the test accuracy (the metric a sweeper optimises)."""
    from giwt.train.loop import train

    OmegaConf.resolve(cfg)
    validate_cfg(cfg)
    hc = HydraConfig.get()
    group = cfg.trainer.group
    if group is None and hc.mode == RunMode.MULTIRUN:
        group = f"multirun:{hc.sweep.dir}"  # runs of one sweep share this tag
    metrics, _ = train(cfg, hc.runtime.output_dir, group=group)
    log.info("test_acc=%.4f", metrics["test_acc"])
    return metrics["test_acc"]


if __name__ == "__main__":
    main()
