"""Snakemake: results/paper/main.tex, inputting every table and including every figure."""

from giwt.config import script_config
from giwt.report.entry_points import build_paper

cfg = script_config(snakemake)  # noqa: F821
figures = dict(zip(snakemake.params.figure_names, snakemake.input.figures, strict=True))  # noqa: F821
verdicts = (snakemake.input.paired_csv, snakemake.input.table2_csv)  # noqa: F821
build_paper(
    cfg,
    snakemake.input.tables,
    figures,
    snakemake.input.manifests,  # noqa: F821
    snakemake.output.tex,
    verdicts,
)  # noqa: F821
