"""Vision navigation, closed loop: the G1 walks where the diffusion planner points.

Per control tick (500 Hz): LowState -> walking controller (own odometry) -> LowCmd. At
``nav.plan_hz`` of robot time: the head camera image -> ``DiffusionPlanner.plan`` (task
``goal_nav`` or ``explore``) -> lifted with the camera pose from the controller's own
kinematics -> checked against the plan's own predictions (every waypoint on the floor plane,
predicted traversable at its pixel; the paper's check without external sensors) -> the path
follower -> the ruckig command limiter -> the walker. A rejected plan is counted; the robot
follows the last accepted path through ``nav.keep_rejects`` rejections in a row, then slows to
a stand until ``nav.resume_accepts`` plans in a row pass (``nav.on_reject: stop``; ``keep``
follows the previous path until ``nav.stop_after_rejects``); with no usable plan for
``nav.stop_after_rejects`` plans in a row the run is reported as ``stopped_no_plan`` (the
robot stands); it never crashes.

``goal_nav``: the goal estimate is the median of the last ``nav.goal_filter_n`` planned goals;
once it is within ``nav.freeze_m`` of the robot it is frozen (the planner's labels start 0.9 m
from the goal; closer, the camera sees mostly the table) and walked to; the run ends when the
robot (by its own estimate) is within ``nav.arrive_m`` of it and stands; success: the true base position within ``nav.success_m`` of
the goal point of the table the robot faces at the start (``GOAL_STANDOFF_M`` from its
footprint, on the robot's side, as in the planner's labels), no collision, no fall.
With ``nav.goal_refine: depth`` (goal_nav's default) the head camera's depth stream measures
the goal point (``tabletop.table_approach_point``: 0.45 m in front of the table top the planner's
goal estimate points at, toward where the robot started) once the estimate is within
``nav.depth_within_m``; the goal freezes when the estimate or the measurement (median of the last
``nav.goal_filter_n``, at least ``MIN_GOAL_MEASUREMENTS``) is within ``nav.freeze_m``, and the robot
then walks only to the measurement, holonomically (``nav.final_move``), ending face-on to the table;
with no measurement it stands, looking (never walks blind to the planner's estimate).
``explore`` walks for ``nav.max_duration_s``; with no usable plan for
``nav.stop_after_rejects`` plans in a row it turns in place (``nav.search_turn_rad_s``) until
a plan passes; success: no collision, no fall.
``ref_goal``: as ``goal_nav``, toward the object shown once in a reference image (rendered
from another viewpoint, cropped around the object): the attention is matched from the reference
(``DiffusionPlanner.attention_from_reference``) and the planner runs in goal mode with it.

A plan whose goal cannot be seen (attention peak under ``nav.min_goal_attention``) is not
planned at all: it is counted as rejected ("goal not visible") and the robot stops as for
any rejected plan.

Baselines on the same scenes (``nav.planner``): ``diffusion`` (default), ``gt_attention``
(the same planner fed the true attention mask), ``straight`` (a straight line to the true goal).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import mujoco
import numpy as np

from control.kinematics import base_velocity_world, base_yaw, build_pin_model
from control.locomotion.commands import CommandLimiter, PathFollower, PoseApproach
from control.locomotion.walking import WalkingController

from planner.geometry import lift

from ..robot.factory import RobotOptions, make_robot
from ..scenario import Scenario
from ..sim.monitors import ContactMonitor
from ..sim.scene import generate_scene
from ..sim.world import build_world
from ..perception.targets import camera_pose
from .walk import _clearance_to_obstacles, _yaw_of


def _face_a_table(scene, seed: int):
    """Turn the robot's start toward the nearest table (jittered): the goal is in view."""
    tables = [it for it in scene.items if it.kind == "table"]
    if not tables:
        raise ValueError("goal_nav needs a scene with a table (scene.kind: room)")
    x, y, _ = scene.robot_start_xy_yaw
    t = min(tables, key=lambda it: np.hypot(it.pos[0] - x, it.pos[1] - y))
    rng = np.random.default_rng([seed, 77])
    yaw = float(np.arctan2(t.pos[1] - y, t.pos[0] - x) + rng.uniform(-0.2, 0.2))
    scene.robot_start_xy_yaw = (x, y, yaw)
    return t


