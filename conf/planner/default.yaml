# DHbug planner (docs/design.md#planner-and-rollouts; safe zone: #key-points-and-labels).
rate: 10.0                 # [Hz]
k: 1.0                     # angular gain
theta_0: 5.0               # [deg] facing tolerance (mode A -> B)
theta_1: 10.0              # [deg] margin; key point when no safe |theta| < pi/2 - theta_1
r_goal: 0.3                # [m]
# Choices the paper leaves open (docs/design.md#planner-and-rollouts); each is named in
# giwt.planner.dhbug.
v_safe_min: 0.1            # [m/s] a direction is "safe" when its safe speed (eq. 2) is at least this
follow_dist: 0.30          # [m] E/F keep this range to the followed obstacle (corridor half-width)
follow_lookahead: 0.6      # [m] E/F corridor length: steering ~ (range - follow_dist) / lookahead
w_turn: 1.0                # [rad/s] C/D turn-in-place rate (clipped to robot.w_max)
leave_rule: distbug        # distbug: the paper's rule and the distance condition below | paper: the paper's rule alone
leave_margin: 0.1          # [m] leave only this much closer to the goal than the hit point (DistBug/Bug2)
loop_radius: 0.5           # [m] back this close to the hit point ...
loop_winding: 300.0        # [deg] ... after turning this far while following ...
loop_min_length: 2.0       # [m] ... and driving at least this far: unreachable
loop_anchor_step: 0.5      # [m] follow-path marks for loops round another boundary (then leave freely)
follow_lost_dist: 1.0      # [m] nothing this close while following: back to A
disc_horizon: 1.0          # [m] teammates whose disc lies farther than this are not drawn into the scan
safety_dist: 1.2           # [m] collision avoidance: wait for a higher-priority robot this close
goal_fix_tol: 1.0e-8       # bearing triangulation of the goal: det > tol trace^2
astar_fallback: -1         # turn of the astar policy where the expert has no label (unreachable)
