"""Walk: the walker follows a schedule of velocity commands, or a path follower on its own odometry."""

from __future__ import annotations

import numpy as np

from control.kinematics import base_velocity_world, base_yaw
from control.locomotion.commands import PathFollower

from ...sim.monitors import SlipMonitor
from ..episode import Phase
from .walker import Walker


class Walk(Phase):
    """``schedule``: (t_start, t_end, (vx, vy, wz)) in robot time, or ``follower``: a ``PathFollower`` started at
    ``stand_before_s``. Logs the truth every metrics period (base velocity in the heading frame, position, foot
    slip, the command, the controller's position estimate). With a follower the walk ends ("arrived") 1 s after it
    is done and the walker stands."""

    name = "walk"

    def __init__(self, walker: Walker, stand_before_s: float, schedule=None, follower: PathFollower | None = None,
                 clearance=None):
        self.walker, self.stand_before_s = walker, stand_before_s
        self.schedule, self.follower, self.clearance = schedule or [], follower, clearance
        self.goal_reached_t: float | None = None
        self.want = np.zeros(3)
        self.log: dict[str, list] = {"t": [], "v": [], "cmd": [], "xy": [], "est_xy": []}

    def start(self, ep, state, t):
        self.slip = SlipMonitor(ep.world)
        self.walker.reset(state, ep.start_pose())

    def _wanted(self, t: float) -> np.ndarray:
        if self.follower is not None:
            est = self.walker.estimate
            want = np.zeros(3)
            if t >= self.stand_before_s and est is not None:
                want = self.follower.command(est.q[0], est.q[1], base_yaw(est.q), base_velocity_world(est.q, est.v))
            if self.follower.done and self.goal_reached_t is None:
                self.goal_reached_t = t
            return want
        want = np.zeros(3)
        for a, b, c in self.schedule:
            if a <= t < b:
                want = c
        return want

    def command(self, ep, state, t):
        self.want = self._wanted(t)
        return self.walker.step(self.want, state, t)

    def sample(self, ep, t):
        data = ep.truth.data
        self.slip.update(data)
        if self.clearance is not None:
            self.clearance.update(data)
        self.log["t"].append(ep.time_s)
        self.log["v"].append(ep.truth.base_velocity_heading())
        self.log["cmd"].append(self.want.copy())
        self.log["xy"].append(ep.truth.base_xy())
        e = self.walker.estimate
        self.log["est_xy"].append(e.q[0:2].copy() if e is not None else np.zeros(2))

    def after_tick(self, ep, t):
        if self.follower is not None and self.goal_reached_t is not None and self.walker.standing \
                and t - self.goal_reached_t > 1.0:
            return "arrived"
        return None