def _pick_reference_goal(scene, seed: int):
    """ref_goal: an obstacle or table at least ``REF_MIN_DISTANCE_M`` away and in view from the
    start (faced, jittered), and its reference image: the object seen once from another
    viewpoint, cropped around it, as a user would show it. Returns (item, reference rgb)."""
    from ..sim.views import SceneRenderer, reference_crop

    x, y, _ = scene.robot_start_xy_yaw
    rng = np.random.default_rng([seed, 78])
    cands = [it for it in scene.items if it.kind in ("table", "obstacle")
             and np.hypot(it.pos[0] - x, it.pos[1] - y) >= REF_MIN_DISTANCE_M]
    if not cands:
        raise ValueError(f"ref_goal: no obstacle or table {REF_MIN_DISTANCE_M} m or more from the start in this scene")
    r = SceneRenderer(scene)
    try:
        for i in rng.permutation(len(cands)):
            it = cands[i]
            yaw = float(np.arctan2(it.pos[1] - y, it.pos[0] - x) + rng.uniform(-0.2, 0.2))
            r.set_view(x, y, yaw)
            seen = np.isin(r.render()[2], r.world.item_geoms[it.name]).sum()
            if seen < REF_MIN_PIXELS:
                continue
            ref = reference_crop(r, it, rng)
            if ref is not None:
                scene.robot_start_xy_yaw = (x, y, yaw)
                return it, ref
    finally:
        r.close()
    raise ValueError("ref_goal: no candidate goal object is in view from the start in this scene")


REF_MIN_DISTANCE_M = 1.5
MIN_GOAL_MEASUREMENTS = 3  # depth measurements of the goal before they alone may freeze it
REF_MIN_PIXELS = 15


def _goal_point(scene, table, start_xy):
    from planner import GOAL_STANDOFF_M
    from planner.geometry import Occupancy

    occ = Occupancy(scene)
    to_robot = np.asarray(start_xy, float) - np.array(table.pos[:2])
    to_robot /= max(np.linalg.norm(to_robot), 1e-9)
    for dist in np.arange(0.05, 2.5, 0.05):
        p = np.array(table.pos[:2]) + dist * to_robot
        if occ.clearance(p)[0] >= GOAL_STANDOFF_M:
            return p
    return np.array(table.pos[:2]) + 1.0 * to_robot


def goal_visible(attention: np.ndarray, cfg) -> bool:
    """Can the planner see a goal: the attention map's peak reaches ``cfg.min_goal_attention``."""
    return bool(np.isfinite(attention).all() and float(np.max(attention)) >= cfg.min_goal_attention)


def _check(plan, pts: np.ndarray, cfg, T_world_cam: np.ndarray | None = None, K: np.ndarray | None = None) -> str | None:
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
        from planner.geometry import project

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

    def __init__(self, scn: Scenario, mode: str, planner, camera, kin_model, joints, seed: int,
                 attention_fn=None, straight_goal=None, depth_camera=None):
        self.scn, self.nav, self.mode = scn, scn.nav, mode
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
        else:
            T = camera_pose(self.kin_model, self.joints, est.q, self.kin_data)
            rgb = self.cam.rgb(data)  # the head camera's image (rendered by the simulator)
            attn = self.attention_fn(rgb, data) if self.attention_fn is not None else None
            if attn is not None and self.mode == "goal_nav" and not goal_visible(attn, nav):
                p, why = None, "goal not visible"
            else:
                p = self.planner.plan(rgb, self.mode, attention=attn, seed=self.seed * 1000 + self.plans)
                pts = lift(p.waypoints_px, p.depths_m, T, self.K)
                why = _check(p, pts, nav, T, self.K)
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
        from planner import GOAL_STANDOFF_M

        from ..perception.tabletop import depth_points, noisy_depth, table_approach_point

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


