# Train stage (docs/design.md#models): every model on every dataset and seed, the per-task
# pools, Table I.


rule train:
    # every Table I seed of one (dataset, model) in one process: imports and start-up once
    wildcard_constraints:
        data="ds[0-9]+",
    input:
        ready=rules.mlflow_init.output.ready,
        splits=get_train_inputs,
        variant=get_variant_choice,
    output:
        metrics=per_seed(TRAIN_METRICS, CFG.trainer.seeds),
        checkpoint=per_seed(TRAIN_CHECKPOINT, CFG.trainer.seeds),
    log:
        f"{LOGS}/train/{{data}}_{{model}}.log",
    benchmark:
        f"{LOGS}/benchmarks/train/{{data}}_{{model}}.tsv"
    params:
        overrides=get_train_cell_overrides,
        digest=get_digest("giwt.train.loop:train"),
    shell:
        "python -m giwt.train.seeds {params.overrides} > {log} 2>&1"


rule train_pool:
    # a task's pooled training set: the one seed that the rollouts use
    wildcard_constraints:
        data="task[0-9]+",
    input:
        ready=rules.mlflow_init.output.ready,
        splits=get_train_inputs,
        variant=get_variant_choice,
    output:
        metrics=TRAIN_METRICS,
        checkpoint=TRAIN_CHECKPOINT,
    log:
        f"{LOGS}/train/{{data}}_{{model}}_seed{{seed}}.log",
    benchmark:
        f"{LOGS}/benchmarks/train/{{data}}_{{model}}_seed{{seed}}.tsv"
    params:
        overrides=get_train_overrides,
        digest=get_digest("giwt.train.loop:train"),
    shell:
        "python -m giwt.train {params.overrides} > {log} 2>&1"


rule table1:
    input:
        metrics=get_table1_metrics(),
        manifests=get_manifests(),  # the test splits' nodes per graph and left share
    output:
        tex=f"{RESULTS}/tables/table1_accuracy.tex",
        csv=report(f"{RESULTS}/tables/table1_accuracy.csv", caption="../report/table1.rst", category="Tables"),
        paired_tex=f"{RESULTS}/tables/table1_paired.tex",
        paired_csv=report(f"{RESULTS}/tables/table1_paired.csv", caption="../report/table1_paired.rst", category="Tables"),
    log:
        f"{LOGS}/report/table1.log",
    benchmark:
        f"{LOGS}/benchmarks/report/table1.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.tables:table1"),
    script:
        "../scripts/table1.py"
