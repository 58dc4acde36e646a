"""Snakemake: the fusion-oracle table (agreement of own, neighbours' and team maps with the
label, gains and flips, per dataset and task) from the per-dataset oracle files.
"""

from giwt.config import script_config
from giwt.report import write_table
from giwt.report.fusion_oracle import fusion_oracle

cfg = script_config(snakemake)
frame, tex = fusion_oracle(
    dict(zip(snakemake.params.datasets, snakemake.input.turns, strict=True)),
    unknown=str(cfg.fusion.oracle.unknown),
    profile=cfg.profile,
    n_boot=int(cfg.report.bootstrap),
    seed=int(cfg.seed),
)
write_table(snakemake.output.tex, frame, tex)
