# Table IV (docs/design.md#experiments-and-outputs): the simulated analogue of the paper's
# physical test, five robots crossing an 8 m x 10 m arena on 10 maps (conf/arena), every
# Table IV policy.


rule arena_scenes:
    input:
        ready=rules.mlflow_init.output.ready,
    output:
        scenes=directory(f"{DATA}/arena"),
    log:
        f"{LOGS}/arena/scenes.log",
    benchmark:
        f"{LOGS}/benchmarks/arena/scenes.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.sim.arena:generate_arena_scenes_atomic"),
    script:
        "../scripts/arena_scenes.py"


rule arena_rollout:
    input:
        ready=rules.mlflow_init.output.ready,
        scenes=rules.arena_scenes.output.scenes,
        checkpoint=get_arena_checkpoint,
    output:
        episodes=f"{RUNS}/arena/{{policy}}.jsonl",
        trajectories=f"{RUNS}/arena/{{policy}}_trajectories.json",
    log:
        f"{LOGS}/arena/{{policy}}.log",
    benchmark:
        f"{LOGS}/benchmarks/arena/{{policy}}.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.sim.arena:run_arena_tracked"),
    script:
        "../scripts/arena_rollout.py"


rule table4:
    input:
        episodes=get_arena_files(),
    output:
        tex=f"{RESULTS}/tables/table4_arena.tex",
        csv=report(f"{RESULTS}/tables/table4_arena.csv", caption="../report/table4.rst", category="Tables"),
    log:
        f"{LOGS}/report/table4.log",
    benchmark:
        f"{LOGS}/benchmarks/report/table4.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.arena_table:write_table4"),
    script:
        "../scripts/table4.py"
