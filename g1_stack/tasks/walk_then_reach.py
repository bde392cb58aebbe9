"""Walk, then reach: the G1 starts 2-4 m from a table, walks to it where the diffusion planner points, steps into a
reaching stance located by the planner, and reaches the pre-grasp pose of the object its head camera sees. One
episode, three phases, each switched by the planner's context alone (task mode, depth scale, attention), as the
paper does; the robot's own estimates only:

1. ``Navigate``: the planner in goal mode (metres, attention predicted from RGB: the table) until the robot stands
   at the frozen goal (or, with ``nav.near_goal_no_plan: stop``, where it stands once no plan passes near it).
2. ``Approach``: the planner in pre-grasp mode (centimetres, attention on the object) locates the object; the robot
   steps to the stance that puts it where reaches start, looks again, corrects (``phases/approach.py``).
3. ``Reach`` (``ReachFromStance``): the walker hands over to the whole-body reach controller, started from the
   walker's odometry pose; the last looks give the palm target, the perceived table and object the IK's collision
   model (``perception.scene_model``).

Success: the palm within ``success.pos_tol_m`` / ``success.ori_tol_rad`` of the pre-grasp pose from the object's
true pose (in the robot's frame where it reaches), no contact with the scene in the whole episode, no fall.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from control.kinematics import base_yaw
from control.locomotion.gait import rot, wrap
from models.g1.pregrasp import pose_from_surface_point

from ..perception.scene_model import perceived_scene
from ..robot.factory import RobotOptions
from ..scenario import WalkThenReachScenario
from ..sim.truth import scene_pregrasp_target
from ..sim.world import build_world
from .episode import Episode
from .navigate import PathLog, goal_point
from .phases import Approach, LocoWalker, Navigate, Reach, VisionNavigator, Walker
from .phases.approach import stance_for
from .plots import plot_navigation, plot_reach, run_title


class ReachFromStance(Reach):
    """The reach from the stance the approach reached: its collision model, start pose and target are the robot's
    own (the looks, the walker's odometry)."""

    def __init__(self, scn, walker: Walker, approach: Approach, camera):
        super().__init__(scn)
        self.walker, self.approach, self.camera = walker, approach, camera
        self.frames: list = []

    def start(self, ep, state, t):
        self.walker.stop()  # the loco controller stands still (high-level mode) while the arms reach
        super().start(ep, state, t)

    def collision_world(self, ep):
        st = self.approach.stance
        return build_world(perceived_scene(st.p_obj, st.viewer, st.heading, st.table_top), static_objects=True)

    def start_pose(self, ep, state):
        est = self.walker.estimate
        return (float(est.q[0]), float(est.q[1]), base_yaw(est.q))

    def targets(self, ep, t):
        pg, est, st = self.scn.pregrasp, self.walker.estimate, self.approach.stance
        truth = scene_pregrasp_target(ep.scene, pg.hand, pg.standoff_m, pg.palm_above_table_m, ep.truth.base_xy_yaw())
        self.base_at_switch = (est.q[0:3].copy(), base_yaw(est.q), ep.truth.base_pos(), ep.truth.yaw())
        # the palm target: the last looks' median approach point, seen from the stance
        return pose_from_surface_point(st.p_obj, st.viewer, base_yaw(est.q), pg.standoff_m), truth

    def look(self, ep, t):
        self.frames.append((self.camera.rgb(ep.truth_data()), None, None, "at the stance, reaching"))


def run_walk_then_reach(scn: WalkThenReachScenario, seed: int, out_dir: Path | None = None, video: bool = False,
                        viewer: bool = False, robot_opts: RobotOptions | None = None, log: bool = False) -> dict:
    highlevel = robot_opts is not None and robot_opts.mode == "highlevel"
    if robot_opts is not None and robot_opts.backend != "sim" and not highlevel:
        raise ValueError(f"task {scn.task}: over DDS only in high-level mode (--mode highlevel: the robot's own "
                         f"loco controller walks); low-level walking runs on the in-process simulator")
    if scn.nav.planner != "diffusion":
        raise ValueError(f"task walk_then_reach: nav.planner must be 'diffusion' (its approach and reach need the "
                         f"planner), got {scn.nav.planner!r}; the navigation baselines run as goal_nav scenarios")
    if scn.scene.kind != "table":
        raise ValueError(f"task walk_then_reach: scene.kind must be 'table' (a table with the target object), "
                         f"got {scn.scene.kind!r}")
    with Episode(scn, seed, out_dir, video, viewer, robot_opts, video_offset_m=(0.1, 0.0, -0.1), log=log) as ep:
        from planner.policy import DiffusionPlanner
        planner = DiffusionPlanner(threads=1)  # one thread beside the controller
        cam = ep.camera()
        depth_cam = ep.camera(scn.pregrasp.depth.size_px) if scn.pregrasp.refine == "depth" else None
        goal_true = goal_point(ep.scene, ep.scene.item("table0"), ep.start_pose()[:2])
        ep.mark("goal", [goal_true[0], goal_true[1], 0.02], (1.0, 0.1, 0.1, 0.8), 0.05)
        walker = LocoWalker(ep, scn.command_limits) if highlevel else Walker(ep, scn.walking, scn.command_limits)
        navigator = VisionNavigator(scn, "goal_nav", planner, cam, ep.plan_world.model, ep.world.joints, seed)
        nav = Navigate(walker, navigator, scn.nav, end_after_s=None, handover_after_s=scn.approach.settle_s,
                       timeout_s=scn.nav.max_duration_s)
        approach = Approach(scn, walker, planner, cam, depth_cam, lambda: (navigator.frozen_goal, nav.start_xy))
        reach = ReachFromStance(scn, walker, approach, cam)
        log = PathLog(ep)
        ep.run([nav, approach, reach], scn.nav.max_duration_s + scn.approach.max_duration_s + scn.reach.max_duration_s,
               timeout_status="timeout", samplers=[log])
        m = _metrics(ep, walker, navigator, approach, reach, log, goal_true)
        _write(ep, m, navigator, approach, reach, log, goal_true)
    return m


def _metrics(ep: Episode, walker, navigator, approach: Approach, reach: ReachFromStance, log: PathLog,
             goal_true) -> dict:
    scn, truth, table = ep.scn, ep.truth, ep.scene.item("table0")
    started = "reach" in ep.phase_times
    pos_err, ori_err = reach.errors(ep) if started else (None, None)
    env_hits = ep.contacts.scene_collisions
    success = bool(pos_err is not None and pos_err <= scn.success.pos_tol_m and ori_err <= scn.success.ori_tol_rad
                   and env_hits == 0 and not ep.contacts.fell and ep.status == "reached")
    st, obj = approach.stance, ep.scene.item(ep.scene.target)
    stance_err = None
    if st is not None and st.stance is not None and started:
        # where the stance should have been, from the true object: how well the approach put the robot where
        # reaches start
        true_stance = stance_for(np.array(obj.pos), truth.base_xy(), approach.heading, scn.approach.object_forward_m,
                                 scn.approach.object_lateral_m)
        stance_err = float(np.linalg.norm(true_stance - truth.base_xy()))
    target, truth_target = (reach.target, reach.truth_target) if started else (None, None)
    est = reach.ctrl.estimate if started else walker.estimate
    n = (lambda k: 0 if st is None else getattr(st, k))  # noqa: E731 - the approach's counters, 0 if it never began
    return {
        **ep.common_metrics(), **reach.ik_metrics(),
        "success": success, "status": ep.status, "collisions": env_hits, "self_contacts": ep.contacts.self_contacts,
        "min_clearance_m": round(log.clearance.min_clearance_m, 4),
        "reach_min_clearance_m": round(reach.clearance.min_clearance_m, 4) if started else None,
        "hand_pos_error_m": None if pos_err is None else round(pos_err, 5),
        "hand_ori_error_rad": None if ori_err is None else round(ori_err, 5),
        # the commanded palm target vs the true one, each relative to the robot (estimated base vs true base at the
        # switch): what vision got wrong, without the odometry's drift
        "target_error_m": None if target is None else round(_relative_error(target.p_world, truth_target.p_world,
                                                                           reach.base_at_switch), 5),
        "hand": None if target is None else target.hand,
        "target_hand_pos_world_m": None if truth_target is None else [float(x) for x in truth_target.p_world],
        "commanded_hand_pos_world_m": None if target is None else [float(x) for x in target.p_world],
        "estimated_minus_true_base_xy_m": [float(x) for x in (est.q[0:2] - truth.base_xy())],
        "phases": {k: round(v, 3) for k, v in ep.phase_times.items()},
        "command_limiter": walker.limiter.counters(),
        "start_distance_m": round(float(table.pos[0] - table.geoms[0].size[0] - ep.start_pose()[0]), 3),
        "nav_goal_error_m": None if navigator.frozen_goal is None else
        round(float(np.linalg.norm(navigator.frozen_goal - goal_true)), 4),
        "approach_looks": 0 if st is None else len(st.log),
        "depth_refine": approach.refine, "looks_refined": approach.n_refined,
        "table_top_error_m": None if st is None or st.table_top is None else
        round(st.table_top.top_z_m - table.top_z_m, 4),
        # the other objects the looks saw on the top (the reach's collision model holds them beside the target)
        "collision_others": None if st is None or st.table_top is None else len(st.table_top.others),
        **{f"approach_{k}": n(k) for k in ("corrections", "searches", "backoffs", "diverged", "tracks")},
        "approach_track_rejects": n("track_rejects"),
        "object_estimate_error_m": None if st is None or st.p_obj is None else
        round(float(np.linalg.norm(st.p_obj[:2] - np.array(obj.pos[:2]))), 4),
        "stance_error_m": None if stance_err is None else round(stance_err, 4),
        "heading_error_rad": round(abs(wrap(truth.yaw() - table.yaw_rad)), 4),  # vs facing the table squarely
        **navigator.report(), "distance_m": log.distance_m,
        "start_xy_yaw": [float(v) for v in ep.start_pose()],
        "target_object": {"name": obj.name, "shape": obj.geoms[0].shape, "pos_world_m": list(obj.pos)},
    }


def _write(ep: Episode, m: dict, navigator, approach: Approach, reach: ReachFromStance, log: PathLog, goal_true):
    st = approach.stance
    ep.write(m, {"xy": np.array(log.xy), "plans": np.array(navigator.log_plan), "reach": np.array(reach.trace),
                 "looks": np.array([] if st is None else st.log)})
    if ep.out_dir is None:
        return
    frames = (navigator.frames[:2] + approach.frames + reach.frames)[:5]
    plot_navigation(ep.scene, np.array(log.xy), np.array(navigator.log_plan), goal_true, frames, ep.out_dir / "nav.png",
                    title=run_title(m))
    if reach.target is not None and reach.trace:
        plot_reach(np.array(reach.trace), reach.truth_target, ep.out_dir / "reach.png", ep.scn.success.pos_tol_m,
                   run_title(m))


def _relative_error(p_cmd, p_true, base_at_switch) -> float:
    """|p_cmd relative to the estimated base - p_true relative to the true base| (yaw-aligned)."""
    q_est, yaw_est, q_true, yaw_true = base_at_switch

    def rel(p, q, yaw):
        d = np.asarray(p, float) - q
        return np.array([*(rot(yaw).T @ d[:2]), d[2]])

    return float(np.linalg.norm(rel(p_cmd, q_est, yaw_est) - rel(p_true, q_true, yaw_true)))
