# Rollout evaluation (docs/design.md#planner-and-rollouts): new maps, seeds disjoint from
# training. Only what the rollouts read lives here; how the tables summarise them is under
# report.
maps_per_task: 30          # every task; or a mapping per task, e.g. {I: 500, II: 60}
shards: 2
seed: 900000000
# Table II rows: the fixed turns, every Table I model, the models trained on the planner's own
# key points (suffix _planner, docs/design.md#planner-key-points) and after data.dagger_rounds
# DAgger rounds (suffix _dagger, docs/design.md#dagger), and the A* oracle (giwt.registry lists
# every policy).
policies: [left, right, random, cnn, sage, gat, giwt, giwt_best, cnn_planner, giwt_planner,
           giwt_best_planner, giwt_best_dagger, astar]
trajectories: 3            # episodes per policy whose full trajectories are kept (figures)
