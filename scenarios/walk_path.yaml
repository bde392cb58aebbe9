# Path following around an obstacle: waypoints in the world frame (the estimator is started at
# the robot's start pose, so its frame is the world's); per seed the box moves by up to 5 cm and
# the start pose by up to 5 cm and 0.1 rad, so each seed is its own closed-loop walk.
task: follow_path
description: walk around a box to a goal 2.2 m ahead; goal within 0.15 m, no collision
scene:
  kind: course
  params: {obstacles: [[1.2, 0.0, 0.2]], jitter_m: 0.05, start_jitter_m: 0.05, start_jitter_rad: 0.1}
path:
  waypoints: [[0.3, 0.0], [0.6, 0.75], [1.8, 0.75], [2.2, 0.0]]
  goal_tolerance_m: 0.15
  timeout_s: 30
follower: {cruise_speed_m_s: 0.3, goal_tolerance_m: 0.06}
