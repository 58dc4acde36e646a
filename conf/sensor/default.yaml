# Planar lidar (docs/design.md#sensing).
backend: fast               # a key of giwt.sensing.BACKENDS (fast|pybullet) for rollouts; expert data uses expert.lidar_backend
beams: 360
r_fov: 2.5                  # [m]
height: 0.2                 # [m] scan plane
robots_in_scan: false       # docs/design.md#robots-in-the-scan
map_size: ${giwt_map_cells:${sensor.r_fov},${sensor.map_resolution}}  # 2 r_fov / res + 1 (101 at 2.5 m)
map_resolution: 0.05        # [m]
