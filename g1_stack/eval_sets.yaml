# The seed sets (read by g1_stack/eval_sets.py). Settings are chosen on development seeds only; results are reported on the reporting seeds, which
# no tuning ever reads. `g1-stack results` runs only reporting seeds, `g1-stack sweep` (tuning) refuses them.
# Each set is A:B (A included, B excluded).
development:
  closed_loop: "0:5000"  # validate / sweep while tuning (the README's development runs: 0:50, 1000:1020, 2000:2020)
  planner_scenes: "0:100000"  # the planner's training data (planner data --first-seed, --scenes)
reporting:
  closed_loop: "5000:10000"  # docs/results.yaml, the robustness table, the robot_like profile
  planner_scenes: "100000:200000"  # planner eval (its --seeds are offset by 100000)
