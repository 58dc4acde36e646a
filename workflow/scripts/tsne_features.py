"""Snakemake: the four feature sets of a trained GIWT on a test split (t-SNE input)."""

from giwt.config import script_config
from giwt.report.entry_points import tsne_features_file

cfg = script_config(snakemake)  # noqa: F821
tsne_features_file(
    cfg,
    snakemake.input.checkpoint,
    [snakemake.input.test],  # noqa: F821
    snakemake.output.npz,
)  # noqa: F821
