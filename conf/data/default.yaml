# Expert datasets (docs/design.md#expert-datasets). The profile sets the sizes; ds1..ds6
# pick the dataset.
name: ds1
datasets: [ds1]             # datasets pooled for training (a pool lists several)
# The six datasets of the paper's Table I: 1 = A/I ... 6 = C/II.
catalog:
  ds1: {map_type: A, task: I}
  ds2: {map_type: B, task: I}
  ds3: {map_type: C, task: I}
  ds4: {map_type: A, task: II}
  ds5: {map_type: B, task: II}
  ds6: {map_type: C, task: II}
pools:                      # per-task pooled training sets for the rollouts
  task1: [ds1, ds2, ds3]
  task2: [ds4, ds5, ds6]
scenes: 40                  # maps per dataset
snapshots_per_scene: 6      # robot redraws per map (docs/design.md#robot-redraws)
shards: 2                   # parallel expert jobs per dataset
splits: [3, 1, 1]           # train:test:val, by map (docs/design.md#splits-by-map)
split_by: map               # map|sample: what the 3:1:1 split draws (sample: the protocol check)
seed: 100000                # scene seeds: seed + 1e6 * dataset number + map index
batch_size: 64
# Where the labels come from (docs/design.md#planner-key-points, #dagger). snapshot = robot
# redraws (the paper's datasets, Table I); planner = the key points DHbug itself declares in
# exploration rollouts on the dataset's maps (giwt.imitation.planner_data), split 3:1:1 by map as
# the snapshots are.
keypoints: snapshot         # snapshot|planner
expert_mix: 0.5             # planner: exploration turn = the expert's with this probability, else a fair coin
planner_episodes: {I: 12, II: 2}  # planner: episodes per map and task (episode 0: the map's own robots; later ones redrawn)
dagger_rounds: 1            # DAgger rounds after the first training (0 = none)
dagger_dir: null            # aggregated DAgger data a training run reads (set per round by the workflow)
