"""Snakemake: Tables II and III (with CSVs) from the rollouts and checkpoint metrics."""

from giwt.config import script_config
from giwt.report.rollouts import offline_inputs, write_rollout_tables

cfg = script_config(snakemake)  # noqa: F821
offline = offline_inputs(snakemake.params.offline_keys, snakemake.input.offline)  # noqa: F821
write_rollout_tables(cfg, snakemake.input.episodes, snakemake.output, offline)  # noqa: F821