def nav_attention(scn: Scenario, planner, camera, world, goal_item, reference) -> object:
    """The attention source for ``nav.planner`` and the task (None: predicted from RGB)."""
    if scn.nav.planner == "gt_attention" and goal_item is not None:
        ids = world.item_geoms[goal_item.name]
        return lambda rgb, data: np.isin(camera.segmentation(data), ids).astype(np.float32)
    if reference is not None:
        return lambda rgb, data: planner.attention_from_reference(rgb, reference)
    return None


def run_navigate(scn: Scenario, seed: int, out_dir: Path | None = None, video: bool = False, viewer: bool = False,
                 robot_opts: RobotOptions | None = None) -> dict:
    wall0 = time.perf_counter()
    if robot_opts is not None and robot_opts.backend != "sim":
        raise ValueError(f"task {scn.task}: runs on the in-process simulator (it renders the head camera)")
    nav, ws = scn.nav, scn.walk_sim
    scene = generate_scene(scn.scene.kind, scn.scene.params_obj, seed)
    goal_directed = scn.task in ("goal_nav", "ref_goal")
    reference = None
    if scn.task == "ref_goal":
        goal_item, reference = _pick_reference_goal(scene, seed)
    else:
        goal_item = _face_a_table(scene, seed) if goal_directed else None
    world = build_world(scene)
    kin_model = build_world(scene, static_objects=True).model  # the controller's robot model for kinematics
    robot = make_robot(world, robot_opts, scn.safety)
    ctrl = WalkingController(build_pin_model(), world.joints, ws.control_dt_s, scn.walking)
    limiter = CommandLimiter(ws.control_dt_s, scn.command_limits)
    contacts = ContactMonitor(world)
    clearance = _clearance_to_obstacles(world)
    from planner.policy import DiffusionPlanner

    from ..sim.camera import HeadCamera
    # one torch thread: beside the controller (numpy/BLAS, pinocchio) two threads starve each other on 2 cores
    planner = DiffusionPlanner(threads=1) if nav.planner != "straight" else None
    cam = HeadCamera(world.model)
    start = scene.robot_start_xy_yaw
    goal_true = _goal_point(scene, goal_item, start[:2]) if goal_directed else None
    depth_cam = HeadCamera(world.model, nav.depth.size_px, nav.depth.size_px) \
        if goal_directed and nav.goal_refine == "depth" else None
    navigator = VisionNavigator(scn, "goal_nav" if goal_directed else "explore", planner, cam, kin_model,
                                world.joints, seed, nav_attention(scn, planner, cam, world, goal_item, reference),
                                goal_true if nav.planner == "straight" else None, depth_cam)
    ctrl.reset(robot.read(), start)
    rec = None
    if video and out_dir is not None:
        from ..sim.video import VideoRecorder
        rec = VideoRecorder(world.model, Path(out_dir) / "video.mp4")

    n_plan = max(1, int(round(1.0 / (nav.plan_hz * ws.control_dt_s))))
    n_metrics = max(1, int(round(ws.metrics_dt_s / ws.control_dt_s)))
    log_xy = []
    loop_wall = 0.0
    fell = False
    k = 0
    while robot.time_s < nav.max_duration_s - 1e-9:
        tl = time.perf_counter()
        t = robot.time_s
        state = robot.read()
        est = ctrl.odometry._last
        if t >= ws.stand_before_s and k % n_plan == 0 and est is not None and navigator.planning:
            navigator.plan_tick(t, est, robot.data)
        want = navigator.command(t, est) if est is not None else np.zeros(3)
        ctrl.set_command(*limiter.update(want))
        robot.write(ctrl.step(state, t))
        robot.advance(ws.control_dt_s)
        contacts.update(robot.data)
        if k % n_metrics == 0:
            clearance.update(robot.data)
            log_xy.append(robot.data.qpos[0:2].copy())
        loop_wall += time.perf_counter() - tl
        if rec is not None:
            rec.maybe_capture(robot.data, robot.data.xpos[1])
        k += 1
        if contacts.fell:
            fell = True
            break
        if navigator.arrived_t is not None and ctrl.standing and t - navigator.arrived_t > 1.0:
            break
    if rec is not None:
        rec.close()
    cam.close()
    if depth_cam is not None:
        depth_cam.close()
    if fell:
        status = "fell"
    elif navigator.arrived_t is not None:
        status = "arrived"
    elif navigator.stopped_no_plan:
        status = "stopped_no_plan"
    else:
        status = "timeout" if goal_directed else "explored"
    xy_end = robot.data.qpos[0:2].copy()
    goal_err = float(np.linalg.norm(xy_end - goal_true)) if goal_directed else None
    env_hits = contacts.scene_collisions
    success = bool(not fell and env_hits == 0 and (goal_err is None or goal_err <= nav.success_m))
    sim_t = robot.time_s
    metrics = {
        "scenario": scn.name, "task": scn.task, "seed": seed, "planner": nav.planner, "success": success,
        "status": status, "fell": fell, "collisions": env_hits, "self_contacts": contacts.self_contacts,
        "min_clearance_m": round(clearance.min_clearance_m, 4),
        "goal_error_m": None if goal_err is None else round(goal_err, 4),
        "goal_true_xy": None if goal_true is None else [float(v) for v in goal_true],
        "goal_item": goal_item.name if goal_item is not None else None,
        "distance_m": round(float(np.sum(np.linalg.norm(np.diff(np.array(log_xy), axis=0), axis=1))), 3)
        if len(log_xy) > 1 else 0.0,
        **navigator.report(),
        "plan_hz_sim": nav.plan_hz,
        "command_limiter": limiter.counters(),
        "real_time_factor": round(sim_t / max(loop_wall, 1e-9), 3),
        "wall_time_s": round(time.perf_counter() - wall0, 3), "sim_time_s": round(sim_t, 3),
        "collision_events": [e.as_dict() for e in contacts.events[:20]],
        "safety": robot.report() if hasattr(robot, "report") else None,
        "start_xy_yaw": [float(v) for v in start],
        "end_xy_yaw": [float(v) for v in (*robot.data.qpos[0:2], _yaw_of(robot.data))],  # truth
    }
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
        np.savez(out / "trace.npz", xy=np.array(log_xy), plans=np.array(navigator.log_plan))
        if reference is not None:
            navigator.frames.insert(0, (reference, None, None, "reference image (shown once)"))
        _plot(scene, np.array(log_xy), np.array(navigator.log_plan), goal_true, navigator.frames[:4], out / "nav.png",
              np.array(navigator.goal_measured))
    return metrics


