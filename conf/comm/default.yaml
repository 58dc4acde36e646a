# SPEC 2, D5: neighbour = within r_com and in line of sight.
r_com: ${sensor.r_fov}      # [m]
require_los: true
