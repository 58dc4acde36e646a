"""Snakemake: draw one registry figure (wildcards.figure) from saved data as PDF and PNG."""

from giwt.config import script_config
from giwt.report.entry_points import draw_figure

cfg = script_config(snakemake)  # noqa: F821
draw_figure(
    cfg,
    snakemake.wildcards.figure,
    snakemake.output.pdf,  # noqa: F821
    dict(snakemake.input.items()),
)  # noqa: F821
