"""Snakemake: the split-protocol table (test accuracy and each model minus CNN, split by
map and by sample) from the Table I runs, the runs on the datasets split by sample, and
both protocols' train and test splits.
"""

from giwt.config import SPLIT_BY, script_config
from giwt.report import write_table
from giwt.report.split_protocol import ProtocolRuns, split_protocol

cfg = script_config(snakemake)  # noqa: F821
inp, sp = snakemake.input, cfg.fusion.split_protocol  # noqa: F821
datasets = list(sp.datasets)  # the order in which the workflow lists each protocol's splits
protocols = {
    p: ProtocolRuns(
        inp[f"{p}_metrics"],
        dict(zip(datasets, inp[f"{p}_trains"], strict=True)),
        dict(zip(datasets, inp[f"{p}_tests"], strict=True)),
    )
    for p in SPLIT_BY
}
frame, tex = split_protocol(
    protocols,
    models=list(sp.models),
    profile=cfg.profile,
    n_boot=int(cfg.report.bootstrap),
    seed=int(cfg.seed),
)
write_table(snakemake.output.tex, frame, tex)  # noqa: F821
