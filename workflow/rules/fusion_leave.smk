# Fusion study, a deviation to check against the paper (docs/design.md#planner-and-rollouts):
# the fixed-turn policies under the paper's leave rule alone, on Table II's evaluation maps,
# beside their Table II rollouts under ours.


use rule rollout as leave_rollout with:
    output:
        episodes=f"{RUNS}/eval_leave_paper/{{task}}/{{policy}}/shard{{shard}}.jsonl",
        trajectories=f"{RUNS}/eval_leave_paper/{{task}}/{{policy}}/shard{{shard}}_trajectories.json",
    log:
        f"{LOGS}/eval_leave_paper/{{task}}_{{policy}}_{{shard}}.log",
    benchmark:
        f"{LOGS}/benchmarks/eval_leave_paper/{{task}}_{{policy}}_{{shard}}.tsv"
    params:
        overrides=get_overrides(LEAVE_PAPER),
        digest=get_digest("giwt.sim.evaluate:run_shard_tracked", planner__leave_rule="paper"),


rule leave_rule:
    input:
        ours=get_leave_rollouts(rules.rollout.output),
        paper=get_leave_rollouts(rules.leave_rollout.output),
    output:
        tex=f"{RESULTS}/tables/leave_rule.tex",
        csv=report(f"{RESULTS}/tables/leave_rule.csv", caption="../report/leave_rule.rst", category="Fusion"),
    log:
        f"{LOGS}/fusion/leave_rule.log",
    benchmark:
        f"{LOGS}/benchmarks/fusion/leave_rule.tsv"
    params:
        overrides=get_overrides(),
        digest=get_digest("giwt.report.leave_rule:leave_rule_table"),
    script:
        "../scripts/leave_rule.py"


#: The outputs that the `fusion` target builds from this file.
LEAVE_OUTPUTS = rules.leave_rule.output
