"""The DiffusionAnything planner: dataset generation, model, training, sampling, lifting, evaluation."""

TASKS = ("explore", "goal_nav", "pregrasp")  # task-mode embedding index
SCALES = ("m", "cm")  # depth-scale embedding index
TASK_SCALE = {"explore": 0, "goal_nav": 0, "pregrasp": 1}
K_WAYPOINTS = 8
GOAL_STANDOFF_M = 0.45  # a navigation goal point lies this far from the goal object's footprint
