"""Snakemake: results/paper/fusion.tex, the fusion study's tables, figures and verdicts."""

from giwt.config import script_config
from giwt.report.entry_points import build_fusion_paper

smk = snakemake  # noqa: F821
cfg = script_config(smk)
build_fusion_paper(
    cfg,
    smk.input.tables,
    list(zip(smk.input.figures, smk.input.captions, strict=True)),
    smk.input.csvs,
    smk.input.paired_csv,
    smk.output.tex,
)
