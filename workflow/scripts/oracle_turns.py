"""Snakemake: the fusion oracle's turns of one dataset's test graphs from own, neighbours'
and team scans (docs/design.md#fusion-oracle).
"""

from giwt.config import script_config
from giwt.report.fusion_oracle import oracle_turns

cfg = script_config(snakemake)
inp = snakemake.input
oracle_turns(cfg, inp.scenes, inp.test, snakemake.output.turns)
