"""Snakemake: label the planner's own key points on one shard of a dataset's maps.

See docs/design.md#planner-key-points.
"""

from giwt.config import script_config
from giwt.imitation.planner_data import generate_planner_shard_tracked

cfg = script_config(snakemake)  # noqa: F821
generate_planner_shard_tracked(
    cfg,
    snakemake.wildcards.dataset,  # noqa: F821
    int(snakemake.wildcards.shard),  # noqa: F821
    snakemake.input.scenes,  # noqa: F821
    snakemake.output.shard,  # noqa: F821
)
