# Pushes: instant base velocity changes applied by the simulator (a disturbance, not support),
# one while standing and two while walking.
task: walk
description: stand, walk 0.2 m/s forward, pushed sideways and forward; then stop
scene: {kind: flat}
commands:
  - {vx: 0.0, vy: 0.0, wz: 0.0, duration_s: 3}
  - {vx: 0.2, vy: 0.0, wz: 0.0, duration_s: 10}
  - {vx: 0.0, vy: 0.0, wz: 0.0, duration_s: 2}
pushes:
  - {t_s: 2.5, dv_mps: [0.2, 0.0, 0.0]}
  - {t_s: 7.0, dv_mps: [0.0, 0.2, 0.0]}
  - {t_s: 10.0, dv_mps: [0.2, 0.0, 0.0]}
