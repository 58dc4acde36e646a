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


# A checkpoint, so that Snakemake decides again about the jobs that read the choice once it
# has run (a rule's readers are marked to rerun before it runs): the writer leaves an
# unchanged choice file as it was (update(): not deleted before the job), its checksum is
# the one those jobs recorded, and they do not rerun; a changed choice reruns them. Jobs
# further down (rollouts, DAgger rounds) keep their first-pass reason in Snakemake 9.27.
checkpoint giwt_ablation:
    input:
        metrics=get_ablation_metrics(),
    output:
        tex=f"{RESULTS}/tables/giwt_ablation.tex",
        csv=report(f"{RESULTS}/tables/giwt_ablation.csv", caption="../report/giwt_ablation.rst", category="Tables"),
        choice=update(BEST_VARIANT_FILE),
    log:
        f"{LOGS}/report/giwt_ablation.log",
    benchmark:
        f"{LOGS}/benchmarks/report/giwt_ablation.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.ablation:write_ablation"),
    script:
        "../scripts/giwt_ablation.py"
