"""Snakemake: the model-input figure (paper Fig. 3b) from a saved test split, PDF and PNG."""

from giwt.config import script_config
from giwt.report.model_input import plot_model_input
from giwt.report.pipeline import stem_of

cfg = script_config(snakemake)  # noqa: F821
plot_model_input(snakemake.input.split, stem_of(snakemake.output.pdf),  # noqa: F821
                 formats=list(cfg.report.formats))
