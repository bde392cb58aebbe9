# Pre-grasp among distractors: 2-6 objects on the table, some where the target could be (within reach), some of
# its colour, as close as 6 cm. The target is named by a reference image (the object seen once from another
# viewpoint 0.7-1.1 m away, cropped around it; or pregrasp.reference_png: a picture of your own): the planner's
# attention is matched from it (DiffusionPlanner.attention_from_reference), its pre-grasp plan conditioned on that
# attention, refined by the depth stream; the reach's collision model holds every object the depth stream saw.
# Success: the palm at the named object's pre-grasp pose (3 cm, 0.15 rad), no contact with any object or the
# table, no fall. --set pregrasp.target=heuristic: the planner-free baseline (the object the depth stream finds
# nearest a fixed point ahead); --set pregrasp.by=image: the planner's own attention, told nothing.
task: pregrasp
description: "pre-grasp of the object shown in a reference image among 1-5 distractors; within 3 cm and 0.15 rad, no contact"
scene:
  kind: table
  params:
    table_distance_m: [0.20, 0.26]
    table_height_m: [0.60, 0.70]
    object_shapes: [box, cylinder, sphere, capsule]
    object_radius_m: [0.025, 0.04]
    object_lateral_m: [0.10, 0.22]
    n_distractors: [1, 5]
    distractor_in_reach: 0.5
    distractor_same_colour: 0.3
    object_gap_m: 0.06
pregrasp:
  hand: auto
  standoff_m: 0.08
  target: vision
  by: reference
  refine: depth
reach:
  max_duration_s: 12.0
success:
  pos_tol_m: 0.03
  ori_tol_rad: 0.15
