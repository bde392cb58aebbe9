# The walking acceptance sequence: 30 s of forward (up to 0.5 m/s), lateral (0.2 m/s),
# turning (0.6 rad/s), mixed (including a turn that reverses) and stop commands, with two
# 0.3 m/s pushes: one sideways while walking at 0.3 m/s, one forward while standing.
# Pass: no fall, vel_tracking_rms <= 0.10 m/s, yaw_rate_tracking_rms <= 0.15 rad/s.
task: walk
description: 30 s forward/0.5 m/s/lateral/turn/reversing mixed/stop/forward, pushed 0.3 m/s walking and standing
scene: {kind: flat}
commands:                       # held in order, each for duration_s (heading frame)
  - {vx: 0.3, vy: 0.0, wz: 0.0, duration_s: 3}
  - {vx: 0.5, vy: 0.0, wz: 0.0, duration_s: 5}
  - {vx: 0.0, vy: 0.2, wz: 0.0, duration_s: 4}
  - {vx: 0.0, vy: 0.0, wz: 0.6, duration_s: 4}
  - {vx: 0.3, vy: -0.1, wz: -0.4, duration_s: 4}
  - {vx: 0.2, vy: 0.1, wz: 0.3, duration_s: 3}
  - {vx: 0.0, vy: 0.0, wz: 0.0, duration_s: 3}
  - {vx: 0.2, vy: 0.0, wz: 0.0, duration_s: 4}
pushes:                         # instant base velocity changes (world frame) applied by the simulator
  - {t_s: 3.0, dv_mps: [0.0, 0.3, 0.0]}    # walking at 0.3 m/s, sideways
  - {t_s: 26.0, dv_mps: [0.3, 0.0, 0.0]}   # standing (stopped at ~25 s), forward
