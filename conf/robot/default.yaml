# 15 homogeneous disc robots with unicycle limits (docs/design.md#world, #planner-and-rollouts).
count: 15
radius: 0.2                 # [m]
r_protect: 0.25             # [m]
v_max: 0.5                  # [m/s]
w_max: 1.0                  # [rad/s]
a_max: 0.5                  # [m/s^2]