def _plot(scene, xy, plans, goal, frames, path: Path, measured=None) -> None:
    """Bird's-eye trajectory with obstacles, planned goals and depth-measured goals, and camera
    frames with the plan."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    n = 1 + len(frames)
    fig, ax = plt.subplots(1, n, figsize=(4 * n, 4))
    ax = np.atleast_1d(ax)
    a = ax[0]
    for it in scene.items:
        if it.kind in ("table", "obstacle", "wall"):
            for g in it.geoms:
                hx, hy = (g.size[0], g.size[1]) if g.shape == "box" else (g.size[0], g.size[0])
                c, s = np.cos(it.yaw_rad), np.sin(it.yaw_rad)
                px = it.pos[0] + c * g.pos[0] - s * g.pos[1]
                py = it.pos[1] + s * g.pos[0] + c * g.pos[1]
                a.add_patch(Rectangle((px - hx, py - hy), 2 * hx, 2 * hy, angle=0.0, color="0.6"))
    if len(xy):
        a.plot(xy[:, 0], xy[:, 1], "b-", label="base (truth)")
    if len(plans):
        a.plot(plans[:, 1], plans[:, 2], "g.", ms=3, label="planned goals")
    if measured is not None and len(measured):
        a.plot(measured[:, 0], measured[:, 1], "m+", ms=5, label="goal measured by depth")
    if goal is not None:
        a.plot(goal[0], goal[1], "r*", ms=12, label="true goal")
    a.set_aspect("equal")
    a.legend(fontsize=7)
    a.set_title("bird's-eye view")
    for i, (rgb, px, attn, title) in enumerate(frames):
        b = ax[i + 1]
        b.imshow(rgb)
        if attn is not None:
            b.imshow(attn, alpha=0.35, cmap="magma")
        if px is not None:
            b.plot(px[:, 0], px[:, 1], "c.-")
        b.set_title(title, fontsize=8)
        b.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
