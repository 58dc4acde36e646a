# Fusion study, part 2: how much there is to fuse (docs/design.md#fusion-oracle). The
# expert's A* turn of every test graph on the map known from node 0's own scan, from it and
# its graph neighbours, and from the whole team, against the label; one job per dataset.


rule oracle_turns:
    input:
        scenes=rules.scenes.output.scenes,
        test=rules.dataset.output.test,
    output:
        turns=f"{RESULTS}/fusion/oracle/{{dataset}}_{{fov}}.csv",
    log:
        f"{LOGS}/fusion/oracle_{{dataset}}_{{fov}}.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/oracle_{{dataset}}_{{fov}}.tsv"
    params:
        overrides=get_fov_overrides,
        digest=get_digest("giwt.report.fusion_oracle:oracle_turns"),
    script:
        "../scripts/oracle_turns.py"


rule fusion_oracle:
    input:
        turns=expand(rules.oracle_turns.output.turns, dataset=DATASETS, fov=get_fov_tag()),
    output:
        tex=f"{RESULTS}/tables/fusion_oracle.tex",
        csv=report(f"{RESULTS}/tables/fusion_oracle.csv", caption="../report/fusion_oracle.rst", category="Fusion"),
    log:
        f"{LOGS}/fusion/fusion_oracle.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/fusion_oracle.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.fusion_oracle:fusion_oracle"),
        datasets=DATASETS,
    script:
        "../scripts/fusion_oracle.py"


#: The outputs that the `fusion` target builds from this file.
ORACLE_OUTPUTS = rules.fusion_oracle.output
