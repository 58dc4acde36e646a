"""Snakemake: merge a planner-key-point dataset's shards into 3:1:1 splits by map.

See docs/design.md#planner-key-points.
"""

from pathlib import Path

from giwt.config import script_config
from giwt.imitation.planner_data import merge_planner_shards_tracked

cfg = script_config(snakemake)  # noqa: F821
merge_planner_shards_tracked(
    cfg,
    snakemake.wildcards.dataset,  # noqa: F821
    list(snakemake.input.shards),  # noqa: F821
    Path(snakemake.output.manifest).parent,  # noqa: F821
)
