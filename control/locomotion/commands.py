"""Locomotion command layer: limits on the velocity command (vx, vy, wz), and a path follower.

Both speak the interface of Unitree's ``LocoClient.Move(vx, vy, vyaw)``: a planar velocity in
the robot's heading frame, so the same layer drives this stack's walking controller or the
robot's own locomotion service.

- ``CommandLimiter``: clips each component to its velocity limit and passes the command
  through ruckig's velocity interface, so its rate of change never exceeds the acceleration
  limit (and its second derivative the jerk limit).
- ``PathFollower``: waypoints in the world (odometry) frame -> (vx, vy, wz): pure pursuit on a
  carrot a lookahead distance along the path, speed reduced with the distance to the goal
  (v <= sqrt(2 a d), and a proportional law at the end) and with the heading error; stops
  inside ``goal_tolerance_m`` and, when asked, turns in place to the final heading. Given the
  measured velocity, d is the distance left after the walker's stopping lead (``stop_lead_s``):
  a walker keeps going for about one step after its command drops.
- ``PoseApproach``: a short holonomic move to a pose (the stance before a reach).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ruckig import ControlInterface, InputParameter, OutputParameter, Result, Ruckig, RuckigError

from models.config import Annotated, NonNegative, Positive, Range

from ..numeric import clamp
from .gait import rot, wrap


@dataclass
class CommandLimits:
    max_vx_m_s: Positive = 0.5
    min_vx_m_s: Annotated[float, Range(hi=0.0)] = -0.3
    max_vy_m_s: Positive = 0.25
    max_wz_rad_s: Positive = 0.8
    # d/dt of (vx, vy, wz) [m/s^2, m/s^2, rad/s^2]; the walker lags its command by about a step on top of this ramp
    max_acc: tuple[Positive, Positive, Positive] = (1.0, 0.8, 1.0)
    max_jerk: tuple[Positive, Positive, Positive] = (4.0, 4.0, 4.0)
    # speeding up forward past fast_vx_m_s, vx changes by at most fast_max_acc_x_m_s2 (the jerk limit anticipated, so
    # the lower limit holds from that speed on); slowing down keeps max_acc: 0.7 m/s from standing needs it [m/s]
    fast_vx_m_s: Annotated[float, Range(lo=0.0, zero="off")] = 0.45
    fast_max_acc_x_m_s2: Positive = 0.3


class CommandLimiter:
    def __init__(self, dt_s: float, limits: CommandLimits | None = None):
        self.lim = lim = limits or CommandLimits()
        self.dt = dt_s
        self.otg = Ruckig(3, dt_s)
        self.inp = InputParameter(3)
        self.out = OutputParameter(3)
        self.inp.control_interface = ControlInterface.Velocity
        self.inp.max_velocity = [10.0, 10.0, 10.0]  # unused by the velocity interface
        self.inp.max_acceleration = list(map(float, lim.max_acc))
        self.inp.min_acceleration = [-float(a) for a in lim.max_acc]
        self.inp.max_jerk = list(map(float, lim.max_jerk))
        # the forward speed from which the lower forward acceleration is switched in: early by the speed gained while
        # the jerk limit brings the acceleration down from max_acc to it
        a0, a1, j = float(lim.max_acc[0]), min(lim.fast_max_acc_x_m_s2, float(lim.max_acc[0])), float(lim.max_jerk[0])
        self.fast_on_vx = lim.fast_vx_m_s - (a0 * a0 - a1 * a1) / (2.0 * j) if lim.fast_vx_m_s > 0 else np.inf
        self.fast_fallbacks = 0  # periods the lowered limit could not be planned and the current acceleration held
        self.fallbacks = 0  # periods ruckig could not plan at all: a plain rate limit moved the command
        self.rejected = 0  # commands with a non-finite component (that component kept its previous target)
        self._acc = [float(a) for a in lim.max_acc]  # the acceleration limits, and with the forward one lowered
        self._acc_fast = [min(self._acc[0], float(lim.fast_max_acc_x_m_s2))] + self._acc[1:]
        self._dv_max = np.asarray(self._acc) * dt_s  # the fallback's largest change per period
        self.reset()

    def reset(self, v0=(0.0, 0.0, 0.0)) -> None:
        self.inp.current_position = [0.0, 0.0, 0.0]
        self.inp.current_velocity = list(map(float, v0))
        self.inp.current_acceleration = [0.0, 0.0, 0.0]
        self.value = np.array(v0, float)
        self.target = self.clip(self.value)

    def clip(self, cmd) -> np.ndarray:
        lim = self.lim
        return np.array([clamp(cmd[0], lim.min_vx_m_s, lim.max_vx_m_s),
                         clamp(cmd[1], -lim.max_vy_m_s, lim.max_vy_m_s),
                         clamp(cmd[2], -lim.max_wz_rad_s, lim.max_wz_rad_s)])

    def update(self, cmd) -> np.ndarray:
        """One period toward the (clipped) command; returns the limited (vx, vy, wz).

        Never raises on a command: a non-finite component keeps the previous target (counted in ``rejected``), and a
        period ruckig cannot plan moves each axis by at most its acceleration limit toward the target (counted in
        ``fallbacks``), so a bad command or a solver edge case cannot stop the physics loop."""
        cmd = np.asarray(cmd, float).reshape(3)
        bad = ~np.isfinite(cmd)
        if bad.any():
            self.rejected += 1
            cmd = np.where(bad, self.target, cmd)
        target = self.clip(cmd)
        self.target = target
        self.inp.target_velocity = list(map(float, target))
        self.inp.target_acceleration = [0.0, 0.0, 0.0]
        vx = self.inp.current_velocity[0]
        fast = vx >= self.fast_on_vx and target[0] > vx
        self.inp.max_acceleration = self._acc_fast if fast else self._acc  # (the binding copies lists: set them whole)
        res = self._plan()
        if res is None and fast:
            # braking an acceleration above the lowered limit onto a target just ahead can fail in ruckig (walk_random
            # seed 4: 0.448 m/s^2 against 0.3, 0.025 m/s short of the target): for this period the limit is the
            # current acceleration, the trajectory it was on
            self.fast_fallbacks += 1
            self.inp.max_acceleration = [max(self._acc_fast[0], float(self.inp.current_acceleration[0]))] + self._acc[1:]
            res = self._plan()
        if res is None:
            self.fallbacks += 1
            return self._rate_limited(target)
        self.out.pass_to_input(self.inp)
        self.value = np.array(self.out.new_velocity, float)
        return self.value.copy()

    def _plan(self):
        """ruckig's result for this period, or None where it could not plan it."""
        try:
            res = self.otg.update(self.inp, self.out)
        except RuckigError:
            return None
        return res if res in (Result.Working, Result.Finished) else None

    def _rate_limited(self, target: np.ndarray) -> np.ndarray:
        """One period of a plain rate limit toward ``target`` (each axis by at most max_acc x dt); ruckig goes on
        from the velocity and acceleration this leaves (the acceleration within its limits)."""
        v = np.asarray(self.inp.current_velocity, float)
        step = np.clip(target - v, -self._dv_max, self._dv_max)
        self.inp.current_velocity = list(map(float, v + step))
        self.inp.current_acceleration = list(map(float, step / self.dt))
        self.value = v + step
        return self.value.copy()

    def counters(self) -> dict:
        """For metrics.json: commands with non-finite parts, periods on the fallbacks."""
        return {"rejected": self.rejected, "fast_fallbacks": self.fast_fallbacks, "fallbacks": self.fallbacks}


