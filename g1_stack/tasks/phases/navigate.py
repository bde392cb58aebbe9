"""Navigate: the diffusion planner in the loop. ``VisionNavigator`` turns head-camera images into a path for the
follower; the ``Navigate`` phase runs it on the walker until the robot stands at the goal.

At ``nav.plan_hz`` of robot time: the head camera image -> ``DiffusionPlanner.plan`` (``goal_nav`` or ``explore``)
-> lifted with the camera pose from the controller's own kinematics -> checked against the plan's own predictions
(every waypoint on the floor plane, predicted traversable at its pixel, and the robot's footprint beside the path:
the paper's check without external sensors) -> the path follower -> the ruckig command limiter -> the walker. A
rejected plan is counted; the robot follows the last accepted path through ``nav.keep_rejects`` rejections in a
row, then slows to a stand until ``nav.resume_accepts`` plans in a row pass (``nav.on_reject: stop``; ``keep``
follows the previous path until ``nav.stop_after_rejects``); with no usable plan for ``nav.stop_after_rejects``
plans in a row the robot stands (``stopped_no_plan``); it never crashes.

``goal_nav``: the goal estimate is the median of the last ``nav.goal_filter_n`` planned goals; once within
``nav.freeze_m`` of the robot it is frozen (the planner's labels start 0.9 m from the goal; closer, the camera sees
mostly the table) and walked to; the robot arrives within ``nav.arrive_m`` of it by its own estimate. With
``nav.goal_refine: depth`` the head camera's depth stream measures the goal point
(``perception.tabletop.table_approach_point``) once the estimate is within ``nav.depth_within_m``; the goal freezes
when the estimate or the measurement (median of the last ``nav.goal_filter_n``, at least ``MIN_GOAL_MEASUREMENTS``)
is within ``nav.freeze_m``, and the robot then walks only to the measurement, holonomically (``nav.final_move``),
ending face-on to the table; with no measurement it stands, looking (never walks blind to the planner's estimate).
``explore`` walks; with no usable plan for ``nav.stop_after_rejects`` plans in a row it turns in place
(``nav.search_turn_rad_s``) until a plan passes. A plan whose goal cannot be seen (attention peak under
``nav.min_goal_attention``) is not planned at all: it counts as rejected ("goal not visible").
With ``nav.planner: nomad`` the NoMaD-style policy (``planner.nomad``) plans instead, from the image and a goal
picture (none: exploring); its waypoints are followed as they come (it predicts nothing to check them by).
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from control.kinematics import base_velocity_world, base_yaw
from control.locomotion.commands import PathFollower, PoseApproach
from planner import GOAL_STANDOFF_M
from planner.geometry import lift, project

from ...perception.tabletop import depth_points, noisy_depth, table_approach_point
from ...perception.targets import camera_pose
from ..episode import Phase
from .walker import Walker

MIN_GOAL_MEASUREMENTS = 3  # depth measurements of the goal before they alone may freeze it


def goal_visible(attention: np.ndarray, cfg) -> bool:
    """Can the planner see a goal: the attention map's peak reaches ``cfg.min_goal_attention``."""
    return bool(np.isfinite(attention).all() and float(np.max(attention)) >= cfg.min_goal_attention)


def check_plan(plan, pts: np.ndarray, cfg, T_world_cam: np.ndarray | None = None, K: np.ndarray | None = None) -> str | None:
    """None if the plan is usable, else why not (judged by the plan's own predictions): every
    waypoint on the floor plane and predicted traversable, and (given the camera) the robot's
    footprint too: points ``footprint_half_width_m`` either side of the path, where in view."""
    if not np.all(np.isfinite(pts)):
        return "non-finite lift"
    if np.any(np.abs(pts[:, 2]) > cfg.max_off_floor_m):
        return "waypoint off the floor plane"
    u = np.clip(np.round(plan.waypoints_px[:, 0]).astype(int), 0, 63)
    v = np.clip(np.round(plan.waypoints_px[:, 1]).astype(int), 0, 63)
    if np.min(plan.traversability[v, u]) < cfg.min_traversability:
        return "waypoint on predicted non-traversable ground"
    if T_world_cam is not None and cfg.footprint_half_width_m > 0:
        d = np.diff(pts[:, :2], axis=0)
        n = np.column_stack([-d[:, 1], d[:, 0]]) / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
        mid = 0.5 * (pts[1:, :2] + pts[:-1, :2])
        side = np.vstack([mid + cfg.footprint_half_width_m * n, mid - cfg.footprint_half_width_m * n])
        px, depth = project(np.column_stack([side, np.zeros(len(side))]), T_world_cam, K)
        seen = (depth > 0.1) & np.all((px >= 0) & (px <= 63), axis=1)
        if seen.any():
            uu, vv = np.round(px[seen]).astype(int).T
            if np.min(plan.traversability[vv, uu]) < cfg.min_traversability:
                return "robot footprint on predicted non-traversable ground"
    return None


