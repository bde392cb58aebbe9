"""The walking controller behind its command limiter: what every walking phase drives."""

from __future__ import annotations

import numpy as np

from control.kinematics import build_pin_model
from control.locomotion.commands import CommandLimiter
from control.locomotion.walking import WalkingController
from models.g1.messages import LowCmd, LowState


class Walker:
    """``step(want, ...)``: the wanted (vx, vy, wz) in the heading frame through the ruckig limiter to the walker."""

    def __init__(self, ep, walking_cfg, limits_cfg):
        self.ctrl = WalkingController(build_pin_model(), ep.world.joints, ep.dt, walking_cfg)
        self.limiter = CommandLimiter(ep.dt, limits_cfg)

    def reset(self, state: LowState, start_xy_yaw) -> None:
        self.ctrl.reset(state, start_xy_yaw)

    @property
    def estimate(self):
        """The controller's own base estimate after its last tick (None before the first)."""
        return self.ctrl.estimate

    @property
    def standing(self) -> bool:
        return self.ctrl.standing

    def step(self, want: np.ndarray, state: LowState, t: float) -> LowCmd:
        self.ctrl.set_command(*self.limiter.update(want))
        return self.ctrl.step(state, t)
