# Fusion study (docs/design.md#neighbour-strata, docs/design.md#neighbour-ablation): when
# does fusing the teammates' maps help? Built by the `fusion` target (Snakefile), not by
# `all`; no new training, only the Table I runs' test predictions and checkpoints read
# against their test splits.


rule table1_by_neighbours:
    input:
        metrics=get_table1_metrics(),
        tests=expand(rules.dataset.output.test, dataset=DATASETS, fov=get_fov_tag()),
    output:
        tex=f"{RESULTS}/tables/table1_by_neighbours.tex",
        csv=report(f"{RESULTS}/tables/table1_by_neighbours.csv", caption="../report/table1_by_neighbours.rst", category="Fusion"),
    log:
        f"{LOGS}/fusion/table1_by_neighbours.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/table1_by_neighbours.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.fusion:table1_by_neighbours"),
        datasets=DATASETS,
    script:
        "../scripts/table1_by_neighbours.py"


#: The Table I runs of the graph models (report.models but the CNN) that the ablation
#: re-scores, and the fusion baselines' runs on their datasets (fusion_baselines.smk).
GRAPH_RUNS = dict(
    data=DATASETS,
    model=[m for m in CFG.report.models if m != "cnn"],
    seed=list(CFG.trainer.seeds),
)
ABLATED_MODELS = GRAPH_RUNS["model"] + list(BASELINES.models)


rule neighbour_ablation:
    # docs/design.md#neighbour-ablation: the graph models' checkpoints re-scored on their
    # test splits without, and with swapped, teammates' maps (the training splits' node
    # counts give the batches of trainer.batching=nodes, as in the training's test pass)
    input:
        metrics=expand(TRAIN_METRICS, **GRAPH_RUNS) + expand(TRAIN_METRICS, **get_baseline_runs(False)),
        checkpoints=expand(TRAIN_CHECKPOINT, **GRAPH_RUNS)
        + expand(TRAIN_CHECKPOINT, **get_baseline_runs(False)),
        tests=expand(rules.dataset.output.test, dataset=DATASETS, fov=get_fov_tag()),
        trains=expand(rules.dataset.output.train, dataset=DATASETS, fov=get_fov_tag()),
    output:
        tex=f"{RESULTS}/tables/neighbour_ablation.tex",
        csv=report(f"{RESULTS}/tables/neighbour_ablation.csv", caption="../report/neighbour_ablation.rst", category="Fusion"),
    log:
        f"{LOGS}/fusion/neighbour_ablation.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/neighbour_ablation.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.neighbour_ablation:neighbour_ablation"),
        datasets=DATASETS,
        models=ABLATED_MODELS,
    script:
        "../scripts/neighbour_ablation.py"

