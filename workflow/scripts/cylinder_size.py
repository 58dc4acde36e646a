"""Snakemake: the cylinder maps' Table I under both readings of the cylinder size (runs on
the radius data beside the Table I runs), with each model minus CNN and the splits' sizes.
"""

from giwt.config import script_config
from giwt.report import write_table
from giwt.report.cylinder_size import cylinder_size_table

cfg = script_config(snakemake)
inp, out = snakemake.input, snakemake.output
frame, tex = cylinder_size_table(
    inp.radius,
    inp.diameter,
    radius_manifests=inp.radius_manifests,
    diameter_manifests=inp.diameter_manifests,
    profile=cfg.profile,
    n_boot=int(cfg.report.bootstrap),
    seed=int(cfg.seed),
)
write_table(out.tex, frame, tex)
