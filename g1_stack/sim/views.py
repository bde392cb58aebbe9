"""Views of a scene through the G1 head camera from chosen robot poses: the renderer behind the planner's labels,
its evaluation and the reference images of ``ref_goal`` (a picture of the target, as a user would show it)."""

from __future__ import annotations

import mujoco
import numpy as np

from models.g1 import constants as C
from planner.geometry import square_crop

from .camera import HeadCamera
from .world import build_world


class SceneRenderer:
    """One compiled scene with the head camera; views are set by moving the robot."""

    def __init__(self, scene, size_px: int = C.HEAD_CAMERA_SIZE_PX):
        self.scene = scene
        self.world = build_world(scene, static_objects=True)
        self.model = self.world.model
        self.data = mujoco.MjData(self.model)
        self.cam = HeadCamera(self.model, size_px, size_px, appearance=scene.appearance, seed=scene.seed)
        self.key = self.model.key_qpos[self.model.key("stand").id].copy()
        self.cam_id = self.model.camera(C.HEAD_CAMERA).id

    def set_view(self, x: float, y: float, yaw: float, rng: np.random.Generator | None = None) -> np.ndarray:
        q = self.key.copy()
        q[0:2] = [x, y]
        q[3:7] = [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
        if rng is not None:  # camera-pose randomisation through the waist (as the robot would move)
            q[self.model.joint("waist_pitch_joint").qposadr[0]] = rng.uniform(-0.08, 0.08)
            q[self.model.joint("waist_yaw_joint").qposadr[0]] = rng.uniform(-0.08, 0.08)
            if self.scene.appearance is None:  # the plain look's lighting varied per view (an appearance has its own)
                self.model.vis.headlight.diffuse[:] = rng.uniform(0.3, 0.8)
                self.model.vis.headlight.ambient[:] = rng.uniform(0.05, 0.3)
                self.model.light_diffuse[0] = rng.uniform(0.3, 0.9, 3)
        self.data.qpos[:] = q
        mujoco.mj_forward(self.model, self.data)
        T = np.eye(4)
        T[:3, :3] = self.data.cam_xmat[self.cam_id].reshape(3, 3)
        T[:3, 3] = self.data.cam_xpos[self.cam_id]
        return T

    def render(self):
        return self.cam.rgb(self.data), self.cam.depth(self.data), self.cam.segmentation(self.data)

    def close(self):
        self.cam.close()


def reference_crop(r: SceneRenderer, item, rng, size: int = 32, distance_m=(1.2, 2.0),
                   min_pixels: int = 20) -> np.ndarray | None:
    """The target seen once from another viewpoint ``distance_m`` away (drawn), cropped around it (what a user would
    show); None when 10 viewpoints show fewer than ``min_pixels`` of it."""
    ids = r.world.item_geoms[item.name]
    for _ in range(10):
        a = rng.uniform(-np.pi, np.pi)
        dist = rng.uniform(*distance_m)
        x, y = item.pos[0] + dist * np.cos(a), item.pos[1] + dist * np.sin(a)
        r.set_view(x, y, a + np.pi, rng)
        rgb, _, seg = r.render()
        mask = np.isin(seg, ids)
        if mask.sum() < min_pixels:
            continue
        return square_crop(rgb, mask, size)
    return None
