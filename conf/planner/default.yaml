# DHbug planner (SPEC 3, 6).
rate: 10.0                 # [Hz]
k: 1.0                     # angular gain
theta_0: 5.0               # [deg] facing tolerance (mode A -> B)
theta_1: 10.0              # [deg] margin; key point when no safe |theta| < pi/2 - theta_1
r_goal: 0.3                # [m]
