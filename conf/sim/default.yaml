# Rollout simulator (docs/design.md#planner-and-rollouts).
max_time: 300.0            # [s]
dt: 0.1                    # [s] = 1 / planner.rate
expert_labels: true        # label every key-point decision with the expert (astar) turn: the Acc metric
