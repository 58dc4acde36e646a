"""Snakemake: Tables II and III (with CSVs) from the rollout episodes (SPEC 6-7)."""

from giwt.config import script_config
from giwt.report.rollouts import write_rollout_tables

cfg = script_config(snakemake)  # noqa: F821
write_rollout_tables(cfg, snakemake.input.episodes, snakemake.output)  # noqa: F821
