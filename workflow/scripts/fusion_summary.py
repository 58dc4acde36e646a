"""Snakemake: results/fusion.md (the fusion tables, verdicts, provenance) and its JSON."""

from giwt.config import script_config
from giwt.report.fusion_summary import write_fusion_summary

smk = snakemake  # noqa: F821
cfg = script_config(smk)
write_fusion_summary(
    cfg,
    smk.input.tables,
    paired_csv=smk.input.paired_csv,
    out_md=smk.output.md,
    out_json=smk.output.json,
    source_dir=smk.scriptdir,  # git runs in the workflow's own sources
    bench_dir=smk.params.bench_dir,
    patterns=smk.params.bench_patterns,
    skip=[smk.rule],
)  # its own benchmark is an earlier run's
