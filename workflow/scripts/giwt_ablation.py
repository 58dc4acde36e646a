"""Snakemake: the GIWT ablation table and the variant chosen on validation accuracy."""

from giwt.config import script_config
from giwt.report.ablation import write_ablation

cfg = script_config(snakemake)  # noqa: F821
write_ablation(cfg, snakemake.input.metrics, snakemake.output)  # noqa: F821
