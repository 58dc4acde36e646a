# Fusion study (docs/design.md#fair-baselines): the graph baselines given GIWT's neighbour
# position, and the early-fusion CNN, beside Table I's CNN. Their runs are Table I's kind
# (the `train` rule, results/runs/train/<dataset>/<model>); the neighbour ablation re-scores them
# too (workflow/rules/fusion.smk).


rule table1_fusion:
    input:
        metrics=expand(TRAIN_METRICS, **get_baseline_runs()),
        manifests=expand(rules.dataset.output.manifest, dataset=BASELINE_DATASETS, fov=get_fov_tag()),
    output:
        tex=f"{RESULTS}/tables/table1_fusion.tex",
        csv=report(f"{RESULTS}/tables/table1_fusion.csv", caption="../report/table1_fusion.rst", category="Fusion"),
        paired_tex=f"{RESULTS}/tables/table1_fusion_paired.tex",
        paired_csv=report(f"{RESULTS}/tables/table1_fusion_paired.csv", caption="../report/table1_fusion.rst", category="Fusion"),
    log:
        f"{LOGS}/fusion/table1_fusion.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/table1_fusion.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.tables:table1"),
    script:
        "../scripts/table1_fusion.py"


#: The outputs that the `fusion` target builds from this file.
BASELINES_OUTPUTS = rules.table1_fusion.output
