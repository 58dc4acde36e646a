"""``python -m giwt.train.seeds``: every seed of ``trainer.seeds`` for one (dataset, model,
variant), trained in one process into ``<run dir>/seed<k>`` (the workflow's training job).
"""

import logging

import hydra
from omegaconf import DictConfig

from giwt.config import CONF_DIR
from giwt.train.__main__ import run_app

log = logging.getLogger("giwt.train")


def _train_all(cfg: DictConfig, run_root: str, group: str | None) -> float:
    from giwt.train.loop import train_seeds

    runs = train_seeds(cfg, run_root, group=group)
    for metrics in runs:
        log.info("seed %d: test_acc=%.4f", metrics["seed"], metrics["test_acc"])
    return sum(m["test_acc"] for m in runs) / len(runs)


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> float:
    """Validate, train every seed, and return their mean test accuracy."""
    return run_app(cfg, _train_all)


if __name__ == "__main__":
    main()
