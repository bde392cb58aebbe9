"""Walk, then reach: the G1 starts 2-4 m from a table, walks to it where the diffusion planner
points, steps into a reaching stance located by the planner, and reaches the pre-grasp pose
of the object its head camera sees. One process, closed loop, the robot's own estimates only.

Phases (``metrics["phases"]``), each switched by the planner's context alone (task mode,
depth scale, attention), as the paper does:

1. ``navigate``: the walker at 500 Hz; at ``nav.plan_hz`` the planner in goal mode (metres,
   attention predicted from RGB: the table) through ``VisionNavigator`` (check, goal filter,
   freeze, path follower) until the robot stands at the frozen goal (or, with
   ``nav.near_goal_no_plan: stop``, where it stands once no plan passes near the goal).
2. ``approach``: the mode switch: the robot turns to the heading it walked in (the goal lies on
   the line to the table's centre), stands, and the planner runs in pre-grasp mode
   (centimetres, attention on the object) ``approach.filter_n`` times; the median lifted
   approach point gives the stance that puts the object where reaches start
   (``approach.object_forward_m`` ahead, ``approach.object_lateral_m`` aside); ``PoseApproach``
   steps there; it looks again from the stance and steps again while the stance is off by more
   than ``approach.correct_m`` (``StanceApproach``). With ``pregrasp.refine: depth`` each
   look's point is refined by the head camera's depth stream (``tabletop.py``), the robot
   turns to search when the looks see no object, the stance faces the measured table edge,
   and while stepping the depth stream tracks the object so that the stance follows it.
3. ``reach``: the controller switch: the walker hands over to the whole-body reach controller
   (standing balance, started from the walker's odometry pose); the last looks from the stance
   give the palm target; whole-body IK + ruckig execute it.

Success: the palm within ``success.pos_tol_m`` / ``success.ori_tol_rad`` of the pre-grasp pose
from the object's true pose (in the robot's frame where it reaches), no contact with the scene
in the whole episode, no fall. The reach's collision model is built from the looks
(``perceived_scene``: the measured table and object, or without depth a table top under the
approach point and the object behind it), in the robot's odometry frame (after walking, that frame has drifted from the world by several
centimetres; a model from the true geometry would sit off by as much).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import mujoco
import numpy as np

from control.ik.whole_body import rotation_error_rad
from control.kinematics import base_yaw, build_pin_model
from control.locomotion.commands import CommandLimiter, PoseApproach
from control.locomotion.gait import rot, wrap
from control.locomotion.walking import WalkingController
from control.reach import ReachController
from planner.geometry import lift

from ..robot.factory import RobotOptions, make_robot
from ..scenario import Scenario
from ..sim.monitors import ClearanceMonitor, ContactMonitor
from ..sim.scene import Scene, SceneGeom, SceneItem, generate_scene, make_table
from ..sim.world import build_world
from .navigate import VisionNavigator, _goal_point, _plot
from models.g1.pregrasp import pose_from_surface_point, side_of

from ..perception.tabletop import TableTop, median_tabletop, refine_with_depth
from ..perception.targets import camera_pose
from ..sim.truth import scene_pregrasp_target
from .pregrasp import _palm_truth, _plot_trace
from .walk import _clearance_to_obstacles, _yaw_of


def stance_for(p_object, robot_xy, heading_yaw: float, forward_m: float, lateral_m: tuple[float, float],
               side: float | None = None) -> np.ndarray:
    """Base (x, y) that puts ``p_object`` ``forward_m`` ahead and aside of the robot facing
    ``heading_yaw``: on the side it is on now (seen from ``robot_xy``; or ``side``: +1 left, -1
    right), the offset clamped into ``lateral_m``."""
    fwd, left = rot(heading_yaw).T
    p = np.asarray(p_object, float)[:2]
    lat = abs(float((p - np.asarray(robot_xy, float)[:2]) @ left))
    side = side_of(p, robot_xy, heading_yaw) if side is None else side
    return p - forward_m * fwd - side * float(np.clip(lat, *lateral_m)) * left


class StanceApproach:
    """Phase 2: turn to the heading; stand tall (the CoM at the stand keyframe's height: the
    camera where the planner's training views put it; at the walking height a look's error
    doubles, measured); look (``filter_n`` pre-grasp plans, median); lower, step to the stance,
    stand tall, look again; step again while the stance is off by more than ``correct_m`` (at
    most ``max_corrections`` times); then ``ready`` (standing tall), with ``p_obj`` the last
    looks' median approach point on the object and ``viewer`` where the camera was.

    With depth measurements (``pregrasp.refine: depth``): the looks' points are the measured
    object's; a batch of looks that sees the table but no object on it near the planner's points
    turns the robot in place (``search_turn_rad``, then twice that, toward where more of the table
    shows, then ``search_turn_rad`` to the other side; at most ``max_searches``; then
    ``failed``: the task ends standing, status ``object_not_found``, rather than stepping to a
    point the depth stream does not confirm) and looks again; the stance faces the measured
    table edge squarely (``square_to_table``), keeps ``min_edge_m`` from it, and follows the
    object while stepping (``track``). A step that carries the robot ``diverge_m`` further from
    the stance than it came is stopped (``diverged``): stand, settle, look again.

    Sub-phases: move -> rise -> look -> (lower -> move -> rise -> look)* -> done."""

    def __init__(self, cfg, xy, heading: float):
        self.cfg, self.heading = cfg, float(heading)
        self.move = PoseApproach(xy, heading, cfg.move)  # first: turn in place
        self.sub = "move"
        self.since: float | None = None
        self.batch: list[tuple] = []  # (approach point, depth measurement or None) of the current looks
        self.log: list[tuple] = []  # (t, x, y, surface point xyz) of every look
        self.stance: np.ndarray | None = None
        self.p_obj: np.ndarray | None = None
        self.viewer: np.ndarray | None = None
        self.table_top: TableTop | None = None  # the last looks' depth measurement (median), if any
        self.searches = 0
        self.side: float | None = None  # +1: the object on the robot's left (left hand), -1: right
        self._fwd_cap: float | None = None  # backing off: the stance no further forward than this
        self.backoffs = 0  # steps back from too near the edge after the corrections were used up
        self.tracks = self.track_rejects = 0  # depth measurements while stepping to the stance (inconsistent ones)
        self.diverged = 0  # steps to the stance stopped because they carried the robot away (cfg.diverge_m)
        self._move_seen, self._closest = None, np.inf
        self._search_side, self._search_from = 1.0, float(heading)
        self.corrections = 0
        self.ready = False
        self.failed = False  # the searches found no object (depth refinement): the task stops here

    @property
    def tall(self) -> bool:
        """Whether the walker should stand at the look height now."""
        return self.sub in ("rise", "look", "done")

    @property
    def looking(self) -> bool:
        """Whether pre-grasp looks are wanted now (standing tall and still)."""
        return self.sub == "look"

    def add_look(self, t: float, p_surface: np.ndarray, xy: np.ndarray, cam_pos: np.ndarray,
                 top: TableTop | None = None) -> None:
        """One look: its approach point and, with depth refinement, its table-top measurement
        (None: no table in view or no refinement)."""
        self.log.append((t, *xy, *p_surface))
        if not np.all(np.isfinite(p_surface)):
            return  # an unusable look is dropped (counted in the log), the next one is taken
        self.batch.append((np.asarray(p_surface, float), top))
        if len(self.batch) < self.cfg.filter_n:
            return
        batch, self.batch = self.batch, []
        tops = [m for _, m in batch if m is not None]
        seen = [p for p, m in batch if m is not None and m.has_object]
        if tops and not seen:
            # the depth stream shows the table but no object near the planner's points: the object
            # is out of view; turn to search, toward where more of the table shows
            if self.searches < self.cfg.max_searches:
                self.searches += 1
                if self.searches == 1:
                    c = np.median(np.array([m.top_centroid_xy for m in tops]), axis=0)
                    self._search_side, self._search_from = side_of(c, xy, self.heading), self.heading
                # one step, two steps toward where more of the table shows, then one to the other side
                steps = (1.0, 2.0, -1.0)[min(self.searches, 3) - 1]
                self.heading = float(wrap(self._search_from + steps * self._search_side * self.cfg.search_turn_rad))
                self.move = PoseApproach(np.asarray(xy, float), self.heading, self.cfg.move)
                self.sub, self.since = "lower", None
                return
            self.sub, self.failed = "failed", True  # the object is nowhere in view: stand, do not reach blind
            return
        points = np.array(seen) if seen else np.array([p for p, _ in batch])
        self.p_obj, self.viewer = np.median(points, axis=0), np.asarray(cam_pos, float)
        self.side = side_of(self.p_obj, cam_pos, self.heading)  # as the looks saw it: kept while tracking
        self.table_top = top = median_tabletop(tops)
        heading = self.heading
        if self.cfg.square_to_table and top is not None and top.normal_yaw_rad is not None:
            heading = top.normal_yaw_rad  # face the table's edge squarely at the stance
        # closer to the measured edge than the stance allows (a step overshot): the hands at rest
        # would be under the top; one more step back, past max_corrections. An edge under the
        # camera's view is nearer than that: the stance backs off by backoff_m first
        fwd, _ = rot(self.heading).T
        x_fwd = float(np.asarray(xy, float) @ fwd)
        too_close = top is not None and (not top.edge_visible or top.edge_fwd_m - x_fwd < self.cfg.min_edge_m - 0.02)
        self._fwd_cap = x_fwd - self.cfg.backoff_m if top is not None and not top.edge_visible else None
        stance = self._stance(self.p_obj, xy, heading, top)
        first = self.stance is None
        moved = np.linalg.norm(stance - xy) > self.cfg.correct_m or \
            abs(wrap(heading - self.heading)) > self.cfg.correct_yaw_rad
        correct = (moved or too_close) and self.corrections < self.cfg.max_corrections
        backoff = too_close and not correct and self.backoffs < 1
        if first or correct or backoff:
            self.corrections += 0 if first or backoff else 1
            self.backoffs += int(backoff)
            self.stance, self.heading = stance, float(heading)
            self.move = PoseApproach(stance, self.heading, self.cfg.move)
            self.sub, self.since = "lower", None
        else:
            self.sub, self.ready = "done", True

    @property
    def tracking(self) -> bool:
        """Stepping to a stance from a measured object (depth): the object can be tracked."""
        return self.sub == "move" and self.stance is not None and self.table_top is not None and not self.move.done

    def track(self, p_surface: np.ndarray, top: TableTop | None, xy: np.ndarray) -> None:
        """A depth measurement while stepping: the object's point and the stance follow it; the
        step stops short where the measured table edge comes closer than ``min_edge_m``."""
        self.tracks += 1
        if top is None or not top.has_object:
            return
        if not top.edge_visible or abs(top.top_z_m - self.table_top.top_z_m) > self.cfg.track_top_tolerance_m or \
                np.linalg.norm(np.asarray(p_surface)[:2] - self.p_obj[:2]) > self.cfg.track_jump_m:
            # the camera pose from the walking estimate is off (the top not where the standing looks
            # put it), or the point jumped: not this measurement
            self.track_rejects += 1
            return
        self.p_obj, self.table_top = np.asarray(p_surface, float), top
        self.stance = self._stance(self.p_obj, xy, self.heading, top)
        self.move.goal = self.stance.copy()

    def _stance(self, p_obj, xy, heading: float, top: TableTop | None) -> np.ndarray:
        """``stance_for``, kept ``min_edge_m`` back from a measured table edge and, backing off
        from an edge out of view, no further forward than ``_fwd_cap`` (both along
        ``self.heading``, the looks' heading; a squared stance faces it nearly so)."""
        stance = stance_for(p_obj, xy, heading, self.cfg.object_forward_m, self.cfg.object_lateral_m, self.side)
        limits = [] if top is None else [top.edge_fwd_m - self.cfg.min_edge_m]
        if self._fwd_cap is not None:
            limits.append(self._fwd_cap)
        if limits:
            fwd, _ = rot(self.heading).T
            stance = stance - max(float(stance @ fwd) - min(limits), 0.0) * fwd
        return stance

    def command(self, t: float, x: float, y: float, yaw: float, standing: bool, height_reached: bool) -> np.ndarray:
        """(vx, vy, wz); ``standing``: the walker stands; ``height_reached``: its CoM is at the
        height asked for (``tall``)."""
        if self.sub == "move" and not self.move.done:
            if self.move is not self._move_seen:  # a new move: its closest approach so far
                self._move_seen, self._closest = self.move, np.inf
            d = float(np.linalg.norm(self.move.goal - np.array([x, y])))
            self._closest = min(self._closest, d)
            if d > self._closest + self.cfg.diverge_m:
                self.move.done, self.diverged = True, self.diverged + 1  # stop: stand, settle, look again
        v = self.move.command(x, y, yaw) if self.sub == "move" else np.zeros(3)
        ok = (self.sub == "move" and self.move.done and standing) or (self.sub in ("rise", "lower") and height_reached)
        if ok:
            self.since = t if self.since is None else self.since
            if t - self.since >= (self.cfg.settle_s if self.sub != "lower" else 0.0):
                self.sub, self.since = {"move": "rise", "rise": "look", "lower": "move"}[self.sub], None
        return v


def run_walk_then_reach(scn: Scenario, seed: int, out_dir: Path | None = None, video: bool = False,
                        viewer: bool = False, robot_opts: RobotOptions | None = None) -> dict:
    wall0 = time.perf_counter()
    if robot_opts is not None and robot_opts.backend != "sim":
        raise ValueError(f"task {scn.task}: runs on the in-process simulator (it renders the head camera)")
    if scn.scene.kind != "table":
        raise ValueError(f"task walk_then_reach: scene.kind must be 'table' (a table with the target object), "
                         f"got {scn.scene.kind!r}")
    nav, ws, ap = scn.nav, scn.walk_sim, scn.approach
    scene = generate_scene(scn.scene.kind, scn.scene.params_obj, seed)
    table = scene.item("table0")
    world = build_world(scene)
    plan_world = build_world(scene, static_objects=True)  # the controller's model: kinematics, IK
    kin_model = plan_world.model
    robot = make_robot(world, robot_opts, scn.safety)
    walker = WalkingController(build_pin_model(), world.joints, ws.control_dt_s, scn.walking)
    limiter = CommandLimiter(ws.control_dt_s, scn.command_limits)
    contacts = ContactMonitor(world)
    clearance = _clearance_to_obstacles(world)
    from planner.policy import DiffusionPlanner

    from ..sim.camera import HeadCamera
    planner = DiffusionPlanner(threads=1)  # one thread beside the controller (see navigate.py)
    cam = HeadCamera(world.model)
    K = cam.intrinsics.K
    refine = scn.pregrasp.refine == "depth"
    dcfg = scn.pregrasp.depth
    depth_cam = HeadCamera(world.model, dcfg.size_px, dcfg.size_px) if refine else None
    depth_rng = np.random.default_rng(seed + 7_000_000)
    n_refined = 0
    start = scene.robot_start_xy_yaw
    goal_true = _goal_point(scene, table, start[:2])
    navigator = VisionNavigator(scn, "goal_nav", planner, cam, kin_model, world.joints, seed)
    look_com_z = _stand_keyframe_com_height(kin_model)
    walker.reset(robot.read(), start)
    rec = None
    if video and out_dir is not None:
        from ..sim.video import VideoRecorder
        rec = VideoRecorder(world.model, Path(out_dir) / "video.mp4")

    dt = ws.control_dt_s
    n_plan = max(1, int(round(1.0 / (nav.plan_hz * dt))))
    n_look = max(1, int(round(1.0 / (ap.plan_hz * dt))))
    n_metrics = max(1, int(round(ws.metrics_dt_s / dt)))
    t_limit = nav.max_duration_s + ap.max_duration_s + scn.sim.max_duration_s
    phase, phase_t0 = "navigate", 0.0
    phases: dict[str, float] = {"navigate": 0.0}
    look_frames: list = []
    approach = heading = nav_start_xy = None
    reach = reach_clear = ik_res = target = truth_target = base_at_switch = None
    settle_time = None
    status = "timeout"
    log_xy, trace = [], []
    loop_wall = 0.0
    k = 0
    while robot.time_s < t_limit - 1e-9:
        tl = time.perf_counter()
        t = robot.time_s
        state = robot.read()
        if phase in ("navigate", "approach"):
            est = walker.odometry._last
            want = np.zeros(3)
            if phase == "navigate" and est is not None:
                if t >= ws.stand_before_s and k % n_plan == 0 and navigator.planning:
                    navigator.plan_tick(t, est, robot.data)
                if nav_start_xy is None and t >= ws.stand_before_s:
                    nav_start_xy = est.q[0:2].copy()
                want = navigator.command(t, est)
                if navigator.arrived_t is not None and walker.standing and t - navigator.arrived_t > ap.settle_s:
                    phase, phase_t0, phases["approach"] = "approach", t, t  # mode switch: pre-grasp context
                    # face the way the robot walked to the table (the goal lies on the line to its
                    # centre), turning in place first so the object is in view for the looks
                    d = navigator.frozen_goal - nav_start_xy
                    heading = float(np.arctan2(d[1], d[0]))
                    approach = StanceApproach(ap, est.q[0:2], heading)
                elif t - phase_t0 > nav.max_duration_s:
                    status = "nav_timeout"
                    break
            if phase == "approach" and est is not None:
                if approach.looking and k % n_look == 0:
                    T = camera_pose(kin_model, world.joints, est.q, navigator.kin_data)
                    rgb = cam.rgb(robot.data)
                    plan = planner.plan(rgb, "pregrasp", seed=seed * 1000 + len(approach.log))
                    p_s = lift(plan.waypoints_px[-1:], plan.depths_m[-1:], T, K)[0]
                    top = None
                    if refine:  # the depth stream measures the table and the object around the planner's point
                        p_s, top = refine_with_depth(p_s, depth_cam.depth(robot.data), T, depth_cam.intrinsics.K,
                                                     approach.heading, dcfg, scn.pregrasp.palm_above_table_m, depth_rng)
                        n_refined += top is not None and top.has_object
                    if len(look_frames) < 3 and len(approach.log) % ap.filter_n == 0:
                        look_frames.append((rgb, plan.waypoints_px.copy(), plan.attention.copy(),
                                            f"pre-grasp mode, look {len(approach.log) + 1}"))
                    approach.add_look(t, p_s, est.q[0:2], T[:3, 3], top)
                elif refine and approach.tracking and k % n_look == 0:
                    # stepping to the stance: the depth stream tracks the object (no planner: the last
                    # measured point is the hint) and the stance follows it, so the odometry's drift
                    # over the step does not carry the robot into the table
                    T = camera_pose(kin_model, world.joints, est.q, navigator.kin_data)
                    p_t, top = refine_with_depth(approach.p_obj, depth_cam.depth(robot.data), T, depth_cam.intrinsics.K,
                                                 approach.heading, dcfg, scn.pregrasp.palm_above_table_m, depth_rng,
                                                 side=approach.side)
                    approach.track(p_t, top, est.q[0:2])
                walker.set_com_height(look_com_z if approach.tall else None)
                want = approach.command(t, est.q[0], est.q[1], base_yaw(est.q), walker.standing,
                                        walker.com_height_reached)
                if approach.ready and approach.stance is not None and \
                        np.linalg.norm(approach.stance - est.q[0:2]) > ap.max_stance_error_m:
                    status = "stance_not_reached"  # defined outcome: too far off to reach; the robot stands
                    break
                if approach.ready:
                    # controller switch: the walker hands over to the whole-body reach controller
                    phase, phase_t0, phases["reach"] = "reach", t, t
                    # the reach's collision model: a table and the object as the looks see them, in
                    # the robot's own (odometry) frame, where its estimate and the target live
                    seen = build_world(perceived_scene(approach.p_obj, approach.viewer, approach.heading,
                                                       approach.table_top), static_objects=True)
                    reach = ReachController(build_pin_model(), world.joints, seen.model,
                                            [int(g) for kk in ("table", "object") for g in seen.scene_geoms.get(kk, [])],
                                            scn.sim.control_dt_s, scn.ik, scn.balance, scn.smoothing)
                    reach.reset(state, (float(est.q[0]), float(est.q[1]), base_yaw(est.q)))
                    reach_clear = ClearanceMonitor(world)
                    truth_target = scene_pregrasp_target(scene, scn.pregrasp.hand, scn.pregrasp.standoff_m,
                                                         scn.pregrasp.palm_above_table_m,
                                                         (*robot.data.qpos[0:2], _yaw_of(robot.data)))
                    base_at_switch = (est.q[0:3].copy(), base_yaw(est.q), robot.data.qpos[0:3].copy(), _yaw_of(robot.data))
                    # the palm target: the last looks' median approach point, seen from the stance
                    target = pose_from_surface_point(approach.p_obj, approach.viewer, base_yaw(est.q),
                                                       scn.pregrasp.standoff_m)
                elif approach.failed:
                    status = "object_not_found"  # defined outcome: the robot stands where it is
                    break
                elif t - phase_t0 > ap.max_duration_s:
                    status = "approach_timeout"
                    break
            if phase != "reach":
                walker.set_command(*limiter.update(want))
                cmd = walker.step(state, t)
        if phase == "reach":
            t_r = t - phase_t0
            if ik_res is None and t_r >= scn.sim.stand_before_s:
                look_frames.append((cam.rgb(robot.data), None, None, "at the stance, reaching"))
                ik_res = reach.plan_reach(target.p_world, target.R_world, target.hand, t)
            cmd = reach.step(state, t)
        robot.write(cmd)
        robot.advance(dt)
        contacts.update(robot.data)
        if k % n_metrics == 0:
            clearance.update(robot.data)
            log_xy.append(robot.data.qpos[0:2].copy())
            if reach_clear is not None:
                reach_clear.update(robot.data)
                if target is not None:
                    trace.append((t, *_palm_truth(world.model, robot.data, target.hand)[0],
                                  *reach.last_balance.cop_world, *reach.last_balance.dcm_world))
        loop_wall += time.perf_counter() - tl
        if rec is not None:
            rec.maybe_capture(robot.data, robot.data.xpos[1] + np.array([0.1, 0.0, -0.1]))
        k += 1
        if contacts.fell:
            status = "fell"
            break
        if ik_res is not None and reach.settled(t, target.hand, scn.sim.settle_speed_m_s, scn.sim.settle_hold_s):
            settle_time, status = t, "reached"
            break
        if phase == "reach" and t - phase_t0 > scn.sim.max_duration_s:
            status = "reach_not_settled" if ik_res is not None else "reach_timeout"
            break
    if rec is not None:
        rec.close()
    cam.close()
    if depth_cam is not None:
        depth_cam.close()

    fell = bool(contacts.fell)
    pos_err = ori_err = None
    if target is not None:
        p_palm, R_palm = _palm_truth(world.model, robot.data, target.hand)
        pos_err = float(np.linalg.norm(p_palm - truth_target.p_world))
        ori_err = float(np.pi) if target.hand != truth_target.hand else rotation_error_rad(truth_target.R_world, R_palm)
    env_hits = contacts.scene_collisions
    success = bool(pos_err is not None and pos_err <= scn.success.pos_tol_m and ori_err <= scn.success.ori_tol_rad
                   and env_hits == 0 and not fell and status == "reached")
    stance_err = None
    if approach is not None and approach.stance is not None and "reach" in phases:
        # where the stance should have been, from the true object (the robot's estimate of the
        # object is the planner's): how well the approach put the robot where reaches start
        true_stance = stance_for(np.array(scene.item(scene.target).pos), robot.data.qpos[0:2], heading,
                                 ap.object_forward_m, ap.object_lateral_m)
        stance_err = float(np.linalg.norm(true_stance - robot.data.qpos[0:2]))
    sim_t = robot.time_s
    obj = scene.item(scene.target)
    metrics = {
        "scenario": scn.name, "task": scn.task, "seed": seed, "success": success, "status": status, "fell": fell,
        "collisions": env_hits, "self_contacts": contacts.self_contacts,
        "min_clearance_m": round(clearance.min_clearance_m, 4),
        "reach_min_clearance_m": None if reach_clear is None else round(reach_clear.min_clearance_m, 4),
        "hand_pos_error_m": None if pos_err is None else round(pos_err, 5),
        "hand_ori_error_rad": None if ori_err is None else round(ori_err, 5),
        # the commanded palm target vs the true one, each relative to the robot (estimated base vs
        # true base at the switch): what vision got wrong, without the odometry's drift
        "target_error_m": None if target is None else round(_relative_error(target.p_world, truth_target.p_world,
                                                                            base_at_switch), 5),
        "hand": None if target is None else target.hand,
        "target_hand_pos_world_m": None if truth_target is None else [float(x) for x in truth_target.p_world],
        "commanded_hand_pos_world_m": None if target is None else [float(x) for x in target.p_world],
        "estimated_minus_true_base_xy_m": [float(x) for x in (walker.odometry._last.q[0:2] - robot.data.qpos[0:2])]
        if phase != "reach" else [float(x) for x in (reach.estimate.q[0:2] - robot.data.qpos[0:2])],
        "ik_reachable": bool(ik_res.reachable) if ik_res else False,
        "ik_reason": ik_res.reason if ik_res else "not_planned",
        "phases": {kk: round(v, 3) for kk, v in phases.items()},
        "command_limiter": limiter.counters(),
        "settle_time_s": None if settle_time is None else round(settle_time, 3),
        "start_distance_m": round(float(table.pos[0] - table.geoms[0].size[0] - start[0]), 3),
        "nav_goal_error_m": None if navigator.frozen_goal is None else
        round(float(np.linalg.norm(navigator.frozen_goal - goal_true)), 4),
        "approach_looks": 0 if approach is None else len(approach.log),
        "depth_refine": refine, "looks_refined": n_refined,
        "table_top_error_m": None if approach is None or approach.table_top is None else
        round(approach.table_top.top_z_m - table.top_z_m, 4),
        "approach_corrections": 0 if approach is None else approach.corrections,
        "approach_searches": 0 if approach is None else approach.searches,
        "approach_backoffs": 0 if approach is None else approach.backoffs,
        "approach_diverged": 0 if approach is None else approach.diverged,
        "approach_tracks": 0 if approach is None else approach.tracks,
        "approach_track_rejects": 0 if approach is None else approach.track_rejects,
        "object_estimate_error_m": None if approach is None or approach.p_obj is None else
        round(float(np.linalg.norm(approach.p_obj[:2] - np.array(obj.pos[:2]))), 4),
        "stance_error_m": None if stance_err is None else round(stance_err, 4),
        "heading_error_rad": round(abs(wrap(_yaw_of(robot.data) - table.yaw_rad)), 4),  # vs facing the table squarely
        **navigator.report(),
        "distance_m": round(float(np.sum(np.linalg.norm(np.diff(np.array(log_xy), axis=0), axis=1))), 3)
        if len(log_xy) > 1 else 0.0,
        "real_time_factor": round(sim_t / max(loop_wall, 1e-9), 3),
        "wall_time_s": round(time.perf_counter() - wall0, 3), "sim_time_s": round(sim_t, 3),
        "collision_events": [e.as_dict() for e in contacts.events[:20]],
        "safety": robot.report() if hasattr(robot, "report") else None,
        "start_xy_yaw": [float(v) for v in start],
        "target_object": {"name": obj.name, "shape": obj.geoms[0].shape, "pos_world_m": list(obj.pos)},
    }
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
        np.savez(out / "trace.npz", xy=np.array(log_xy), plans=np.array(navigator.log_plan), reach=np.array(trace),
                 looks=np.array([] if approach is None else approach.log))
        frames = (navigator.frames[:2] + look_frames)[:5]
        _plot(scene, np.array(log_xy), np.array(navigator.log_plan), goal_true, frames, out / "nav.png")
        if target is not None and trace:
            _plot_trace(np.array(trace), truth_target, out / "reach.png")
    return metrics


def _stand_keyframe_com_height(model) -> float:
    """CoM height of the robot model's "stand" keyframe (the pose of the planner's training views)."""
    d = mujoco.MjData(model)
    d.qpos[:] = model.key_qpos[model.key("stand").id]
    mujoco.mj_kinematics(model, d)
    mujoco.mj_comPos(model, d)
    return float(d.subtree_com[1][2])


# the perceived table and object around a pre-grasp approach point (see perceived_scene)
TABLE_TOP_BELOW_POINT_M = 0.045  # approach points are >= 0.075 m above the top (labels); 3 cm of that is kept as margin for the looks' height error
TABLE_EDGE_BEHIND_POINT_M = 0.14  # objects stand 0.06-0.12 m behind the edge (+ radius): the edge is assumed nearer
OBJECT_RADIUS_M = 0.035


def perceived_scene(p_surface: np.ndarray, viewer_xy: np.ndarray, heading_yaw: float,
                    measured: TableTop | None = None) -> Scene:
    """A table and the object as the pre-grasp looks see them, facing ``heading_yaw``.

    With a depth measurement (``measured``): the top at its measured height and near edge, the
    object a cylinder at its measured centre, half-width and height. From the planner's approach
    point alone: the top ``TABLE_TOP_BELOW_POINT_M`` under it, its front edge
    ``TABLE_EDGE_BEHIND_POINT_M`` nearer (both on the safe side of the labels' ranges), and a
    cylinder of radius ``OBJECT_RADIUS_M`` just beyond the point along the palm's approach (the
    hand on the object's side, seen from ``viewer_xy``, reaches it from outside: the object lies
    toward the robot's mid-line)."""
    fwd, left = rot(heading_yaw).T
    p = np.asarray(p_surface, float)
    depth, width = 0.6, 1.4
    if measured is not None:
        top = measured.top_z_m
        centre = (measured.edge_fwd_m + depth / 2) * fwd + float(p[:2] @ left) * left
        c, radius = measured.object_center[:2], max(measured.object_half_width_m, 0.01)
        hh = max(measured.object_center[2] - top, 0.01)
    else:
        top = float(p[2] - TABLE_TOP_BELOW_POINT_M)
        centre = p[:2] + (depth / 2 - TABLE_EDGE_BEHIND_POINT_M) * fwd
        c = p[:2] - OBJECT_RADIUS_M * side_of(p, viewer_xy, heading_yaw) * left
        radius, hh = OBJECT_RADIUS_M, 0.05
    sc = Scene("perceived", 0)
    sc.items.append(make_table("table0", centre, float(heading_yaw), depth, width, top, (0.5, 0.5, 0.5, 1.0)))
    sc.items.append(SceneItem("obj0", "object", (float(c[0]), float(c[1]), top + hh), 0.0,
                              [SceneGeom("cylinder", (radius, hh))]))
    return sc


def _relative_error(p_cmd, p_true, base_at_switch) -> float:
    """|p_cmd relative to the estimated base - p_true relative to the true base| (yaw-aligned)."""
    q_est, yaw_est, q_true, yaw_true = base_at_switch

    def rel(p, q, yaw):
        d = np.asarray(p, float) - q
        return np.array([*(rot(yaw).T @ d[:2]), d[2]])

    return float(np.linalg.norm(rel(p_cmd, q_est, yaw_est) - rel(p_true, q_true, yaw_true)))
