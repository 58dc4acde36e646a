"""Snakemake: the neighbour ablation (each graph model's test accuracy as trained, without
neighbours and with swapped neighbour maps) from the Table I runs' checkpoints and test
splits.
"""

from giwt.config import script_config
from giwt.report import write_table
from giwt.report.neighbour_ablation import neighbour_ablation

cfg = script_config(snakemake)
inp, out, datasets = snakemake.input, snakemake.output, snakemake.params.datasets
frame, tex = neighbour_ablation(
    inp.metrics,
    dict(zip(datasets, inp.tests, strict=True)),
    train_splits=dict(zip(datasets, inp.trains, strict=True)),
    models=list(snakemake.params.models),
    profile=cfg.profile,
    n_boot=int(cfg.report.bootstrap),
    seed=int(cfg.seed),
    batching=str(cfg.trainer.batching),
    threads=int(cfg.trainer.threads),
)
write_table(out.tex, frame, tex)
