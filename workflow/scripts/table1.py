"""Snakemake: Table I (test accuracy per model and dataset) from the training runs' metrics."""

from giwt.config import script_config
from giwt.report import table1, write_table

cfg = script_config(snakemake)  # noqa: F821
frame, tex = table1(snakemake.input.metrics, profile=cfg.profile)  # noqa: F821
write_table(snakemake.output.tex, frame, tex)  # noqa: F821