@dataclass
class PathFollowerConfig:
    cruise_speed_m_s: Positive = 0.3
    lookahead_m: Positive = 0.4
    goal_tolerance_m: Positive = 0.08
    heading_tolerance_rad: Positive = 0.1
    k_heading: NonNegative = 1.0  # wz = k_heading * heading error
    max_wz_rad_s: Positive = 0.6
    decel_m_s2: Positive = 0.15  # speed <= sqrt(2 a d) near the goal
    k_goal: Positive = 1.0  # ... and <= k_goal * d [1/s]
    lateral_gain: NonNegative = 0.0  # 0: walk forward and turn (unicycle); >0 also side-step toward the path
    # the walker's stopping lead: the distance to the goal is taken short by (measured velocity toward the goal) x
    # this, for the speed law and the stop; the walker lags its command by about a step, then squares up [s]
    stop_lead_s: NonNegative = 0.35
    align_final_heading: bool = False


class PathFollower:
    def __init__(self, waypoints_xy, cfg: PathFollowerConfig | None = None, final_heading: float | None = None):
        pts = np.asarray(waypoints_xy, float)[:, :2]
        if len(pts) < 1:
            raise ValueError("PathFollower needs at least one waypoint")
        self.cfg = cfg or PathFollowerConfig()
        self.pts = pts
        self.final_heading = final_heading
        self.seg = 0  # index of the segment the robot is on (pts[seg] -> pts[seg + 1])
        self.done = False

    @property
    def goal(self) -> np.ndarray:
        return self.pts[-1]

    def _carrot(self, p: np.ndarray) -> np.ndarray:
        pts = self.pts
        if len(pts) == 1:
            return pts[0]
        # advance the segment index past segments whose end is closer than the projection
        while self.seg < len(pts) - 2:
            a, b = pts[self.seg], pts[self.seg + 1]
            ab = b - a
            s = np.dot(p - a, ab) / max(ab @ ab, 1e-12)
            if s < 1.0:
                break
            self.seg += 1
        a, b = pts[self.seg], pts[self.seg + 1]
        ab = b - a
        s = float(clamp(np.dot(p - a, ab) / max(ab @ ab, 1e-12), 0.0, 1.0))
        proj = a + s * ab
        # walk the lookahead distance along the path from the projection
        left = self.cfg.lookahead_m
        cur, k = proj, self.seg + 1
        while k < len(pts):
            dseg = np.linalg.norm(pts[k] - cur)
            if dseg >= left:
                return cur + (pts[k] - cur) * (left / max(dseg, 1e-12))
            left -= dseg
            cur, k = pts[k], k + 1
        return pts[-1]

    def command(self, x: float, y: float, yaw: float, v_xy=None) -> np.ndarray:
        """(vx, vy, wz) in the heading frame for the robot at (x, y, yaw) in the world frame, moving at ``v_xy``
        (world frame, measured; None: the stopping lead is not used)."""
        cfg = self.cfg
        p = np.array([x, y])
        d_goal = float(np.linalg.norm(self.goal - p))
        if v_xy is not None and d_goal > 1e-9:
            v_toward = max(0.0, float(np.dot(np.asarray(v_xy, float)[:2], self.goal - p)) / d_goal)
            d_goal = max(0.0, d_goal - cfg.stop_lead_s * v_toward)
        if self.done or d_goal < cfg.goal_tolerance_m:
            if self.final_heading is not None and cfg.align_final_heading:
                e = wrap(self.final_heading - yaw)
                if abs(e) > cfg.heading_tolerance_rad:
                    self.done = True
                    return np.array([0.0, 0.0, float(clamp(cfg.k_heading * e, -cfg.max_wz_rad_s, cfg.max_wz_rad_s))])
            self.done = True
            return np.zeros(3)
        carrot = self._carrot(p)
        local = rot(yaw).T @ (carrot - p)  # the carrot in the heading frame
        e_head = float(np.arctan2(local[1], local[0]))
        speed = min(cfg.cruise_speed_m_s, np.sqrt(2 * cfg.decel_m_s2 * d_goal), cfg.k_goal * d_goal)
        speed *= max(0.0, np.cos(e_head)) ** 2  # turn first when the path is behind or beside
        vx = speed
        vy = cfg.lateral_gain * local[1] if cfg.lateral_gain > 0 else 0.0
        wz = float(clamp(cfg.k_heading * e_head, -cfg.max_wz_rad_s, cfg.max_wz_rad_s))
        return np.array([vx, vy, wz])


