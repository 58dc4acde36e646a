# FOV sweep (docs/design.md#experiments-and-outputs): data regenerated at each perception
# radius, every model trained on it.


rule fov_train:
    input:
        ready=rules.mlflow_init.output.ready,
        splits=get_fov_train_inputs,
        variant=get_variant_choice,
    output:
        metrics=per_seed(FOV_METRICS, CFG.fov.seeds),
        checkpoint=per_seed(FOV_CHECKPOINT, CFG.fov.seeds),
    log:
        f"{LOGS}/fov/{{dataset}}_{{fov}}_{{model}}.log",
    benchmark:
        f"{LOGS}/benchmarks/fov/{{dataset}}_{{fov}}_{{model}}.tsv"
    params:
        overrides=get_fov_train_overrides,
        # the sweep trains for fov.max_epochs (its override of trainer.max_epochs)
        digest=get_digest("giwt.train.loop:train", trainer__max_epochs=CFG.fov.max_epochs),
    shell:
        "python -m giwt.train.seeds {params.overrides} > {log} 2>&1"


rule fov_sweep:
    input:
        metrics=get_fov_metrics(),
    output:
        csv=f"{RESULTS}/figures/fov_sweep.csv",
    log:
        f"{LOGS}/report/fov_sweep.log",
    benchmark:
        f"{LOGS}/benchmarks/report/fov_sweep.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.tables:fov_sweep_frame"),
    script:
        "../scripts/fov_sweep.py"
