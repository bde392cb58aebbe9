# Standing at a table, the G1 reaches the pre-grasp pose of the object its head camera sees:
# the diffusion planner (planner/checkpoints/planner.pt) proposes the approach point from one
# 64x64 image, lifted with the camera pose from the controller's own kinematics, refined by the
# camera's depth stream; whole-body IK and ruckig execute it. Success is measured against the pose from the object's true pose.
task: pregrasp
description: "vision pre-grasp (planner on the head camera, then the whole-body reach); within 3 cm and 0.15 rad"
scene:
  kind: table
  params:
    table_distance_m: [0.20, 0.26]
    table_height_m: [0.60, 0.70]
    object_shapes: [box, cylinder, sphere, capsule]
    object_radius_m: [0.025, 0.04]
    object_lateral_m: [0.10, 0.22]
    n_distractors: [0, 0]         # one object: the target is the object the camera sees
pregrasp:
  hand: auto
  standoff_m: 0.08
  target: vision
  # the planner's approach point refined by the head camera's depth stream (g1_stack/perception/tabletop.py);
  # --set pregrasp.refine=none: the planner's point alone
  refine: depth
reach:
  max_duration_s: 12.0
success:
  pos_tol_m: 0.03
  ori_tol_rad: 0.15