@dataclass
class PoseApproachConfig:
    max_speed_m_s: Positive = 0.15  # short, precise moves: slow
    max_vy_m_s: Positive = 0.12
    max_wz_rad_s: Positive = 0.3
    k_pos: Positive = 1.0  # [1/s]
    k_yaw: Positive = 1.0  # [1/s]
    pos_tolerance_m: Positive = 0.03
    yaw_tolerance_rad: Positive = 0.05
    # heading off by more than this: turn in place first (0: turn and translate together); the walker drifts
    # sideways when slow lateral steps and turning are mixed
    turn_first_rad: Annotated[float, Range(lo=0.0, zero="turn and translate together")] = 0.0


class PoseApproach:
    """A short holonomic move to a pose (x, y, yaw) in the world (odometry) frame: proportional
    (vx, vy, wz) in the heading frame, saturated; for the last few decimetres before a reach,
    where pure pursuit (which turns to walk forward) would arrive with the wrong heading."""

    def __init__(self, goal_xy, goal_yaw: float, cfg: PoseApproachConfig | None = None):
        self.cfg = cfg or PoseApproachConfig()
        self.goal = np.asarray(goal_xy, float)[:2].copy()
        self.goal_yaw = float(goal_yaw)
        self.done = False

    def errors(self, x: float, y: float, yaw: float) -> tuple[np.ndarray, float]:
        """Goal offset in the heading frame (2,) and heading error [rad]."""
        return rot(yaw).T @ (self.goal - np.array([x, y])), wrap(self.goal_yaw - yaw)

    def command(self, x: float, y: float, yaw: float) -> np.ndarray:
        cfg = self.cfg
        local, e_yaw = self.errors(x, y, yaw)
        if np.linalg.norm(local) < cfg.pos_tolerance_m and abs(e_yaw) < cfg.yaw_tolerance_rad:
            self.done = True
        if self.done:
            return np.zeros(3)
        v = cfg.k_pos * local
        if cfg.turn_first_rad > 0 and abs(e_yaw) > cfg.turn_first_rad:
            v = np.zeros(2)
        n = np.linalg.norm(v)
        if n > cfg.max_speed_m_s:
            v *= cfg.max_speed_m_s / n
        return np.array([v[0], float(clamp(v[1], -cfg.max_vy_m_s, cfg.max_vy_m_s)),
                         float(clamp(cfg.k_yaw * e_yaw, -cfg.max_wz_rad_s, cfg.max_wz_rad_s))])
