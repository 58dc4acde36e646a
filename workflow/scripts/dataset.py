"""Snakemake: merge a dataset's shards into 3:1:1 splits by map with a manifest.

See docs/design.md#expert-datasets.
"""

from pathlib import Path

from giwt.config import script_config
from giwt.data.generate import merge_shards_tracked

cfg = script_config(snakemake)  # noqa: F821
merge_shards_tracked(
    cfg,
    snakemake.wildcards.dataset,  # noqa: F821
    list(snakemake.input.shards),  # noqa: F821
    Path(snakemake.output.manifest).parent,  # noqa: F821
)
