# Walk, then reach: the G1 starts 2-4 m from a table (off-centre, turned a little) in a room,
# walks to it where the diffusion planner points (goal mode), switches the planner to pre-grasp
# mode to find the object and step into a reaching stance, hands over from the walker to the
# whole-body reach controller, and reaches the pre-grasp pose of the object it sees.
# Success: palm within 3 cm and 0.15 rad of the pose from the object's true pose, no contact
# with the scene during the whole episode, no fall.
task: walk_then_reach
description: "walk 2-4 m to a table, then the vision pre-grasp reach; within 3 cm and 0.15 rad, no collision, no fall"
scene:
  kind: table
  params:
    table_distance_m: [2.0, 4.0]
    table_height_m: [0.60, 0.70]
    object_shapes: [box, cylinder, sphere, capsule]
    object_radius_m: [0.025, 0.04]
    object_lateral_m: [0.10, 0.22]
    n_distractors: [0, 0]         # one object: the target is the object the camera sees
    walls: true
    robot_lateral_m: [-0.2, 0.2]
    robot_yaw_rad: [-0.15, 0.15]
nav: {planner: diffusion, plan_hz: 10, max_duration_s: 30, freeze_m: 1.0, near_goal_no_plan: stop, arrive_m: 0.15, stop_short_m: 0.1}
follower: {cruise_speed_m_s: 0.25, goal_tolerance_m: 0.1}
approach: {object_forward_m: 0.35, object_lateral_m: [0.10, 0.17], plan_hz: 5, correct_m: 0.04, max_corrections: 2,
           move: {pos_tolerance_m: 0.03, yaw_tolerance_rad: 0.08, turn_first_rad: 0.12}, max_duration_s: 40}
# the planner finds the object and its approach point (2-7 cm off in height at a walked-to stance);
# the head camera's depth stream measures the table top and the object's sides around that point
# (g1_stack/perception/tabletop.py), and the target and the reach's collision model come from that
pregrasp: {hand: auto, standoff_m: 0.08, target: vision, refine: depth}
# the hand rises from beside the hip past the table's edge: 8 cm (not 5) on the way, as the
# executed hand runs up to 3 cm ahead of and below the planned path there (measured, seed 1005)
ik: {min_clearance_m: 0.08}
# once settled, up to two re-plans from the robot's own palm estimate (by the encoders) while it is more than 5 mm
# from the target: on a robot unlike the model (joint friction, driver gains), the executed palm ends 1.5-2.5 cm
# off the planned one; re-planning takes 4-10 mm of that (README, "A robot unlike the model")
reach: {max_duration_s: 12.0, stand_before_s: 0.5, max_corrections: 2}
success: {pos_tol_m: 0.03, ori_tol_rad: 0.15}
