"""Snakemake: Table IV (APL per arena map and policy, .tex and .csv) from the arena rollouts."""

from giwt.config import script_config
from giwt.report.arena_table import write_table4

cfg = script_config(snakemake)  # noqa: F821
write_table4(cfg, snakemake.input.episodes, snakemake.output.tex)  # noqa: F821
