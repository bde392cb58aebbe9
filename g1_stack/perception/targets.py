"""The pre-grasp target from the head camera: the diffusion planner's pre-grasp plan, lifted
with the camera pose from the controller's own forward kinematics (the estimated joint state
through the robot model, not simulator truth), backed off by the stand-off.

The planner's pre-grasp trajectory ends on the object's surface where the palm's approach
axis meets it (``planner.simdata.labels``); the palm target is that point minus ``standoff_m`` along
the approach, which is lateral in the robot's frame (right hand for objects on the right).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from control.kinematics import pin_to_mj_qpos
from models.g1 import constants as C

from models.g1.pregrasp import PreGraspTarget, pose_from_surface_point


@dataclass
class VisionInfo:
    plan_score: float
    surface_point_world: list
    plan_ms: float
    depth_refined: bool = False  # the target from the depth stream's geometry (pregrasp.refine: depth)
    planner_surface_point_world: list | None = None  # the planner's own point, when refined
    # the reach's collision model as measured: the table top's height [m] and the object's centre (3,) [m]
    collision_top_z_m: float | None = None
    collision_object_world: list | None = None
    collision_others_world: list | None = None  # the other objects seen on the top, each [x, y, z] (their centres)


def camera_pose(plan_model: mujoco.MjModel, table, q_est: np.ndarray, data: mujoco.MjData | None = None) -> np.ndarray:
    """T_world_cam (4x4, MuJoCo camera convention) from the estimated configuration; ``data``:
    scratch MjData of ``plan_model`` to reuse when called every planning tick."""
    d = mujoco.MjData(plan_model) if data is None else data
    d.qpos[:] = pin_to_mj_qpos(table, q_est, plan_model.nq)
    mujoco.mj_kinematics(plan_model, d)
    mujoco.mj_camlight(plan_model, d)
    cid = plan_model.camera(C.HEAD_CAMERA).id
    T = np.eye(4)
    T[:3, :3] = d.cam_xmat[cid].reshape(3, 3)
    T[:3, 3] = d.cam_xpos[cid]
    return T


def vision_pregrasp_target(planner, rgb: np.ndarray, T_world_cam: np.ndarray, K: np.ndarray, heading_yaw: float,
                           standoff_m: float, seed: int = 0, looks: int = 1,
                           attention: np.ndarray | None = None) -> tuple[PreGraspTarget, VisionInfo]:
    """The palm target from ``looks`` pre-grasp plans of one image (each its own diffusion
    samples): the median of their lifted approach points, backed off by the stand-off. ``attention`` (64, 64): the
    object to plan for (e.g. matched from a reference image) in place of the planner's own attention."""
    import time

    from planner.geometry import lift

    t0 = time.perf_counter()
    points, scores = [], []
    for i in range(max(1, looks)):
        plan = planner.plan(rgb, "pregrasp", attention=attention, seed=seed * 100 + i if looks > 1 else seed)
        points.append(lift(plan.waypoints_px[-1:], plan.depths_m[-1:], T_world_cam, K)[0])
        scores.append(float(plan.score))
    ms = (time.perf_counter() - t0) * 1e3 / max(1, looks)
    p_surface = np.median(np.array(points), axis=0)
    target = pose_from_surface_point(p_surface, T_world_cam[:3, 3], heading_yaw, standoff_m)
    return target, VisionInfo(float(np.median(scores)), [float(x) for x in p_surface], ms)
