"""Snakemake: the plumbing check's table, test accuracy with the label teammate beside
Table I's and against the threshold (docs/design.md#plumbing-check).
"""

from giwt.config import script_config
from giwt.report import write_table
from giwt.report.fusion_plumbing import plumbing_table

cfg = script_config(snakemake)
inp = snakemake.input
frame, tex = plumbing_table(
    inp.metrics,
    inp.table1,
    inp.test,
    threshold=float(cfg.fusion.plumbing.threshold),
    profile=cfg.profile,
    n_boot=int(cfg.report.bootstrap),
    seed=int(cfg.seed),
)
write_table(snakemake.output.tex, frame, tex)
