# The fusion study's results: results/fusion.md, in the form of the run summary, and the
# results document results/paper/fusion.{tex,pdf}, in the form of the paper's.
# Included after report.smk: its benchmark patterns need every rule defined.

#: The outputs of every part of the study whose tables the summary and the document show
#: (the attention figure's CSV, a row per cell, is a figure's data, not a table).
FUSION_PARTS = [
    rules.table1_by_neighbours.output, rules.neighbour_ablation.output, BASELINES_OUTPUTS,
    ORACLE_OUTPUTS, SPLIT_PROTOCOL_OUTPUTS, RCOM_OUTPUTS, PLUMBING_OUTPUTS, rules.tsne_knn.output,
    LEAVE_OUTPUTS, CYLINDER_OUTPUTS,
]
#: The study's figures in the document, each with its report caption.
FUSION_FIGURES = {
    rules.fusion_vs_rcom.output.pdf: "fusion_vs_rcom.rst",
    rules.giwt_attention.output.pdf: "giwt_attention.rst",
}


rule fusion_summary:
    # the study's results document: every fusion table, the verdicts, the provenance (run
    # from a clean directory, the benchmark files are the fusion target's jobs only)
    input:
        tables=get_fusion_files(".csv", FUSION_PARTS),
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


rule fusion_paper_tex:
    input:
        tables=get_fusion_files(".tex", FUSION_PARTS),
        figures=list(FUSION_FIGURES),
        captions=[os.path.join(workflow.basedir, "workflow", "report", c) for c in FUSION_FIGURES.values()],
        csvs=get_fusion_files(".csv", FUSION_PARTS),
        paired_csv=rules.table1.output.paired_csv,
    output:
        tex=f"{RESULTS}/paper/fusion.tex",
    log:
        f"{LOGS}/fusion/fusion_paper_tex.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/fusion_paper_tex.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.entry_points:build_fusion_paper"),
    script:
        "../scripts/fusion_paper_tex.py"


use rule paper as fusion_paper with:
    input:
        tex=rules.fusion_paper_tex.output.tex,
        latexmk=get_latexmk,
    output:
        pdf=f"{RESULTS}/paper/fusion.pdf",
    log:
        f"{LOGS}/fusion/fusion_paper.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/fusion_paper.tsv"
