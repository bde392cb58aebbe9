"""Task runners: one closed-loop episode of a scenario, returning its metrics."""

from .pregrasp import run_pregrasp

TASK_RUNNERS = {"pregrasp": run_pregrasp}

__all__ = ["TASK_RUNNERS", "run_pregrasp"]
