# Data stage (docs/design.md#world, #sensing, #key-points-and-labels, #expert-datasets):
# MLflow store, scenes, expert shards, datasets with 3:1:1 splits.


rule mlflow_init:
    output:
        ready=MLFLOW_READY,
    log:
        f"{LOGS}/mlflow/init.log",
    benchmark:
        f"{LOGS}/benchmarks/mlflow_init.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.tracking:init_store"),
    script:
        "../scripts/mlflow_init.py"


rule scenes:
    priority: get_chain_data_priority
    input:
        ready=rules.mlflow_init.output.ready,
    output:
        scenes=directory(f"{DATA}/scenes/{{dataset}}"),
    log:
        f"{LOGS}/scenes/{{dataset}}.log",
    benchmark:
        f"{LOGS}/benchmarks/scenes/{{dataset}}.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.data.generate:generate_scenes_tracked"),
    script:
        "../scripts/scenes.py"


rule expert_shard:
    priority: get_chain_data_priority
    input:
        ready=rules.mlflow_init.output.ready,
        scenes=rules.scenes.output.scenes,
    output:
        shard=f"{DATA}/expert/{{dataset}}/{{fov}}/shard{{shard}}.npz",
        summary=f"{DATA}/expert/{{dataset}}/{{fov}}/shard{{shard}}.json",
    log:
        f"{LOGS}/expert/{{dataset}}_{{fov}}_{{shard}}.log",
    benchmark:
        f"{LOGS}/benchmarks/expert/{{dataset}}_{{fov}}_{{shard}}.tsv"
    params:
        overrides=get_fov_overrides,
        digest=get_digest("giwt.data.generate:generate_shard_tracked"),
    script:
        "../scripts/expert_shard.py"


rule dataset:
    priority: get_chain_data_priority
    input:
        ready=rules.mlflow_init.output.ready,
        shards=get_expert_shards,
    output:
        train=f"{DATA}/datasets/{{dataset}}/{{fov}}/train.npz",
        test=f"{DATA}/datasets/{{dataset}}/{{fov}}/test.npz",
        val=f"{DATA}/datasets/{{dataset}}/{{fov}}/val.npz",
        manifest=f"{DATA}/datasets/{{dataset}}/{{fov}}/manifest.json",
    log:
        f"{LOGS}/datasets/{{dataset}}_{{fov}}.log",
    benchmark:
        f"{LOGS}/benchmarks/datasets/{{dataset}}_{{fov}}.tsv"
    params:
        overrides=get_fov_overrides,
        digest=get_digest("giwt.data.generate:merge_shards_tracked"),
    script:
        "../scripts/dataset.py"


rule datasets:
    input:
        get_dataset_files(),
    output:
        done=touch(f"{DATA}/datasets/.all_{get_fov_tag()}"),
    log:
        f"{LOGS}/datasets/all.log",
    benchmark:
        f"{LOGS}/benchmarks/datasets/all.tsv"
    shell:
        "echo 'all six datasets built' > {log}"
