# Forward at 0.3 m/s for 4 s, then at 0.5 m/s for 4 s: the stance-sole yaw slip grows with speed
# (g1-stack diag walking scenarios/walk_fast.yaml: stance slip and landing per step; docs/walking.md).
task: walk
description: 0.3 m/s forward 4 s, then 0.5 m/s 4 s (stance-sole slip diagnosis)
scene: {kind: flat}
commands:
  - {vx: 0.3, vy: 0.0, wz: 0.0, duration_s: 4}
  - {vx: 0.5, vy: 0.0, wz: 0.0, duration_s: 4}
