# The fusion study's results document (results/fusion.md), in the form of the run summary.
# Included after report.smk: its benchmark patterns need every rule defined.


rule fusion_summary:
    # the study's results document: every fusion table, the verdicts, the provenance (run
    # from a clean directory, the benchmark files are the fusion target's jobs only)
    input:
        tables=get_fusion_csvs(
            rules.table1_by_neighbours.output, rules.neighbour_ablation.output,
            BASELINES_OUTPUTS, ORACLE_OUTPUTS, SPLIT_PROTOCOL_OUTPUTS, RCOM_OUTPUTS, PLUMBING_OUTPUTS,
            rules.tsne_knn.output,  # the attention figure's CSV (a row per cell) stays out
            LEAVE_OUTPUTS, CYLINDER_OUTPUTS,
        ),
        paired_csv=rules.table1.output.paired_csv,
    output:
        md=f"{RESULTS}/fusion.md",
        json=f"{RESULTS}/fusion_provenance.json",
    log:
        f"{LOGS}/fusion/fusion_summary.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/fusion_summary.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.fusion_summary:write_fusion_summary"),
        bench_dir=f"{LOGS}/benchmarks",
        bench_patterns=benchmark_regexes(workflow.rules),
    script:
        "../scripts/fusion_summary.py"
