# Path following around an obstacle: waypoints in the world frame (the estimator's frame,
# which starts at the robot's start pose), the box jittered per seed.
task: follow_path
description: walk around a box to a goal 2.2 m ahead; goal within 0.15 m, no collision
scene:
  kind: course
  params: {obstacles: [[1.2, 0.0, 0.2]], jitter_m: 0.05}
path:
  waypoints: [[0.3, 0.0], [0.6, 0.75], [1.8, 0.75], [2.2, 0.0]]
  goal_tolerance_m: 0.15
  timeout_s: 30
follower: {cruise_speed_m_s: 0.3, goal_tolerance_m: 0.06}
