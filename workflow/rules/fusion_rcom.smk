# Fusion study, part 3: the communication radius apart from the perception radius
# (docs/design.md#communication-graph, conf/fusion/default.yaml `rcom`). For every radius of
# fusion.rcom.radii the data rules rebuild each pool member's expert shards and splits at
# comm.r_com = r under the tag r<r_fov>c<r> (sensor.r_fov as it is; the default radius keeps
# the default data and its tag). Every model of fusion.rcom.models is trained on each pool at
# each radius with trainer.seeds in one process, the CNN once at the default radius (its
# input, node 0's map, does not depend on r_com); the figure pairs each with it. The helpers
# are in common.smk.


rule rcom_train:
    wildcard_constraints:
        data="task[0-9]+",
    input:
        ready=rules.mlflow_init.output.ready,
        splits=get_rcom_train_inputs,
        variant=get_variant_choice,
    output:
        metrics=per_seed(RCOM_METRICS, CFG.trainer.seeds),
        checkpoint=per_seed(RCOM_CHECKPOINT, CFG.trainer.seeds),
    log:
        f"{LOGS}/fusion/rcom_{{data}}_{{fov}}_{{model}}.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/rcom_{{data}}_{{fov}}_{{model}}.tsv"
    params:
        overrides=get_rcom_train_overrides,
        # the sweep trains for fusion.rcom.max_epochs (its override of trainer.max_epochs)
        digest=get_digest("giwt.train.loop:train", trainer__max_epochs=RCOM.max_epochs),
    shell:
        "python -m giwt.train.seeds {params.overrides} > {log} 2>&1"


rule fusion_vs_rcom:
    input:
        metrics=get_rcom_metrics(),
        tests=get_rcom_split_files(rules.dataset.output.test),
        # the fusion oracle's turns of the same splits (workflow/rules/fusion_oracle.smk)
        oracle=get_rcom_split_files(rules.oracle_turns.output.turns),
    output:
        pdf=f"{RESULTS}/figures/fusion_vs_rcom.pdf",
        png=report(f"{RESULTS}/figures/fusion_vs_rcom.png", caption="../report/fusion_vs_rcom.rst", category="Fusion"),
        csv=f"{RESULTS}/figures/fusion_vs_rcom.csv",
    log:
        f"{LOGS}/fusion/fusion_vs_rcom.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/fusion_vs_rcom.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.fusion_rcom:fusion_vs_rcom"),
        split_keys=get_rcom_split_keys(),
    script:
        "../scripts/fusion_vs_rcom.py"


#: The outputs that the `fusion` target builds from this file.
RCOM_OUTPUTS = rules.fusion_vs_rcom.output
