# Fusion study, a deviation to check against the paper (docs/design.md#cylinder-size): the
# cylinders drawn by their base radius, the paper's literal reading, on the datasets of
# fusion.cylinders: new maps, expert data and training, the same rules as the default
# chain (data.smk, train.smk) under data/cylinder_radius, beside the Table I runs.


use rule scenes as radius_scenes with:
    output:
        scenes=directory(f"{RADIUS_DATA}/scenes/{{dataset}}"),
    log:
        f"{LOGS}/cylinder_radius/scenes_{{dataset}}.log",
    benchmark:
        f"{LOGS}/benchmarks/cylinder_radius/scenes_{{dataset}}.tsv"
    params:
        overrides=get_overrides(RADIUS),
        digest=get_digest("giwt.data.generate:generate_scenes_tracked", world__cylinder_size="radius"),


use rule expert_shard as radius_expert_shard with:
    input:
        ready=rules.mlflow_init.output.ready,
        scenes=rules.radius_scenes.output.scenes,
    output:
        shard=f"{RADIUS_DATA}/expert/{{dataset}}/{{fov}}/shard{{shard}}.npz",
        summary=f"{RADIUS_DATA}/expert/{{dataset}}/{{fov}}/shard{{shard}}.json",
    log:
        f"{LOGS}/cylinder_radius/expert_{{dataset}}_{{fov}}_{{shard}}.log",
    benchmark:
        f"{LOGS}/benchmarks/cylinder_radius/expert_{{dataset}}_{{fov}}_{{shard}}.tsv"
    params:
        overrides=get_radius_overrides,
        digest=get_digest("giwt.data.generate:generate_shard_tracked", world__cylinder_size="radius"),


use rule dataset as radius_dataset with:
    input:
        ready=rules.mlflow_init.output.ready,
        shards=lambda w: expand(rules.radius_expert_shard.output.shard, dataset=w.dataset,
                                fov=w.fov, shard=range(CFG.data.shards)),
    output:
        train=f"{RADIUS_DATA}/datasets/{{dataset}}/{{fov}}/train.npz",
        test=f"{RADIUS_DATA}/datasets/{{dataset}}/{{fov}}/test.npz",
        val=f"{RADIUS_DATA}/datasets/{{dataset}}/{{fov}}/val.npz",
        manifest=f"{RADIUS_DATA}/datasets/{{dataset}}/{{fov}}/manifest.json",
    log:
        f"{LOGS}/cylinder_radius/dataset_{{dataset}}_{{fov}}.log",
    benchmark:
        f"{LOGS}/benchmarks/cylinder_radius/dataset_{{dataset}}_{{fov}}.tsv"
    params:
        overrides=get_radius_overrides,
        digest=get_digest("giwt.data.generate:merge_shards_tracked", world__cylinder_size="radius"),


use rule train as radius_train with:
    # every seed of trainer.seeds of one model on one radius dataset, in one process
    input:
        ready=rules.mlflow_init.output.ready,
        splits=lambda w: expand([rules.radius_dataset.output[s] for s in ("train", "test", "val")],
                                dataset=w.data, fov=get_fov_tag()),
        variant=get_variant_choice,
    output:
        metrics=per_seed(RADIUS_METRICS, CFG.trainer.seeds),
        checkpoint=per_seed(RADIUS_CHECKPOINT, CFG.trainer.seeds),
    log:
        f"{LOGS}/cylinder_radius/train_{{data}}_{{model}}.log",
    benchmark:
        f"{LOGS}/benchmarks/cylinder_radius/train_{{data}}_{{model}}.tsv"
    params:
        overrides=get_radius_train_overrides,
        digest=get_digest("giwt.train.loop:train", world__cylinder_size="radius"),


rule cylinder_size:
    input:
        radius=get_radius_runs(RADIUS_METRICS),
        diameter=get_radius_runs(TRAIN_METRICS),
        radius_manifests=expand(rules.radius_dataset.output.manifest,
                                dataset=list(CFG.fusion.cylinders.datasets), fov=get_fov_tag()),
        diameter_manifests=expand(rules.dataset.output.manifest,
                                  dataset=list(CFG.fusion.cylinders.datasets), fov=get_fov_tag()),
    output:
        tex=f"{RESULTS}/tables/cylinder_size.tex",
        csv=report(f"{RESULTS}/tables/cylinder_size.csv", caption="../report/cylinder_size.rst", category="Fusion"),
    log:
        f"{LOGS}/fusion/cylinder_size.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/cylinder_size.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.cylinder_size:cylinder_size_table"),
    script:
        "../scripts/cylinder_size.py"


#: The outputs that the `fusion` target builds from this file.
CYLINDER_OUTPUTS = rules.cylinder_size.output
