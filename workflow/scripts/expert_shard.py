"""Snakemake: label the key points of one shard of a dataset's scenes.

See docs/design.md#key-points-and-labels and docs/design.md#expert-datasets.
"""

from giwt.config import script_config
from giwt.data.generate import generate_shard_tracked

cfg = script_config(snakemake)  # noqa: F821
generate_shard_tracked(
    cfg,
    snakemake.wildcards.dataset,  # noqa: F821
    int(snakemake.wildcards.shard),  # noqa: F821
    snakemake.input.scenes,  # noqa: F821
    snakemake.output.shard,  # noqa: F821
)
