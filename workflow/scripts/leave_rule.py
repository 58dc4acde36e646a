"""Snakemake: the fixed-turn policies under the paper's leave rule alone beside ours (SR,
APL and the paired APL reduction), from both rules' rollouts on the same maps.
"""

from giwt.config import script_config
from giwt.report import write_table
from giwt.report.leave_rule import leave_rule_table

cfg = script_config(snakemake)
inp, out = snakemake.input, snakemake.output
frame, tex = leave_rule_table(
    inp.ours, inp.paper, profile=cfg.profile, n_boot=int(cfg.report.bootstrap), seed=int(cfg.seed)
)
write_table(out.tex, frame, tex)
