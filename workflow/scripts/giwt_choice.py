"""Snakemake: the GIWT variant chosen on validation accuracy, the choice file of giwt_best."""

from giwt.config import script_config
from giwt.report.ablation import write_ablation_choice

cfg = script_config(snakemake)
write_ablation_choice(cfg, snakemake.input.metrics, snakemake.output.choice)
