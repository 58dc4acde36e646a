"""Snakemake: one turn policy on every arena map, all robots moving (Table IV)."""

from giwt.config import script_config
from giwt.sim.arena import run_arena_tracked

cfg = script_config(snakemake)  # noqa: F821
out = snakemake.output  # noqa: F821
run_arena_tracked(
    cfg,
    snakemake.wildcards.policy,
    snakemake.input.scenes,  # noqa: F821
    out.episodes,
    out.trajectories,
    checkpoint=snakemake.input.checkpoint or None,
)  # noqa: F821
