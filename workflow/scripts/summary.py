"""Snakemake: results/summary.md (tables, verdicts, provenance) and results/provenance.json."""

from giwt.config import script_config
from giwt.report.summary import write_summary

smk = snakemake  # noqa: F821
cfg = script_config(smk)
write_summary(
    cfg,
    smk.input.tables,
    verdict_csvs=(smk.input.paired_csv, smk.input.table2_csv),
    out_md=smk.output.md,
    out_json=smk.output.json,
    source_dir=smk.scriptdir,  # git runs in the workflow's own sources
    bench_dir=smk.params.bench_dir,
    patterns=smk.params.bench_patterns,
    skip=[smk.rule],
)  # its own benchmark is an earlier run's
