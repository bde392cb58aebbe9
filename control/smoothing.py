"""Jerk-limited smoothing of joint targets with ruckig, at the control rate.

Each ``update`` advances one control period toward the latest target (position and
velocity), never exceeding the per-joint velocity, acceleration and jerk limits, and returns
the smoothed (q, dq, ddq) that goes into LowCmd. Targets may change at every tick (online
trajectory generation); ruckig re-plans from the current smoothed state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ruckig import InputParameter, OutputParameter, Result, Ruckig

from models.config import Annotated, Positive, Range
from models.g1 import constants as C


@dataclass
class SmoothingConfig:
    """Limits as fractions of the G1's joint velocity limits, and absolute acc/jerk."""

    velocity_scale: Annotated[float, Range(0.0, 1.0, lo_open=True)] = 0.1  # of each joint's URDF velocity limit
    max_acceleration_rad_s2: Positive = 10.0
    max_jerk_rad_s3: Positive = 200.0


def g1_limits(cfg: SmoothingConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(velocity, acceleration, jerk) limits per motor, motor order."""
    v = np.array([j.dq_max_rad_s for j in C.JOINTS]) * cfg.velocity_scale
    a = np.full(C.NUM_MOTORS, cfg.max_acceleration_rad_s2)
    jk = np.full(C.NUM_MOTORS, cfg.max_jerk_rad_s3)
    return v, a, jk


class JointSmoother:
    """ruckig online trajectory generation for ``n`` joints at period ``dt_s``."""

    def __init__(self, dt_s: float, max_velocity, max_acceleration, max_jerk,
                 q_min=None, q_max=None):
        n = len(max_velocity)
        self.n = n
        self.dt_s = dt_s
        self.otg = Ruckig(n, dt_s)
        self.inp = InputParameter(n)
        self.out = OutputParameter(n)
        self.inp.max_velocity = list(map(float, max_velocity))
        self.inp.max_acceleration = list(map(float, max_acceleration))
        self.inp.max_jerk = list(map(float, max_jerk))
        if q_min is not None and q_max is not None:
            self.inp.min_position = list(map(float, q_min))
            self.inp.max_position = list(map(float, q_max))
        self.q_min = None if q_min is None else np.asarray(q_min, float)
        self.q_max = None if q_max is None else np.asarray(q_max, float)
        self.errors = 0

    @classmethod
    def for_g1(cls, dt_s: float, cfg: SmoothingConfig | None = None) -> "JointSmoother":
        v, a, jk = g1_limits(cfg or SmoothingConfig())
        lo = [j.q_min_rad for j in C.JOINTS]
        hi = [j.q_max_rad for j in C.JOINTS]
        return cls(dt_s, v, a, jk, lo, hi)

    def reset(self, q: np.ndarray, dq: np.ndarray | None = None) -> None:
        q = np.asarray(q, float)
        self.inp.current_position = list(q)
        self.inp.current_velocity = list(np.zeros(self.n) if dq is None else np.asarray(dq, float))
        self.inp.current_acceleration = [0.0] * self.n
        self.set_target(q)

    def set_target(self, q: np.ndarray, dq: np.ndarray | None = None) -> None:
        q = np.asarray(q, float)
        if self.q_min is not None:
            q = np.clip(q, self.q_min, self.q_max)
        self.inp.target_position = list(q)
        if dq is None:
            self.inp.target_velocity = [0.0] * self.n
        else:
            v = np.clip(np.asarray(dq, float), -np.array(self.inp.max_velocity), np.array(self.inp.max_velocity))
            self.inp.target_velocity = list(v)

    def update(self, periods: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance ``periods`` periods (more than one when the caller's loop missed ticks, so
        the reference keeps to the clock). Returns (q, dq, ddq), each (n,)."""
        for _ in range(max(1, int(periods))):
            res = self.otg.update(self.inp, self.out)
            if res not in (Result.Working, Result.Finished):
                # Keep the last smoothed state (never jump); count and let the caller see it.
                self.errors += 1
                return (np.array(self.inp.current_position), np.array(self.inp.current_velocity),
                        np.array(self.inp.current_acceleration))
            self.out.pass_to_input(self.inp)
        return np.array(self.out.new_position), np.array(self.out.new_velocity), np.array(self.out.new_acceleration)

    @property
    def finished(self) -> bool:
        return np.allclose(self.inp.current_position, self.inp.target_position, atol=1e-6) and \
            np.allclose(self.inp.current_velocity, 0.0, atol=1e-6)
