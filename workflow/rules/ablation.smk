# GIWT ablation (docs/design.md#information-gain-beta, #giwt-self-term): every cell of the
# grid on one dataset, its table, and the variant chosen on validation accuracy only, which
# model=giwt_best then trains.


rule ablation_train:
    priority: CHAIN_PRIORITY
    input:
        ready=rules.mlflow_init.output.ready,
        splits=get_ablation_train_inputs,
    output:
        metrics=per_seed(ABLATION_METRICS, CFG.report.ablation.seeds),
        checkpoint=per_seed(ABLATION_CHECKPOINT, CFG.report.ablation.seeds),
    log:
        f"{LOGS}/ablation/{{data}}_{{cell}}.log",
    benchmark:
        f"{LOGS}/benchmarks/ablation/{{data}}_{{cell}}.tsv"
    params:
        overrides=get_ablation_train_overrides,
        digest=get_digest("giwt.train.loop:train"),
    shell:
        "python -m giwt.train.seeds {params.overrides} > {log} 2>&1"


# The choice of giwt_best is its own rule, which reads the cells' validation accuracy and
# nothing of how the table reports (bootstrap, seed): editing those reruns the table only.
# A checkpoint, so that Snakemake decides again about the jobs that read the choice once it
# has run (a rule's readers are marked to rerun before it runs): the writer leaves an
# unchanged choice file as it was (update(): not deleted before the job), its checksum is
# the one those jobs recorded, and they do not rerun; a changed choice reruns them.
checkpoint giwt_choice:
    priority: CHAIN_PRIORITY
    input:
        metrics=get_ablation_metrics(),
    output:
        choice=update(BEST_VARIANT_FILE),
    log:
        f"{LOGS}/report/giwt_choice.log",
    benchmark:
        f"{LOGS}/benchmarks/report/giwt_choice.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.ablation:write_ablation_choice"),
    script:
        "../scripts/giwt_choice.py"


rule giwt_ablation:
    input:
        metrics=get_ablation_metrics(),
    output:
        tex=f"{RESULTS}/tables/giwt_ablation.tex",
        csv=report(f"{RESULTS}/tables/giwt_ablation.csv", caption="../report/giwt_ablation.rst", category="Tables"),
    log:
        f"{LOGS}/report/giwt_ablation.log",
    benchmark:
        f"{LOGS}/benchmarks/report/giwt_ablation.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.ablation:write_ablation"),
    script:
        "../scripts/giwt_ablation.py"
