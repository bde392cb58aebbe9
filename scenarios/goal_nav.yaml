# Vision goal navigation: the G1 starts in a room facing a table and walks to it where the
# diffusion planner points (attention predicted from RGB alone), replanning at 10 Hz.
# Success: the true base within 0.5 m of the table's approach point, no collision, no fall.
task: goal_nav
description: "walk to the table the planner's attention picks; within 0.5 m, no collision"
scene: {kind: room}
nav: {planner: diffusion, plan_hz: 10, max_duration_s: 30, freeze_m: 1.0, arrive_m: 0.15, success_m: 0.5}
follower: {cruise_speed_m_s: 0.25, goal_tolerance_m: 0.1}
