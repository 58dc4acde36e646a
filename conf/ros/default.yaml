# ROS 1 layer (giwt.ros; README "Run on a robot").
stale_after: 0.5           # [s] scan or odometry older than this: zero velocity until fresh data
team_topic: /team          # shared team topic, std_msgs/Float64MultiArray (layout: giwt.ros.convert)
frame_id: map              # the shared frame of odometry, goals, the map and the team topic
lockstep_timeout: 30.0     # [s] wall time the lock-stepped bridge and nodes wait for one tick's messages