class VisionNavigator:
    """Planner -> lift -> check -> goal estimate -> path follower, one planning tick at a time.

    ``mode``: ``goal_nav`` (attention predicted from RGB, or given by ``attention_fn``) or
    ``explore``. ``attention_fn(rgb, data)`` returns the attention map to condition on (ground
    truth for the baseline, matched from a reference image for ``ref_goal``) or None. ``command``
    gives the (vx, vy, wz) to send; ``arrived`` is set once the frozen goal is reached.
    """

    def __init__(self, scn, mode: str, planner, camera, kin_model, joints, seed: int,
                 attention_fn=None, straight_goal=None, depth_camera=None, goal_image=None):
        self.scn, self.nav, self.mode = scn, scn.nav, mode
        # nav.planner nomad: ``planner`` is a ``NomadPolicy``; its waypoints have no predictions to check them by
        self.nomad, self.goal_image = scn.nav.planner == "nomad", goal_image
        self.planner, self.cam, self.K = planner, camera, camera.intrinsics.K
        self.kin_model, self.kin_data, self.joints = kin_model, mujoco.MjData(kin_model), joints
        self.seed, self.attention_fn, self.straight_goal = seed, attention_fn, straight_goal
        self.follower = None
        self.planned_goal = self.frozen_goal = None
        self.recent_goals: list[np.ndarray] = []
        self.plans = self.rejected = self.rejects_in_row = self.accepts_in_row = 0
        self.halted = False  # stopped after rejections, until nav.resume_accepts plans in a row pass
        self.reasons: dict[str, int] = {}
        self.plan_ms: list[float] = []
        self.frames: list = []
        self.log_plan: list = []
        self.no_plan_stops = 0  # times nav.stop_after_rejects plans in a row were rejected
        self.arrived_t = None
        self.frozen_halted = False  # the goal was frozen while no plan passed (nav.freeze_halted_m)
        self.depth_cam = depth_camera  # nav.goal_refine: depth
        self.origin_xy = None  # where the robot started, by its own odometry
        self.goal_measured: list[np.ndarray] = []
        self.depth_looks = 0
        self.depth_rng = np.random.default_rng([seed, 79])

    @property
    def stopped_no_plan(self) -> bool:
        """Standing now because the last ``nav.stop_after_rejects`` plans were all rejected."""
        return self.rejects_in_row >= self.nav.stop_after_rejects

    @property
    def planning(self) -> bool:
        """Planning ticks still wanted: the goal not frozen yet, or (``nav.goal_refine: depth``)
        being measured while the robot walks to it."""
        return self.arrived_t is None and (self.frozen_goal is None or self.depth_cam is not None)

    def plan_tick(self, t: float, est, data) -> None:
        """One planning step on the current head-camera image (``data``: what the camera renders)."""
        nav = self.nav
        xy = est.q[0:2].copy()
        if self.origin_xy is None:
            self.origin_xy = xy.copy()
        if self.depth_cam is not None and self.planned_goal is not None and \
                np.linalg.norm(self.planned_goal - xy) < nav.depth_within_m:
            self._measure_goal(est, data)
            if self.frozen_goal is None and len(self.goal_measured) >= MIN_GOAL_MEASUREMENTS and \
                    np.linalg.norm(self.measured_goal - xy) < nav.freeze_m:
                self._freeze(xy)  # the measured goal is near (the planner's may lie beyond the table)
        if self.frozen_goal is not None:
            return
        t0 = time.perf_counter()
        if self.straight_goal is not None:
            pts = np.column_stack([np.linspace(xy, self.straight_goal, 8), np.zeros(8)])
            why = None
        elif self.nomad:
            T = camera_pose(self.kin_model, self.joints, est.q, self.kin_data)
            rgb = self.cam.rgb(data)
            pts = self.planner.plan(rgb, T, self.goal_image, seed=self.seed * 1000 + self.plans)
            why = None if np.all(np.isfinite(pts)) else "non-finite waypoints"
            if len(self.frames) < 4 and self.plans % 10 == 0:
                self.frames.append((rgb, project(pts, T, self.K)[0], None, f"head camera, NoMaD plan {self.plans}"))
        else:
            T = camera_pose(self.kin_model, self.joints, est.q, self.kin_data)
            rgb = self.cam.rgb(data)  # the head camera's image (rendered by the simulator)
            attn = self.attention_fn(rgb, data) if self.attention_fn is not None else None
            if attn is not None and self.mode == "goal_nav" and not goal_visible(attn, nav):
                p, why = None, "goal not visible"
            else:
                p = self.planner.plan(rgb, self.mode, attention=attn, seed=self.seed * 1000 + self.plans)
                pts = lift(p.waypoints_px, p.depths_m, T, self.K)
                why = check_plan(p, pts, nav, T, self.K)
                if why is None and attn is None and self.mode == "goal_nav" and not goal_visible(p.attention, nav):
                    why = "goal not visible"
            if len(self.frames) < 4 and self.plans % 10 == 0:
                self.frames.append((rgb, None if p is None else p.waypoints_px.copy(),
                                    None if p is None else p.attention.copy(),
                                    f"head camera, plan {self.plans}" + (f" ({why})" if why else "")))
        self.plan_ms.append((time.perf_counter() - t0) * 1e3)
        self.plans += 1
        if why is not None:
            self.rejected += 1
            self.rejects_in_row += 1
            self.accepts_in_row = 0
            self.reasons[why] = self.reasons.get(why, 0) + 1
            # the last accepted path was checked: it is followed through a few rejections (stop and
            # go at the planning rate unsettles the gait); then the robot slows to a stand
            keep = nav.keep_rejects if nav.on_reject == "stop" else nav.stop_after_rejects - 1
            if self.rejects_in_row > keep:
                self.follower = None
                self.halted = True
            if self.rejects_in_row == nav.stop_after_rejects:
                self.no_plan_stops += 1
            if self.mode == "goal_nav" and self.halted and self.planned_goal is not None and \
                    nav.near_goal_no_plan != "none" and np.linalg.norm(self.planned_goal - xy) < nav.near_goal_m:
                self._freeze(xy, est, data)  # near the goal with no plan passing: the last goal estimate is final
                if nav.near_goal_no_plan == "stop":
                    self.arrived_t, self.follower = t, None
            return
        self.rejects_in_row = 0
        self.accepts_in_row += 1
        self._update_goal(t, xy, pts, est, data)
        if self.frozen_goal is None and (not self.halted or self.accepts_in_row >= nav.resume_accepts):
            self.halted = False  # halted: resume on a few good plans
            self.follower = PathFollower(np.vstack([xy[None], pts[:, :2]]), self.scn.follower)

    def _update_goal(self, t: float, xy: np.ndarray, pts: np.ndarray, est=None, data=None) -> None:
        """The goal estimate: the median of the last planned goals; frozen once near (goal_nav)."""
        self.recent_goals.append(pts[-1, :2])
        self.planned_goal = np.median(np.array(self.recent_goals[-self.nav.goal_filter_n:]), axis=0)
        self.log_plan.append((t, *pts[-1, :2]))
        if self.mode == "goal_nav" and np.linalg.norm(self.planned_goal - xy) < self.nav.freeze_m:
            # near the goal the camera sees mostly the goal; the planner's labels start 0.9 m
            # out, so the goal estimate is frozen here and walked to
            self._freeze(xy, est, data)

    def _freeze(self, xy: np.ndarray, est=None, data=None) -> None:
        """Freeze the goal estimate and walk to it. With ``nav.goal_refine: depth`` the robot walks
        only to a measured goal (``_walk_to_measured``; none yet: it stands, measuring at plan_hz)."""
        away = xy - self.planned_goal
        self.frozen_goal = self.planned_goal + self.nav.stop_short_m * away / max(np.linalg.norm(away), 1e-9)
        self.frozen_halted = self.halted
        if self.depth_cam is None:
            self.follower = PathFollower(np.vstack([xy[None], self.frozen_goal[None]]), self.scn.follower)
        else:
            self.follower = None
            if self.measured_goal is None and est is not None:
                self._measure_goal(est, data)
            self._walk_to_measured()

    @property
    def measured_goal(self) -> np.ndarray | None:
        """The depth-measured goal: the median of the last ``nav.goal_filter_n`` measurements."""
        if not self.goal_measured:
            return None
        return np.median(np.array(self.goal_measured[-self.nav.goal_filter_n:]), axis=0)

    def _measure_goal(self, est, data) -> None:
        """``nav.goal_refine: depth``: one depth image measures the goal point in front of the table
        the planner's goal estimate points at; from the first goal estimate on, until within
        ``nav.refine_until_m`` of the frozen goal. Once frozen, the robot walks to the measurement."""
        xy = est.q[0:2]
        if self.frozen_goal is not None and np.linalg.norm(self.frozen_goal - xy) < self.nav.refine_until_m:
            return
        cfg = self.nav.depth
        T = camera_pose(self.kin_model, self.joints, est.q, self.kin_data)
        depth = noisy_depth(self.depth_cam.depth(data), cfg.sigma_at_1m_m, cfg.dropout, self.depth_rng)
        self.depth_looks += 1
        p = table_approach_point(depth_points(depth, T, self.depth_cam.intrinsics.K), self.planned_goal,
                                 self.origin_xy, GOAL_STANDOFF_M, from_xy=xy)
        if p is not None:
            self.goal_measured.append(p)
            if self.frozen_goal is not None:
                self._walk_to_measured()

    def _walk_to_measured(self) -> None:
        """A holonomic move to the measured goal, ending face-on to the table (the goal lies
        between the table and where the robot came from)."""
        p = self.measured_goal
        if p is None:
            return
        self.frozen_goal = p
        face = p - self.origin_xy
        self.follower = PoseApproach(p, float(np.arctan2(face[1], face[0])), self.nav.final_move)

    def command(self, t: float, est) -> np.ndarray:
        """(vx, vy, wz) in the heading frame; marks the arrival at the frozen goal."""
        if self.frozen_goal is not None and self.arrived_t is None and \
                np.linalg.norm(est.q[0:2] - self.frozen_goal) < self.nav.arrive_m:
            self.arrived_t = t
            self.follower = None
        if self.follower is None:
            if self.mode == "explore" and self.stopped_no_plan and self.nav.search_turn_rad_s:
                # exploring with no usable plan in view: turn in place until one passes (the
                # footprint does not move; the turn direction alternates with each stop)
                return np.array([0.0, 0.0, self.nav.search_turn_rad_s * (1 if self.no_plan_stops % 2 else -1)])
            return np.zeros(3)
        pose = (est.q[0], est.q[1], base_yaw(est.q))
        if isinstance(self.follower, PathFollower):  # its stopping lead needs the measured velocity; PoseApproach's
            return self.follower.command(*pose, base_velocity_world(est.q, est.v))  # short moves have none
        return self.follower.command(*pose)

    def report(self) -> dict:
        return {"plans": self.plans, "plans_rejected": self.rejected, "reject_reasons": dict(self.reasons),
                "goal_depth_looks": self.depth_looks, "goal_depth_measured": len(self.goal_measured),
                "no_plan_stops": self.no_plan_stops, "goal_frozen_while_halted": self.frozen_halted,
                "plan_ms_mean": round(float(np.mean(self.plan_ms)), 2) if self.plan_ms else None,
                "planned_goal_xy": None if self.planned_goal is None else [float(v) for v in self.planned_goal]}


