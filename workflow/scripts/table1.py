"""Snakemake: Table I (test accuracy per model and dataset, with intervals, and the test
splits' nodes per graph and left share) and the paired table (each model minus CNN) from
the training runs' metrics and test predictions and the dataset manifests.
"""

from giwt.config import script_config
from giwt.report import table1, write_table
from giwt.report.tables import table1_paired

cfg = script_config(snakemake)  # noqa: F821
files, out = snakemake.input.metrics, snakemake.output  # noqa: F821
boot = {"profile": cfg.profile, "n_boot": int(cfg.report.bootstrap), "seed": int(cfg.seed)}
frame, tex = table1(files, manifests=snakemake.input.manifests, **boot)  # noqa: F821
write_table(out.tex, frame, tex)
paired, paired_tex = table1_paired(files, **boot)
write_table(out.paired_tex, paired, paired_tex)
