"""Snakemake: draw one figure (params.figure) from saved data as PDF and PNG."""

from giwt.config import script_config
from giwt.report.pipeline import draw_figure, figure_inputs

cfg = script_config(snakemake)  # noqa: F821
inputs = figure_inputs(snakemake.params.figure, snakemake.input, cfg)  # noqa: F821
draw_figure(cfg, snakemake.params.figure, snakemake.output.pdf, **inputs)  # noqa: F821
