"""Task runners: one closed-loop episode of a scenario, returning its metrics."""

from .pregrasp import run_pregrasp
from .walk import run_follow_path, run_walk

TASK_RUNNERS = {"pregrasp": run_pregrasp, "walk": run_walk, "follow_path": run_follow_path}

__all__ = ["TASK_RUNNERS", "run_follow_path", "run_pregrasp", "run_walk"]
