"""Snakemake: the Table IV arena maps (world and robots from conf/arena), seeds disjoint."""

from giwt.config import script_config
from giwt.sim.arena import generate_arena_scenes_atomic

cfg = script_config(snakemake)  # noqa: F821
generate_arena_scenes_atomic(cfg, snakemake.output.scenes)  # noqa: F821
