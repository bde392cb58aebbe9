"""The DiffusionAnything planner: dataset generation, model, training, sampling, lifting, evaluation."""

TASKS = ("explore", "goal_nav", "pregrasp")  # task-mode embedding index
SCALES = ("m", "cm")  # depth-scale embedding index
TASK_SCALE = {"explore": 0, "goal_nav": 0, "pregrasp": 1}
SCALE_UNITS_M = (1.0, 0.01)  # metres per depth unit
K_WAYPOINTS = 8
