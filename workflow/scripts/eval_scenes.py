"""Snakemake: the evaluation maps of one task, seeds disjoint from training.

See docs/design.md#planner-and-rollouts.
"""

from giwt.config import script_config
from giwt.sim.evaluate import generate_eval_scenes_atomic

cfg = script_config(snakemake)  # noqa: F821
generate_eval_scenes_atomic(cfg, snakemake.wildcards.task, snakemake.output.scenes)  # noqa: F821
