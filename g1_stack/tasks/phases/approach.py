"""Approach: from where navigation stops to the stance for the reach, located by the planner in pre-grasp mode
(centimetres, attention on the object) and, with ``pregrasp.refine: depth``, measured by the depth stream.

``StanceApproach`` decides where to stand and when to look; the ``Approach`` phase runs it on the walker, renders
the looks and the depth measurements, and hands over to the reach once the stance is reached.
"""

from __future__ import annotations

import mujoco
import numpy as np

from control.kinematics import base_yaw
from control.locomotion.commands import PoseApproach
from control.locomotion.gait import rot, wrap
from models.g1.pregrasp import side_of
from planner.geometry import lift

from ...perception.tabletop import TableTop, median_tabletop, refine_with_depth
from ...perception.targets import camera_pose
from ..episode import Phase
from .walker import Walker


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


def stand_keyframe_com_height(model) -> float:
    """CoM height of the robot model's "stand" keyframe (the pose of the planner's training views)."""
    d = mujoco.MjData(model)
    d.qpos[:] = model.key_qpos[model.key("stand").id]
    mujoco.mj_kinematics(model, d)
    mujoco.mj_comPos(model, d)
    return float(d.subtree_com[1][2])


class Approach(Phase):
    """The walker steps to the stance that ``StanceApproach`` finds from pre-grasp looks (the planner in pre-grasp
    mode on the head camera, at ``approach.plan_hz`` while standing tall and still), facing the way navigation came
    (``heading_from``). Hands over once the stance is reached; ends the episode "stance_not_reached" (ready but
    further than ``max_stance_error_m`` off), "object_not_found" or "approach_timeout"."""

    name = "approach"
    handover = True

    def __init__(self, scn, walker: Walker, planner, camera, depth_camera, heading_from):
        self.scn, self.cfg, self.walker = scn, scn.approach, walker
        self.planner, self.cam, self.depth_cam = planner, camera, depth_camera
        self.heading_from = heading_from  # () -> (goal xy, start xy): the approach faces along start -> goal
        self.refine = scn.pregrasp.refine == "depth"
        self.stance: StanceApproach | None = None
        self.n_refined = 0
        self.frames: list = []

    def start(self, ep, state, t):
        self.t0 = t
        self.n_look = max(1, int(round(1.0 / (self.cfg.plan_hz * ep.dt))))
        self.look_com_z = stand_keyframe_com_height(ep.plan_world.model)
        self.kin_data = mujoco.MjData(ep.plan_world.model)
        self.depth_rng = np.random.default_rng(ep.seed + 7_000_000)
        goal, origin = self.heading_from()
        d = goal - origin
        self.heading = float(np.arctan2(d[1], d[0]))
        self.stance = StanceApproach(self.cfg, self.walker.estimate.q[0:2], self.heading)

    def _look(self, ep, est, t) -> None:
        ap, data = self.stance, ep.truth_data()
        T = camera_pose(ep.plan_world.model, ep.world.joints, est.q, self.kin_data)
        rgb = self.cam.rgb(data)
        plan = self.planner.plan(rgb, "pregrasp", seed=ep.seed * 1000 + len(ap.log))
        p_s = lift(plan.waypoints_px[-1:], plan.depths_m[-1:], T, self.cam.intrinsics.K)[0]
        top = None
        if self.refine:  # the depth stream measures the table and the object around the planner's point
            p_s, top = refine_with_depth(p_s, self.depth_cam.depth(data), T, self.depth_cam.intrinsics.K, ap.heading,
                                         self.scn.pregrasp.depth, self.scn.pregrasp.palm_above_table_m, self.depth_rng)
            self.n_refined += top is not None and top.has_object
        if len(self.frames) < 3 and len(ap.log) % self.cfg.filter_n == 0:
            self.frames.append((rgb, plan.waypoints_px.copy(), plan.attention.copy(),
                                f"pre-grasp mode, look {len(ap.log) + 1}"))
        ap.add_look(t, p_s, est.q[0:2], T[:3, 3], top)

    def _track(self, ep, est) -> None:
        """Stepping to the stance: the depth stream tracks the object (the last measured point is the hint) and the
        stance follows it, so the odometry's drift over the step does not carry the robot into the table."""
        ap = self.stance
        T = camera_pose(ep.plan_world.model, ep.world.joints, est.q, self.kin_data)
        p_t, top = refine_with_depth(ap.p_obj, self.depth_cam.depth(ep.truth_data()), T, self.depth_cam.intrinsics.K,
                                     ap.heading, self.scn.pregrasp.depth, self.scn.pregrasp.palm_above_table_m,
                                     self.depth_rng, side=ap.side)
        ap.track(p_t, top, est.q[0:2])

    def command(self, ep, state, t):
        est, ap = self.walker.estimate, self.stance
        want = np.zeros(3)
        if est is not None:
            if ap.looking and ep.k % self.n_look == 0:
                self._look(ep, est, t)
            elif self.refine and ap.tracking and ep.k % self.n_look == 0:
                self._track(ep, est)
            self.walker.set_com_height(self.look_com_z if ap.tall else None)
            want = ap.command(t, est.q[0], est.q[1], base_yaw(est.q), self.walker.standing,
                              self.walker.com_height_reached)
            if ap.ready and ap.stance is not None and np.linalg.norm(ap.stance - est.q[0:2]) > self.cfg.max_stance_error_m:
                return self._end("stance_not_reached")  # too far off to reach; the robot stands
            if ap.ready:
                return None  # the controller switch: the reach takes over
            if ap.failed:
                return self._end("object_not_found")  # the robot stands where it is
            if t - self.t0 > self.cfg.max_duration_s:
                return self._end("approach_timeout")
        return self.walker.step(want, state, t)

    def _end(self, status: str) -> None:
        self.status, self.handover = status, False
        return None
