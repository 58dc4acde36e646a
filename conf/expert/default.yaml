# SPEC 3: key points and A* labels.
key_dist: 1.5               # [m] SPEC D6: blocking obstacle within this distance ahead
label_dist: 1.0             # [m] SPEC D7: path point used for the label
lidar_backend: pybullet     # SPEC 2: pybullet is the reference for expert data
