# Report stage (SPEC 7): figures from saved data, t-SNE, the LaTeX paper and its PDF.
# Every figure comes from the registry giwt.report.figure_registry: one rule draws any of them.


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
