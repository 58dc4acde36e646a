"""Snakemake: the fusion baselines' Table I (test accuracy with intervals, and the test
splits' nodes per graph and left share) and each one minus CNN, paired, from their runs'
metrics and test predictions and Table I's CNN runs on the same datasets.
"""

from giwt.config import script_config
from giwt.report import table1, write_table
from giwt.report.tables import table1_paired

cfg = script_config(snakemake)
files, out = snakemake.input.metrics, snakemake.output
boot = {"profile": cfg.profile, "n_boot": int(cfg.report.bootstrap), "seed": int(cfg.seed)}
title = "Fairer graph baselines and early fusion beside CNN. "
frame, tex = table1(
    files, manifests=snakemake.input.manifests, label="table:fusion_baselines", title=title, **boot
)
write_table(out.tex, frame, tex)
paired, paired_tex = table1_paired(
    files, label="table:fusion_baselines_paired", title=title, **boot
)
write_table(out.paired_tex, paired, paired_tex)
