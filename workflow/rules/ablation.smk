# GIWT ablation (docs/design.md#information-gain-beta, #giwt-self-term): every cell of the
# grid on one dataset, its table, and the variant chosen on validation accuracy only, which
# model=giwt_best then trains.


rule ablation_train:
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


rule giwt_ablation:
    input:
        metrics=get_ablation_metrics(),
    output:
        tex=f"{RESULTS}/tables/giwt_ablation.tex",
        csv=report(f"{RESULTS}/tables/giwt_ablation.csv", caption="../report/giwt_ablation.rst", category="Tables"),
        choice=BEST_VARIANT_FILE,
    log:
        f"{LOGS}/report/giwt_ablation.log",
    benchmark:
        f"{LOGS}/benchmarks/report/giwt_ablation.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.ablation:write_ablation"),
    script:
        "../scripts/giwt_ablation.py"
