"""Head camera (Unitree's D435 mount) rendering: RGB, depth and segmentation, headless by default.

The planner camera hides the robot's high-poly visual meshes (geom group 2) and turns off
shadows, reflections and the skybox: on Mesa's software EGL that is about 2 ms per 64x64
frame instead of about 96 ms (measured on the project's 2-core machine).

Intrinsics of a W x H render with vertical field of view ``fovy``:
    fy = (H / 2) / tan(fovy / 2),  fx = fy (square pixels),  cx = (W - 1) / 2,  cy = (H - 1) / 2
in pixels, with the optical axis along the camera's -z (MuJoCo) = +z (OpenCV convention after
flipping y and z).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import mujoco
import numpy as np

from models.g1 import constants as C
from models.g1.camera import pinhole

from .appearance import apply_camera_effects

os.environ.setdefault("MUJOCO_GL", "egl")


@dataclass(frozen=True)
class Intrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])


def intrinsics(model: mujoco.MjModel, camera: str = C.HEAD_CAMERA, width: int = C.HEAD_CAMERA_SIZE_PX,
               height: int = C.HEAD_CAMERA_SIZE_PX) -> Intrinsics:
    return Intrinsics(width, height, *pinhole(float(model.cam_fovy[model.camera(camera).id]), width, height))


SHADOW_MAP_PX = 128  # the head camera's shadow map: at MuJoCo's 4096 a 64 px frame takes ~80 ms, here ~11


class HeadCamera:
    """Renders the head camera. ``draw_robot_meshes`` shows group 2 (slow on software GL). ``appearance``
    (``sim.appearance.Appearance``): its shadows are rendered and its camera effects applied to every RGB image
    (drawn from ``seed``'s stream); None: no shadows, the exact render."""

    def __init__(self, model: mujoco.MjModel, width: int = C.HEAD_CAMERA_SIZE_PX,
                 height: int = C.HEAD_CAMERA_SIZE_PX, draw_robot_meshes: bool = False, appearance=None,
                 seed: int = 0):
        self.model = model
        self.shadows = bool(appearance is not None and appearance.shadows)
        self.effects = appearance.camera if appearance is not None else None
        self._fx_rng = np.random.default_rng([seed, 0xCA3E])
        size = model.vis.quality.shadowsize
        if self.shadows:  # read when the renderer's context is made
            model.vis.quality.shadowsize = SHADOW_MAP_PX
        try:
            self.renderer = mujoco.Renderer(model, height=height, width=width)
        finally:
            model.vis.quality.shadowsize = size
        self.option = mujoco.MjvOption()
        mujoco.mjv_defaultOption(self.option)
        if not draw_robot_meshes:
            self.option.geomgroup[2] = 0
        self.camera = C.HEAD_CAMERA
        self.on_frame = None  # called with every RGB image rendered (the run log)
        self.intrinsics = intrinsics(model, self.camera, width, height)
        scn = self.renderer.scene
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION, mujoco.mjtRndFlag.mjRND_SKYBOX):
            scn.flags[flag] = 0

    def _update(self, data):
        self.renderer.update_scene(data, camera=self.camera, scene_option=self.option)
        scn = self.renderer.scene
        for flag in (mujoco.mjtRndFlag.mjRND_REFLECTION, mujoco.mjtRndFlag.mjRND_SKYBOX):
            scn.flags[flag] = 0
        scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.shadows

    def rgb(self, data: mujoco.MjData) -> np.ndarray:
        """(H, W, 3) uint8, as the camera gives it (with the appearance's effects)."""
        self._update(data)
        img = self.renderer.render().copy()
        if self.effects is not None:
            img = apply_camera_effects(img, self.effects, self._fx_rng)
        if self.on_frame is not None:
            self.on_frame(img)
        return img

    def depth(self, data: mujoco.MjData) -> np.ndarray:
        """(H, W) float32 metric depth along the optical axis [m]."""
        self.renderer.enable_depth_rendering()
        try:
            self._update(data)
            return self.renderer.render().astype(np.float32)
        finally:
            self.renderer.disable_depth_rendering()

    def segmentation(self, data: mujoco.MjData) -> np.ndarray:
        """(H, W) int32 geom id per pixel, -1 for background."""
        self.renderer.enable_segmentation_rendering()
        try:
            self._update(data)
            seg = self.renderer.render()
        finally:
            self.renderer.disable_segmentation_rendering()
        ids = seg[..., 0].astype(np.int32)
        ids[seg[..., 1] != int(mujoco.mjtObj.mjOBJ_GEOM)] = -1
        return ids

    def close(self) -> None:
        self.renderer.close()
