"""Snakemake: one turn policy on one shard of a task's evaluation maps.

See docs/design.md#planner-and-rollouts.
"""

from giwt.config import script_config
from giwt.sim.evaluate import run_shard_tracked

cfg = script_config(snakemake)  # noqa: F821
w, out = snakemake.wildcards, snakemake.output  # noqa: F821
checkpoint = snakemake.input.checkpoint or None  # noqa: F821
run_shard_tracked(
    cfg,
    w.task,
    w.policy,
    int(w.shard),
    snakemake.input.scenes,  # noqa: F821
    out.episodes,
    out.trajectories,
    checkpoint=checkpoint,
)