class Navigate(Phase):
    """The walker driven by a ``VisionNavigator`` from ``nav.stand_before_s`` on. The episode ends ("arrived")
    ``end_after_s`` after the arrival once the walker stands; or, with ``handover_after_s``, the phase hands over
    then (checked before the tick's command), and after ``timeout_s`` (from its start) it ends the episode
    ("nav_timeout")."""

    name = "navigate"

    def __init__(self, walker: Walker, navigator: VisionNavigator, nav_cfg, end_after_s: float | None = 1.0,
                 handover_after_s: float | None = None, timeout_s: float | None = None):
        self.walker, self.navigator, self.cfg = walker, navigator, nav_cfg
        self.end_after_s, self.handover_after_s, self.timeout_s = end_after_s, handover_after_s, timeout_s
        self.handover = handover_after_s is not None
        self.start_xy: np.ndarray | None = None  # where navigation began, by the robot's own estimate

    def start(self, ep, state, t):
        self.t0 = t
        self.n_plan = max(1, int(round(1.0 / (self.cfg.plan_hz * ep.dt))))
        self.walker.reset(state, ep.start_pose())

    def command(self, ep, state, t):
        est, nav = self.walker.estimate, self.navigator
        want = np.zeros(3)
        if est is not None:
            if t >= self.cfg.stand_before_s and ep.k % self.n_plan == 0 and nav.planning:
                nav.plan_tick(t, est, ep.truth_data())
            if self.start_xy is None and t >= self.cfg.stand_before_s:
                self.start_xy = est.q[0:2].copy()
            want = nav.command(t, est)
            if self.handover and nav.arrived_t is not None and self.walker.standing \
                    and t - nav.arrived_t > self.handover_after_s:
                return None
            if self.timeout_s is not None and t - self.t0 > self.timeout_s:
                self.status, self.handover = "nav_timeout", False
                return None
        return self.walker.step(want, state, t)

    def after_tick(self, ep, t):
        nav = self.navigator
        if self.end_after_s is not None and nav.arrived_t is not None and self.walker.standing \
                and t - nav.arrived_t > self.end_after_s:
            return "arrived"
        return None
