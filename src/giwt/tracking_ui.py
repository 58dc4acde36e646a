"""``python -m giwt.tracking_ui [overrides]``: open the project's MLflow store in ``mlflow ui``.

MLflow 3.18 opens an experiment as GenAI (the "send your first trace" page) unless the
browser asks for model training, and no server option changes that. So this brings the
store's experiment tags up to date (:func:`giwt.tracking.init_store`), prints for each stage
the link to its runs table in the model-training view with its saved view, and starts
``mlflow server`` on ``logger.ui.host:logger.ui.port``. ``--links`` prints the links only.
"""

from __future__ import annotations

import logging
import os
import shutil
import sys
from collections.abc import Sequence

from omegaconf import DictConfig

from giwt.config import ConfigError, compose_cfg
from giwt.tracking import init_store, runs_url

log = logging.getLogger("giwt.tracking_ui")


def links(cfg: DictConfig) -> dict[str, str]:
    """The runs-table link of each stage's experiment (the store's tags updated first)."""
    ids = init_store(cfg)
    base = f"http://{cfg.logger.ui.host}:{cfg.logger.ui.port}"
    return {
        stage: runs_url(base, exp_id, stage, cfg)
        for stage, exp_id in zip(cfg.logger.experiments, ids, strict=True)
    }


def server_command(cfg: DictConfig) -> list[str]:
    """The ``mlflow server`` command line serving the store on the configured address."""
    return [
        "mlflow",
        "server",
        "--backend-store-uri",
        cfg.logger.tracking_uri,
        "--host",
        str(cfg.logger.ui.host),
        "--port",
        str(cfg.logger.ui.port),
    ]


def main(argv: Sequence[str] | None = None) -> int:
    """Print the links and, without ``--links``, replace this process by the server."""
    args = list(sys.argv[1:] if argv is None else argv)
    only_links = "--links" in args
    try:
        cfg = compose_cfg([a for a in args if a != "--links"])
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for stage, url in links(cfg).items():
        print(f"{cfg.logger.experiments[stage]:<12} {url}")
    if only_links:
        return 0
    if shutil.which("mlflow") is None:
        print("error: the mlflow command is not on PATH", file=sys.stderr)
        return 2
    cmd = server_command(cfg)
    print(" ".join(cmd), flush=True)
    os.execvp(cmd[0], cmd)
    return 0  # not reached


if __name__ == "__main__":
    sys.exit(main())
