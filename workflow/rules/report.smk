# Report stage (docs/design.md#experiments-and-outputs): figures from saved data, t-SNE, the
# LaTeX paper and its PDF.
# Every figure comes from the registry giwt.report.figure_registry: one rule draws any of them.
# The run summary (rule summary) comes last: every table as Markdown, with the provenance.


rule figure:
    input:
        unpack(get_figure_inputs),
    output:
        pdf=f"{RESULTS}/figures/{{figure}}.pdf",
        png=report(f"{RESULTS}/figures/{{figure}}.png", caption="../report/figure.rst", category="Figures"),
    log:
        f"{LOGS}/report/figure_{{figure}}.log",
    benchmark:
        f"{LOGS}/benchmarks/report/figure_{{figure}}.tsv"
    params:
        overrides=get_overrides(),
        digest=get_figure_digest,
        caption=get_figure_caption,
    script:
        "../scripts/figure.py"


rule tsne_features:
    input:
        checkpoint=get_tsne_checkpoint(),
        test=get_tsne_split(),
    output:
        npz=f"{RESULTS}/figures/tsne_features.npz",
    log:
        f"{LOGS}/report/tsne_features.log",
    benchmark:
        f"{LOGS}/benchmarks/report/tsne_features.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.entry_points:tsne_features_file"),
    script:
        "../scripts/tsne_features.py"


rule figures:
    # Every table and figure; after `snakemake --forcerun figure table1 rollout_tables
    # fov_sweep` it redraws them all from the saved results alone.
    input:
        rules.table1.output,
        rules.giwt_ablation.output,
        rules.rollout_tables.output,
        rules.fov_sweep.output,
        get_figure_files(),
    output:
        done=touch(f"{RESULTS}/figures/.all"),
    log:
        f"{LOGS}/report/figures.log",
    benchmark:
        f"{LOGS}/benchmarks/report/figures.tsv"
    shell:
        "echo 'every table and figure drawn' > {log}"


rule paper_tex:
    input:
        tables=get_paper_tables(),
        figures=get_paper_figures(),
        manifests=get_manifests(),
        paired_csv=rules.table1.output.paired_csv,
        table2_csv=rules.rollout_tables.output.table2_csv,
    output:
        tex=f"{RESULTS}/paper/main.tex",
    log:
        f"{LOGS}/report/paper_tex.log",
    benchmark:
        f"{LOGS}/benchmarks/report/paper_tex.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.entry_points:build_paper"),
        figure_names=list(FIGURES),
    script:
        "../scripts/paper_tex.py"


rule paper:
    input:
        tex=rules.paper_tex.output.tex,
        latexmk=get_latexmk,
    output:
        pdf=f"{RESULTS}/paper/main.pdf",
    log:
        f"{LOGS}/report/paper.log",
    benchmark:
        f"{LOGS}/benchmarks/report/paper.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.paper:compile_paper"),
    script:
        "../scripts/paper_pdf.py"


from giwt.report.summary import benchmark_regexes


rule summary:
    # The last job of the run: every other target of `all` is an input (`run`), so the
    # benchmark file of every other job exists when it runs. Those files are read from the
    # logs directory, not declared as inputs: their paths depend on every rule's wildcards,
    # and each job writes its own after its outputs. Each file's rule is the one whose
    # benchmark path matches it (bench_patterns: this file is included last, so every rule
    # with a benchmark is defined here).
    input:
        tables=[rules.table1.output.csv, rules.table1.output.paired_csv,
                rules.giwt_ablation.output.csv, rules.rollout_tables.output.table2_csv,
                rules.rollout_tables.output.table3_csv, rules.table4.output.csv,
                rules.fov_sweep.output.csv],
        paired_csv=rules.table1.output.paired_csv,
        table2_csv=rules.rollout_tables.output.table2_csv,
        run=get_final_output(),
    output:
        md=f"{RESULTS}/summary.md",
        json=f"{RESULTS}/provenance.json",
    log:
        f"{LOGS}/report/summary.log",
    benchmark:
        f"{LOGS}/benchmarks/report/summary.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.summary:write_summary"),
        bench_dir=f"{LOGS}/benchmarks",
        bench_patterns=benchmark_regexes(workflow.rules),
    script:
        "../scripts/summary.py"
