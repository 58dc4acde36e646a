# Neighbour = within r_com and in line of sight (docs/design.md#communication-graph).
r_com: ${sensor.r_fov}      # [m]
require_los: true
