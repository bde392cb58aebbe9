# Vision goal navigation: the G1 starts in a room facing a table and walks to it where the
# diffusion planner points (attention predicted from RGB alone), replanning at 10 Hz.
# Once the planner's goal estimate is near (freeze_m), the goal point is measured by the head
# camera's depth stream (goal_refine: depth; `--set nav.goal_refine=none` for the planner's
# estimate alone); near the goal with no plan passing the check, the robot walks only to a
# depth-measured goal (near_goal_no_plan: freeze).
# Success: the true base within 0.5 m of the table's approach point, no collision, no fall.
task: goal_nav
description: "walk to the table the planner's attention picks; within 0.5 m, no collision"
scene: {kind: room}
nav: {planner: diffusion, plan_hz: 10, max_duration_s: 30, freeze_m: 1.0, arrive_m: 0.15, success_m: 0.5,
      goal_refine: depth, near_goal_no_plan: freeze}
follower: {cruise_speed_m_s: 0.25, goal_tolerance_m: 0.1}
