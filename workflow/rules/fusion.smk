# Fusion study (docs/design.md#neighbour-strata): when does fusing the teammates' maps help?
# Built by the `fusion` target (Snakefile), not by `all`; no new training, only the Table I
# runs' test predictions read against their test splits.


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

