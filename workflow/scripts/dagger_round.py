"""Snakemake: one DAgger round of a pool: roll the previous policy out, label, aggregate.

See docs/design.md#dagger.
"""

from giwt.config import script_config
from giwt.imitation.dagger import dagger_round_tracked, pool_members

cfg = script_config(snakemake)  # noqa: F821
members = pool_members(cfg, snakemake.wildcards.data)  # noqa: F821
dagger_round_tracked(
    cfg,
    snakemake.wildcards.data,  # noqa: F821
    int(snakemake.wildcards.round),  # noqa: F821
    cfg.model.name,
    snakemake.input.checkpoint,  # noqa: F821
    dict(zip(members, snakemake.input.scenes, strict=True)),  # noqa: F821
    snakemake.params.previous,  # noqa: F821
    snakemake.output.root,  # noqa: F821
)
