"""Snakemake: Table I by neighbour strata (each graph model minus CNN per neighbour count
and position) from the Table I runs' test predictions and their test splits.
"""

from giwt.config import script_config
from giwt.report import write_table
from giwt.report.fusion import table1_by_neighbours

cfg = script_config(snakemake)
inp, out = snakemake.input, snakemake.output
frame, tex = table1_by_neighbours(
    inp.metrics,
    dict(zip(snakemake.params.datasets, inp.tests, strict=True)),
    models=list(cfg.report.models),
    profile=cfg.profile,
    n_boot=int(cfg.report.bootstrap),
    seed=int(cfg.seed),
)
write_table(out.tex, frame, tex)
