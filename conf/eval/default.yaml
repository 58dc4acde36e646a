# Rollout evaluation (SPEC 6): new maps, seeds disjoint from training. Only what the
# rollouts read lives here; how the tables summarise them is under report.
maps_per_task: 30
shards: 2
seed: 900000000
policies: [left, right, random, cnn, sage, gat, giwt, astar]
trajectories: 3            # episodes per policy whose full trajectories are kept (figures)
