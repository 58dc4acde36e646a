# Planner key points (docs/design.md#planner-key-points) and DAgger (docs/design.md#dagger):
# datasets labelled where DHbug itself stops, the per-task pools trained on them, and a
# chain of data.dagger_rounds DAgger rounds; Table II's planner and DAgger rows roll them out.


rule planner_shard:
    priority: CHAIN_PRIORITY
    input:
        ready=rules.mlflow_init.output.ready,
        scenes=rules.scenes.output.scenes,
    output:
        shard=f"{DATA}/planner_shards/{{dataset}}/{{fov}}/shard{{shard}}.npz",
    log:
        f"{LOGS}/planner/{{dataset}}_{{fov}}_{{shard}}.log",
    benchmark:
        f"{LOGS}/benchmarks/planner/{{dataset}}_{{fov}}_{{shard}}.tsv"
    params:
        overrides=get_planner_overrides,
        digest=get_digest("giwt.imitation.planner_data:generate_planner_shard_tracked"),
    script:
        "../scripts/planner_shard.py"


rule planner_dataset:
    priority: CHAIN_PRIORITY
    input:
        ready=rules.mlflow_init.output.ready,
        shards=get_planner_shards,
    output:
        train=f"{DATA}/planner/{{dataset}}/{{fov}}/train.npz",
        test=f"{DATA}/planner/{{dataset}}/{{fov}}/test.npz",
        val=f"{DATA}/planner/{{dataset}}/{{fov}}/val.npz",
        manifest=f"{DATA}/planner/{{dataset}}/{{fov}}/manifest.json",
    log:
        f"{LOGS}/planner/dataset_{{dataset}}_{{fov}}.log",
    benchmark:
        f"{LOGS}/benchmarks/planner/dataset_{{dataset}}_{{fov}}.tsv"
    params:
        overrides=get_planner_overrides,
        digest=get_digest("giwt.imitation.planner_data:merge_planner_shards_tracked"),
    script:
        "../scripts/planner_dataset.py"


rule train_planner:
    priority: CHAIN_PRIORITY
    input:
        ready=rules.mlflow_init.output.ready,
        splits=get_planner_train_inputs,
        variant=get_variant_choice,
    output:
        metrics=f"{RUNS}/train_planner/{{data}}/{{model}}/seed{{seed}}/metrics.json",
        checkpoint=f"{RUNS}/train_planner/{{data}}/{{model}}/seed{{seed}}/checkpoint.pt",
    log:
        f"{LOGS}/train_planner/{{data}}_{{model}}_seed{{seed}}.log",
    benchmark:
        f"{LOGS}/benchmarks/train_planner/{{data}}_{{model}}_seed{{seed}}.tsv"
    params:
        overrides=get_planner_train_overrides,
        digest=get_digest("giwt.train.loop:train"),
    shell:
        "python -m giwt.train {params.overrides} > {log} 2>&1"


rule dagger_round:
    priority: CHAIN_PRIORITY
    input:
        ready=rules.mlflow_init.output.ready,
        checkpoint=get_dagger_checkpoint,
        previous=get_dagger_previous,
        scenes=get_dagger_scenes,
    output:
        root=directory(f"{DATA}/dagger/{{data}}/{{model}}/round{{round}}"),
    log:
        f"{LOGS}/dagger/{{data}}_{{model}}_round{{round}}.log",
    benchmark:
        f"{LOGS}/benchmarks/dagger/{{data}}_{{model}}_round{{round}}.tsv"
    params:
        overrides=get_dagger_overrides,
        previous=get_dagger_previous_dir,
        digest=get_digest("giwt.imitation.dagger:dagger_round_tracked"),
    script:
        "../scripts/dagger_round.py"


rule train_dagger:
    priority: CHAIN_PRIORITY
    input:
        ready=rules.mlflow_init.output.ready,
        root=rules.dagger_round.output.root,
        variant=get_variant_choice,
    output:
        metrics=f"{RUNS}/train_dagger/{{data}}/{{model}}/round{{round}}/seed{{seed}}/metrics.json",
        checkpoint=f"{RUNS}/train_dagger/{{data}}/{{model}}/round{{round}}/seed{{seed}}/checkpoint.pt",
    log:
        f"{LOGS}/train_dagger/{{data}}_{{model}}_round{{round}}_seed{{seed}}.log",
    benchmark:
        f"{LOGS}/benchmarks/train_dagger/{{data}}_{{model}}_round{{round}}_seed{{seed}}.tsv"
    params:
        overrides=get_dagger_train_overrides,
        digest=get_digest("giwt.train.loop:train"),
    shell:
        "python -m giwt.train {params.overrides} > {log} 2>&1"


rule dagger:
    # The planner-data and DAgger checkpoints of every Table I model on both task pools.
    input:
        get_dagger_targets(),
    output:
        done=touch(f"{RESULTS}/runs/.dagger"),
    log:
        f"{LOGS}/dagger/all.log",
    benchmark:
        f"{LOGS}/benchmarks/dagger/all.tsv"
    shell:
        "echo 'planner-data and DAgger checkpoints trained' > {log}"
