# Rollout evaluation (SPEC 6): new maps, seeds disjoint from training.
maps_per_task: 30
shards: 2
seed: 900000000
policies: [left, right, random, cnn, sage, gat, giwt, astar]
bootstrap: 1000
table3_maps: 10
trajectories: 3            # episodes per policy whose full trajectories are kept (figures)
