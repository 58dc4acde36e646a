# Fusion study, the plumbing check (docs/design.md#plumbing-check): every graph of one
# dataset given a teammate whose map carries the label; the graph model must then reach
# fusion.plumbing.threshold, and the CNN, which sees node 0 only, stays near Table I.


rule plumbing_data:
    # the dataset's three splits with the label teammate, in their own data directory
    input:
        ready=rules.mlflow_init.output.ready,
        train=rules.dataset.output.train,
        test=rules.dataset.output.test,
        val=rules.dataset.output.val,
    output:
        train=f"{DATA}/plumbing/datasets/{{dataset}}/{{fov}}/train.npz",
        test=f"{DATA}/plumbing/datasets/{{dataset}}/{{fov}}/test.npz",
        val=f"{DATA}/plumbing/datasets/{{dataset}}/{{fov}}/val.npz",
    log:
        f"{LOGS}/fusion/plumbing_data_{{dataset}}_{{fov}}.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/plumbing_data_{{dataset}}_{{fov}}.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.data.plumbing:write_label_splits"),
    script:
        "../scripts/fusion_plumbing_data.py"


rule plumbing_train:
    # every seed of trainer.seeds of one model on the augmented splits, in one process
    input:
        ready=rules.mlflow_init.output.ready,
        splits=get_plumbing_splits,
        variant=get_variant_choice,
    output:
        metrics=per_seed(PLUMBING_METRICS, CFG.trainer.seeds),
        checkpoint=per_seed(PLUMBING_CHECKPOINT, CFG.trainer.seeds),
    log:
        f"{LOGS}/fusion/plumbing_train_{{data}}_{{model}}.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/plumbing_train_{{data}}_{{model}}.tsv"
    params:
        overrides=get_plumbing_train_overrides,
        # the check trains for fusion.plumbing.max_epochs (its override of trainer.max_epochs)
        digest=get_digest("giwt.train.loop:train",
                          trainer__max_epochs=CFG.fusion.plumbing.max_epochs),
    shell:
        "python -m giwt.train.seeds {params.overrides} > {log} 2>&1"


rule fusion_plumbing:
    input:
        metrics=get_plumbing_runs(PLUMBING_METRICS),
        table1=get_plumbing_runs(TRAIN_METRICS),
        test=get_plumbing_test(),
    output:
        tex=f"{RESULTS}/tables/fusion_plumbing.tex",
        csv=report(f"{RESULTS}/tables/fusion_plumbing.csv", caption="../report/fusion_plumbing.rst", category="Fusion"),
    log:
        f"{LOGS}/fusion/fusion_plumbing.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/fusion_plumbing.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.fusion_plumbing:plumbing_table"),
    script:
        "../scripts/fusion_plumbing.py"


#: The outputs that the `fusion` target builds from this file.
PLUMBING_OUTPUTS = rules.fusion_plumbing.output
