"""Snakemake: create the MLflow store and its experiments once, before parallel jobs."""

from pathlib import Path

from giwt.config import script_config
from giwt.tracking import init_store

cfg = script_config(snakemake)  # noqa: F821
ids = init_store(cfg)
Path(snakemake.output.ready).write_text(f"{cfg.logger.tracking_uri}\n{ids}\n")  # noqa: F821
