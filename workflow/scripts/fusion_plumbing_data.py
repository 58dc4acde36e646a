"""Snakemake: a dataset's three splits, each graph given a teammate whose map carries the
label (docs/design.md#plumbing-check).
"""

from giwt.config import script_config
from giwt.data.plumbing import SPLITS, write_label_splits

cfg = script_config(snakemake)
write_label_splits(
    {split: snakemake.input[split] for split in SPLITS},
    {split: snakemake.output[split] for split in SPLITS},
    mark=int(cfg.fusion.plumbing.mark),
    seed=int(cfg.seed),
)
