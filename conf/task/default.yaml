# docs/design.md#world: Task I random start/goal; Task II a column crossing the map.
min_goal_dist: 5.0          # [m] docs/design.md#goal-distance
column_x: 1.0               # [m] Task II start column
goal_x: 19.0                # [m] Task II goal column
strip_width: 1.5            # [m] obstacle-free start and goal strips
                            # (docs/design.md#start-and-goal-strips)
goal_jitter: 0.3            # [m] Task II goal y jitter
# Task II expert snapshots place the column at random x in this range
# (docs/design.md#robot-redraws).
snapshot_column_x: [1.0, 15.0]
snapshot_jitter: 0.3        # [m]
