# SPEC 3: key points and A* labels.
key_dist: 1.5               # [m] SPEC D6: blocking obstacle within this distance ahead
label_dist: 1.0             # [m] SPEC D7: path point used for the label
lidar_backend: pybullet     # SPEC 2: pybullet is the reference for expert data
snap_cells: 3               # [cells] a start/goal cell inside the inflated band snaps to the nearest free cell this close
straight_label: 1           # SPEC D7 fallback: label of a path with no lateral offset beyond label_dist (1 = left)
label_path: taut            # SPEC D7: taut|grid, read the label from the string-pulled path or the raw cell path
