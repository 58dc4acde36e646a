"""Snakemake: the GIWT ablation table, the cell chosen on validation accuracy marked."""

from giwt.config import script_config
from giwt.report.ablation import write_ablation

cfg = script_config(snakemake)  # noqa: F821
write_ablation(cfg, snakemake.input.metrics, snakemake.output)  # noqa: F821
