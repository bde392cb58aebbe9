"""Pre-grasp reach: the G1 stands before a table and brings a palm to the pre-grasp pose beside the target object,
one ``Reach`` phase from the scene's start pose.

The target comes from the object's true pose (``pregrasp.target: truth``) or from the diffusion planner on the head
camera (``vision``), optionally refined by the depth stream (``pregrasp.refine: depth``), or, the planner-free
baseline, from the depth stream around a fixed point ahead (``heuristic``); success is measured
against the pose from the truth. The IK's collision model: with the true target, the scene's tables and objects
(static); with vision, the table and object as the look measured them (``perception.scene_model.perceived_scene``),
never the scene's truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from control.kinematics import base_yaw
from models.g1 import constants as C
from models.g1.pregrasp import pose_from_surface_point, side_of

from ..perception.scene_model import perceived_scene
from ..robot.factory import RobotOptions
from ..scenario import PregraspScenario
from ..sim.truth import object_reached, scene_pregrasp_target
from ..sim.world import build_world
from .episode import Episode
from .phases import Reach
from .plots import plot_reach, run_title


class StandingReach(Reach):
    """The reach from where the robot stands at the start."""

    def __init__(self, scn, planner=None, camera=None, reference: np.ndarray | None = None):
        super().__init__(scn)
        self.planner, self.camera = planner, camera  # vision: the planner and the head camera
        self.reference = reference  # pregrasp.by reference: the picture of the target (RGB uint8)
        self.vision_info = None
        self.perceived = None  # vision: the table and object as the look measured them (``perceived_scene``)

    def collision_world(self, ep):
        return ep.plan_world if self.perceived is None else build_world(self.perceived, static_objects=True)

    def start_pose(self, ep, state):
        return ep.start_pose()

    def targets(self, ep, t):
        pg = self.scn.pregrasp
        truth = scene_pregrasp_target(ep.scene, pg.hand, pg.standoff_m, pg.palm_above_table_m)
        return truth, truth

    def look(self, ep, t):
        if self.scn.pregrasp.target in ("vision", "heuristic"):
            self.target, self.vision_info, seen = _look(self.planner, self.camera, ep, self.ctrl, self.scn,
                                                        self.reference)
            self.perceived = perceived_scene(*seen)
            self.vision_info.collision_top_z_m = float(self.perceived.item("table0").top_z_m)
            self.vision_info.collision_object_world = [float(x) for x in self.perceived.item("obj0").pos]
            self.vision_info.collision_others_world = [[float(x) for x in it.pos] for it in
                                                       self.perceived.of_kind("object")[1:]]


def _look(planner, camera, ep: Episode, ctrl, scn, reference: np.ndarray | None = None):
    """Render the head camera, plan (for the object of ``reference`` where given: the attention matched from it), lift
    with the estimated camera pose: (the commanded target, the look's record, ``perceived_scene``'s arguments for
    the collision model)."""
    from ..perception.tabletop import refine_with_depth
    from ..perception.targets import VisionInfo, camera_pose, vision_pregrasp_target

    data = ep.truth_data()
    q = ctrl.estimate.q
    T = camera_pose(ep.plan_world.model, ep.world.joints, q)
    pg = scn.pregrasp
    yaw = base_yaw(q)
    if planner is not None:
        rgb = camera.rgb(data)  # the robot's camera image (the simulator renders what the sensor sees)
        attention = None if reference is None else planner.attention_from_reference(rgb, reference)
        target, info = vision_pregrasp_target(planner, rgb, T, camera.intrinsics.K, yaw, pg.standoff_m, ep.seed,
                                              pg.looks, attention)
    else:  # the planner-free baseline: a fixed point ahead of the robot, for the depth stream to measure around
        a, b, h = pg.heuristic_point_m
        hint = np.array([q[0] + a * np.cos(yaw) - b * np.sin(yaw), q[1] + a * np.sin(yaw) + b * np.cos(yaw), h])
        info = VisionInfo(None, [float(x) for x in hint], 0.0)  # no plan; the target comes from the depth below
    top = None
    if pg.refine == "depth":  # the head camera's depth stream measures the table and the object
        depth_cam = ep.camera(pg.depth.size_px)
        p, top = refine_with_depth(np.array(info.surface_point_world), depth_cam.depth(data), T,
                                   depth_cam.intrinsics.K, yaw, pg.depth, pg.palm_above_table_m,
                                   np.random.default_rng(ep.seed + 7_000_000))
        if planner is None and top is not None and top.has_object:  # the side of the object it found
            p = top.surface_point(side_of(top.object_center, T[:3, 3], yaw), yaw, pg.palm_above_table_m)
        info.depth_refined = top is not None and top.has_object
        info.planner_surface_point_world = info.surface_point_world
        info.surface_point_world = [float(x) for x in p]
        target = pose_from_surface_point(p, T[:3, 3], yaw, pg.standoff_m)
    measured = top if top is not None and top.has_object else None
    return target, info, (np.array(info.surface_point_world, float), T[:3, 3].copy(), yaw, measured)


def run_pregrasp(scn: PregraspScenario, seed: int, out_dir: Path | None = None, video: bool = False,
                 viewer: bool = False, robot_opts: RobotOptions | None = None, log: bool = False) -> dict:
    """One closed-loop pre-grasp episode. Returns the metrics dict (also written to out_dir)."""
    with Episode(scn, seed, out_dir, video, viewer, robot_opts, video_offset_m=(0.15, 0.0, -0.15), log=log) as ep:
        planner = camera = None
        if scn.pregrasp.target == "vision":
            from planner.policy import DiffusionPlanner
            planner = DiffusionPlanner(threads=1)  # beside the controller, one thread
            camera = ep.camera()
        reference = target_reference(scn, ep.scene, seed, out_dir) if scn.pregrasp.by == "reference" else None
        reach = StandingReach(scn, planner, camera, reference)
        ep.run([reach], scn.reach.max_duration_s)
        m = _metrics(ep, reach)
        ep.write(m, trace_npy=np.array(reach.trace))
        if video and out_dir is not None:
            plot_reach(np.array(reach.trace), reach.target, Path(out_dir) / "reach.png", scn.success.pos_tol_m,
                       run_title(m))
    return m


def target_reference(scn: PregraspScenario, scene, seed: int, out_dir: Path | None = None) -> np.ndarray:
    """``pregrasp.by: reference``: the picture that names the target, RGB uint8: the PNG at ``pregrasp.reference_png``,
    or the target object rendered once from another viewpoint ``pregrasp.reference_distance_m`` away and cropped
    around it, as a user would show it (written to ``out_dir/reference.png``)."""
    import cv2

    from ..sim.views import SceneRenderer, reference_crop

    pg = scn.pregrasp
    if pg.reference_png is not None:
        bgr = cv2.imread(str(pg.reference_png), cv2.IMREAD_COLOR)
        if bgr is None:
            raise ValueError(f"pregrasp.reference_png: {pg.reference_png!r} is not a readable image")
        return np.ascontiguousarray(bgr[..., ::-1])
    r = SceneRenderer(scene, size_px=256)  # the object a few cm wide: a finer render than the planner's 64 px
    try:
        ref = reference_crop(r, scene.item(scene.target), np.random.default_rng([seed, 81]), size=64,
                             distance_m=pg.reference_distance_m, min_pixels=60)
    finally:
        r.close()
    if ref is None:
        raise ValueError(f"pregrasp.by reference: no viewpoint {pg.reference_distance_m} m from the target shows it "
                         f"(seed {seed})")
    if out_dir is not None:
        cv2.imwrite(str(Path(out_dir) / "reference.png"), ref[..., ::-1])
    return ref


TARGET_AT_M = 0.10


def _metrics(ep: Episode, reach: StandingReach) -> dict:
    scn, target, truth = ep.scn, reach.target, reach.truth_target
    pos_err, ori_err = reach.errors(ep)
    success = (pos_err <= scn.success.pos_tol_m and ori_err <= scn.success.ori_tol_rad
               and ep.contacts.collisions == 0 and not ep.contacts.fell)
    data = ep.truth_data()
    obj = ep.scene.item(ep.scene.target)
    clutter = {}
    if len(ep.scene.of_kind("object")) > 1 and data is not None:  # which object the palm went to, what it touched
        pg = scn.pregrasp
        reached, d = object_reached(ep.scene, ep.truth.palm(target.hand)[0], target.hand, pg.standoff_m,
                                    pg.palm_above_table_m)
        names = {o.name for o in ep.scene.of_kind("object")}
        touched = sorted({g.split("/")[0] for e in ep.contacts.events if e.kind == "object"
                          for g in (e.geom_a, e.geom_b) if g.split("/")[0] in names})
        # at the named object: its pre-grasp pose the nearest to the palm, and within TARGET_AT_M of it (a palm that
        # never left the robot's side is at no object)
        clutter = {"target_correct": reached == ep.scene.target and d <= TARGET_AT_M, "object_reached": reached,
                   "object_reached_error_m": d, "objects": len(ep.scene.of_kind("object")),
                   "objects_touched": touched}
    return {
        **ep.common_metrics(), **reach.ik_metrics(),
        "success": bool(success), "status": ep.status,
        "collisions": ep.contacts.collisions,
        "min_clearance_m": round(reach.clearance.min_clearance_m, 5),
        "hand_pos_error_m": round(pos_err, 5), "hand_ori_error_rad": round(ori_err, 5),
        "hand": target.hand,
        "smoother_errors": reach.ctrl.smoother.errors,
        "final_qpos": ep.truth.robot_qpos() if data is not None else None,
        "hand_frame": {"body": C.HAND_BODIES[target.hand], "site": C.PALM_SITES[target.hand],
                       "pos_in_body_m": list(C.PALM_POS_IN_HAND_M[target.hand]),
                       "quat_in_body_wxyz": list(C.PALM_QUAT_IN_HAND_WXYZ[target.hand])},
        "target_source": scn.pregrasp.target,
        "target_hand_pos_world_m": [float(x) for x in truth.p_world],
        "target_hand_rot_world": [[float(x) for x in row] for row in truth.R_world],
        "commanded_hand_pos_world_m": [float(x) for x in target.p_world],
        "target_error_m": round(float(np.linalg.norm(target.p_world - truth.p_world)), 5),
        "vision": reach.vision_info.__dict__ if reach.vision_info is not None else None,
        "target_object": {"name": ep.scene.target, "shape": obj.geoms[0].shape, "pos_world_m": list(obj.pos)},
        **clutter,
    }
