"""Snakemake: the giwt_attention figure and CSV (GIWT's mean alpha + beta by neighbour cell)
from the Table I runs' checkpoints and their test splits.
"""

from giwt.config import script_config
from giwt.report.attention import giwt_attention
from giwt.report.entry_points import stem_of

cfg = script_config(snakemake)
inp, out = snakemake.input, snakemake.output
giwt_attention(
    cfg,
    inp.metrics,
    dict(zip(snakemake.params.datasets, inp.tests, strict=True)),
    stem=stem_of(out.pdf),
    csv_path=out.csv,
)
