# The G1 stands before a table and reaches a palm to the pre-grasp pose beside the target
# object (its true pose gives the target; pregrasp_vision.yaml takes it from the planner instead).
task: pregrasp
description: standing whole-body reach to a pre-grasp pose beside an object on a table
scene:
  kind: table
  params:
    table_distance_m: [0.20, 0.26]
    table_height_m: [0.60, 0.70]
    object_shapes: [box, cylinder, sphere, capsule]
    object_radius_m: [0.025, 0.04]
    object_lateral_m: [0.10, 0.22]
    n_distractors: [0, 2]
pregrasp:
  hand: auto
  standoff_m: 0.08
reach:
  max_duration_s: 12.0
success:
  pos_tol_m: 0.02
  ori_tol_rad: 0.15
