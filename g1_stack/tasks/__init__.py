"""Tasks: one closed-loop ``Episode`` of a scenario, made of phases, returning its metrics."""

from .navigate import run_navigate
from .pregrasp import run_pregrasp
from .walk import run_follow_path, run_walk
from .walk_then_reach import run_walk_then_reach

TASK_RUNNERS = {"pregrasp": run_pregrasp, "walk": run_walk, "follow_path": run_follow_path,
                "goal_nav": run_navigate, "explore": run_navigate, "ref_goal": run_navigate,
                "walk_then_reach": run_walk_then_reach}

__all__ = ["TASK_RUNNERS", "run_follow_path", "run_navigate", "run_pregrasp", "run_walk", "run_walk_then_reach"]
