# Walking checked on sequences that are in no file: each seed draws 8 commands of 3-4.5 s
# (forward up to 0.5 m/s, lateral up to 0.2 m/s, turning up to 0.6 rad/s, mixed, stop) and two 0.3 m/s pushes in
# random directions at random times (g1_stack.scenario.RandomCommands; the drawn sequence is in metrics.json).
# Pass: no fall, vel_tracking_rms <= 0.10 m/s, yaw_rate_tracking_rms <= 0.15 rad/s.
#   g1-stack validate scenarios/walk_random.yaml --seeds 0:20 --out runs/walk_random --jobs 2
task: walk
description: 8 random commands (up to 0.5 m/s forward, 0.2 lateral, 0.6 rad/s, mixed, stop), two 0.3 m/s pushes
scene: {kind: flat}
random_commands:
  count: 8
  kinds: [forward, lateral, turn, mixed, stop]
  duration_s: [3.0, 4.5]
  max_vx: 0.5
  max_vy: 0.2
  max_wz: 0.6
  pushes: 2
  push_mps: 0.3
