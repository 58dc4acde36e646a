# Rollout stage (docs/design.md#planner-and-rollouts): new evaluation maps, every turn
# policy on both tasks, Tables II-III.


rule eval_scenes:
    input:
        ready=rules.mlflow_init.output.ready,
    output:
        scenes=directory(f"{DATA}/eval/{{task}}"),
    log:
        f"{LOGS}/eval/scenes_{{task}}.log",
    benchmark:
        f"{LOGS}/benchmarks/eval/scenes_{{task}}.tsv"
    params:
        overrides=get_overrides(),
        digest=get_task_digest("giwt.sim.evaluate:generate_eval_scenes_atomic"),
    script:
        "../scripts/eval_scenes.py"


rule rollout:
    input:
        ready=rules.mlflow_init.output.ready,
        scenes=rules.eval_scenes.output.scenes,
        checkpoint=get_policy_checkpoint,
    output:
        episodes=f"{RUNS}/eval/{{task}}/{{policy}}/shard{{shard}}.jsonl",
        trajectories=f"{RUNS}/eval/{{task}}/{{policy}}/shard{{shard}}_trajectories.json",
    log:
        f"{LOGS}/eval/{{task}}_{{policy}}_{{shard}}.log",
    benchmark:
        f"{LOGS}/benchmarks/eval/{{task}}_{{policy}}_{{shard}}.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.sim.evaluate:run_shard_tracked"),
    script:
        "../scripts/rollout.py"


rule rollout_tables:
    input:
        episodes=get_rollout_files("episodes"),
        offline=get_offline_metric_files,
    output:
        table2=f"{RESULTS}/tables/table2_rollouts.tex",
        table2_csv=report(f"{RESULTS}/tables/table2_rollouts.csv", caption="../report/table2.rst", category="Tables"),
        table3=f"{RESULTS}/tables/table3_maps.tex",
        table3_csv=report(f"{RESULTS}/tables/table3_maps.csv", caption="../report/table3.rst", category="Tables"),
        episodes=f"{RESULTS}/tables/rollout_episodes.csv",
    log:
        f"{LOGS}/report/rollout_tables.log",
    benchmark:
        f"{LOGS}/benchmarks/report/rollout_tables.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.rollouts:write_rollout_tables"),
        offline_keys=get_offline_metric_keys,
    script:
        "../scripts/rollout_tables.py"
