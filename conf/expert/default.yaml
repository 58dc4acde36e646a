# Key points and A* labels (docs/design.md#key-points-and-labels): key_dist is
# docs/design.md#key-points, the label_* and straight_label fields docs/design.md#expert-label.
key_dist: 1.5               # [m] blocking obstacle within this distance ahead
label_dist: 1.0             # [m] path point used for the label
lidar_backend: pybullet     # pybullet is the reference for expert data (docs/design.md#sensing)
snap_cells: 3               # [cells] a start/goal cell inside the inflated band snaps to the nearest free cell this close
straight_label: 1           # label of a path with no lateral offset beyond label_dist (1 = left)
label_path: taut            # taut|grid: read the label from the string-pulled path or the raw cell path
