# Fusion study, features and attention (docs/design.md#features-and-attention): how well the
# label separates at each depth of the t-SNE features (k-NN), and the weight alpha + beta
# that the Table I GIWT checkpoints give each neighbour cell. No training.


rule tsne_knn:
    input:
        # the t-SNE figure's features (rule tsne_features of report.smk, included later)
        features=get_tsne_features,
    output:
        tex=f"{RESULTS}/tables/tsne_knn.tex",
        csv=report(f"{RESULTS}/tables/tsne_knn.csv", caption="../report/tsne_knn.rst", category="Fusion"),
    log:
        f"{LOGS}/fusion/tsne_knn.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/tsne_knn.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.tsne_knn:tsne_knn"),
    script:
        "../scripts/tsne_knn.py"


rule giwt_attention:
    # the graph models' Table I runs (GRAPH_RUNS, workflow/rules/fusion.smk); the job keeps
    # those whose checkpoint has a GIWT layer
    input:
        metrics=expand(TRAIN_METRICS, **GRAPH_RUNS),
        checkpoints=expand(TRAIN_CHECKPOINT, **GRAPH_RUNS),
        tests=expand(rules.dataset.output.test, dataset=DATASETS, fov=get_fov_tag()),
    output:
        pdf=f"{RESULTS}/figures/giwt_attention.pdf",
        png=report(f"{RESULTS}/figures/giwt_attention.png", caption="../report/giwt_attention.rst", category="Fusion"),
        csv=f"{RESULTS}/figures/giwt_attention.csv",
    log:
        f"{LOGS}/fusion/giwt_attention.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/giwt_attention.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.attention:giwt_attention"),
        datasets=DATASETS,
    script:
        "../scripts/giwt_attention.py"


#: The outputs that the `fusion` target builds from this file.
FEATURES_OUTPUTS = [*rules.tsne_knn.output, *rules.giwt_attention.output]
