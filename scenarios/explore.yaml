# Vision exploration: 30 s of walking through a room with obstacles where the diffusion
# planner's explore mode points (floor attention), replanning at 10 Hz. No goal. With no usable
# plan in view it stands (nav.search_turn_rad_s: 0.3 turns in place until a plan passes instead:
# it walks further but touched obstacles on 3 of 20 seeds, docs/planner.md).
# Success: no collision, no fall, and at least nav.explore_min_distance_m (1.5 m) walked: standing still
# is not exploring. The metrics also give the area covered (within 0.5 m of the path) and the clearance.
task: explore
description: "30 s of planner-driven walking in a room with obstacles; no collision, no fall, at least 1.5 m walked"
scene: {kind: room}
nav: {planner: diffusion, plan_hz: 10, max_duration_s: 30}
follower: {cruise_speed_m_s: 0.25, goal_tolerance_m: 0.1}
