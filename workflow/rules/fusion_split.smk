# Fusion study, part 4: the split protocol (docs/design.md#splits-by-map). The datasets of
# fusion.split_protocol merged again from their default expert shards, split 3:1:1 by sample
# into their own data directory; the models trained on them with trainer.seeds; a table
# beside the Table I runs, which split by map. Nothing of `all` changes.


rule dataset_by_sample:
    # the default shards, only the merge differs (data.split_by=sample)
    input:
        ready=rules.mlflow_init.output.ready,
        shards=get_expert_shards,
    output:
        train=split_sample_path(rules.dataset.output.train),
        test=split_sample_path(rules.dataset.output.test),
        val=split_sample_path(rules.dataset.output.val),
        manifest=split_sample_path(rules.dataset.output.manifest),
    log:
        f"{LOGS}/fusion/split_sample/dataset_{{dataset}}_{{fov}}.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/split_sample/dataset_{{dataset}}_{{fov}}.tsv"
    params:
        overrides=get_split_sample_overrides,
        digest=get_digest("giwt.data.generate:merge_shards_tracked", data__split_by="sample"),
    script:
        "../scripts/dataset.py"


rule train_by_sample:
    # every Table I seed of one (dataset, model) on the dataset split by sample, in one process
    wildcard_constraints:
        data="ds[0-9]+",
    input:
        ready=rules.mlflow_init.output.ready,
        splits=get_split_sample_train_inputs,
        variant=get_variant_choice,
    output:
        metrics=per_seed(SPLIT_SAMPLE_METRICS, CFG.trainer.seeds),
        checkpoint=per_seed(SPLIT_SAMPLE_CHECKPOINT, CFG.trainer.seeds),
    log:
        f"{LOGS}/fusion/split_sample/train_{{data}}_{{model}}.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/split_sample/train_{{data}}_{{model}}.tsv"
    params:
        overrides=get_split_sample_train_overrides,
        digest=get_digest("giwt.train.loop:train"),
    shell:
        "python -m giwt.train.seeds {params.overrides} > {log} 2>&1"


rule split_protocol:
    # the by-map side is the Table I runs (rule train), not trained again
    input:
        map_metrics=get_split_protocol_metrics("map"),
        sample_metrics=get_split_protocol_metrics("sample"),
        map_trains=get_split_protocol_stores("map", "train"),
        map_tests=get_split_protocol_stores("map", "test"),
        sample_trains=get_split_protocol_stores("sample", "train"),
        sample_tests=get_split_protocol_stores("sample", "test"),
    output:
        tex=f"{RESULTS}/tables/split_protocol.tex",
        csv=report(f"{RESULTS}/tables/split_protocol.csv", caption="../report/split_protocol.rst", category="Fusion"),
    log:
        f"{LOGS}/fusion/split_protocol.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/split_protocol.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.split_protocol:split_protocol"),
    script:
        "../scripts/split_protocol.py"


#: The outputs that the `fusion` target builds from this file.
SPLIT_PROTOCOL_OUTPUTS = rules.split_protocol.output
