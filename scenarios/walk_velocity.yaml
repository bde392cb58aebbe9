# Velocity commands on flat ground: forward, lateral, turning, mixed, stop.
task: walk
description: forward 0.3 m/s, lateral 0.2 m/s, turning 0.6 rad/s, mixed, stop; flat floor
scene: {kind: flat}
commands:                       # held in order, each for duration_s (heading frame)
  - {vx: 0.3, vy: 0.0, wz: 0.0, duration_s: 6}
  - {vx: 0.0, vy: 0.2, wz: 0.0, duration_s: 5}
  - {vx: 0.0, vy: 0.0, wz: 0.6, duration_s: 5}
  - {vx: 0.2, vy: 0.0, wz: 0.3, duration_s: 5}
  - {vx: 0.0, vy: 0.0, wz: 0.0, duration_s: 2}
