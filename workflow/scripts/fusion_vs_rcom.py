"""Snakemake: the fusion_vs_rcom figure and CSV (each graph model's paired gain over CNN, and
the oracle's gain from the neighbours' scans, against the communication radius).
"""

from giwt.config import script_config
from giwt.report.entry_points import stem_of
from giwt.report.fusion_rcom import fusion_vs_rcom

cfg = script_config(snakemake)
inp, out = snakemake.input, snakemake.output
fusion_vs_rcom(
    inp.metrics,
    snakemake.params.split_keys,
    inp.tests,
    stem=stem_of(out.pdf),
    csv_path=out.csv,
    formats=list(cfg.report.formats),
    oracle_files=inp.oracle,
    n_boot=int(cfg.report.bootstrap),
    seed=int(cfg.seed),
)
