# Reference-image goal: the G1 is shown one picture of an object (rendered from another
# viewpoint, cropped around it) and walks to it where the diffusion planner points, with the
# attention matched from that picture (goal mode), replanning at 10 Hz. The goal object is an
# obstacle or table at least 1.5 m away, in view at the start.
# Success: the true base within 0.5 m of the object's approach point, no collision, no fall.
task: ref_goal
description: "walk to the object shown in one reference image; within 0.5 m, no collision"
scene: {kind: room}
nav: {planner: diffusion, plan_hz: 10, max_duration_s: 30, freeze_m: 1.0, arrive_m: 0.15, success_m: 0.5}
follower: {cruise_speed_m_s: 0.25, goal_tolerance_m: 0.1}
