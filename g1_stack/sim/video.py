"""Video of a run from a third-person camera that follows the robot (H.264 mp4 via imageio-ffmpeg)."""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np

from models.g1 import constants as C

os.environ.setdefault("MUJOCO_GL", "egl")


class VideoRecorder:
    """Frames at ``fps`` of robot time, each from the simulator's positions alone (``qpos`` through the model's own
    kinematics in a private ``MjData``), looking at the pelvis plus ``offset_m``: a replay of the logged ``qpos``
    renders the same frames."""

    def __init__(self, model: mujoco.MjModel, path: Path, fps: int = 25, width: int = 480, height: int = 360,
                 azimuth_deg: float = 135.0, elevation_deg: float = -20.0, distance_m: float = 2.2,
                 offset_m=(0.0, 0.0, 0.0)):
        try:
            import imageio.v2 as imageio
        except ImportError as e:  # pragma: no cover - dependency of the project
            raise RuntimeError("video needs imageio and imageio-ffmpeg: pip install imageio imageio-ffmpeg") from e
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        self.model, self._vis = model, mujoco.MjData(model)
        self._pelvis = model.body(C.BASE_BODY).id
        self.offset = np.asarray(offset_m, float)
        self.renderer = mujoco.Renderer(model, height=height, width=width)
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.cam.azimuth, self.cam.elevation, self.cam.distance = azimuth_deg, elevation_deg, distance_m
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._part = self.path.with_name(f".{self.path.stem}.part{self.path.suffix}")  # renamed over path on close
        self.writer = imageio.get_writer(str(self._part), fps=fps, codec="libx264", quality=7, macro_block_size=8)
        self.period_s = 1.0 / fps
        self._next_t = 0.0
        self.frames = 0
        self.markers: dict[str, tuple[np.ndarray, np.ndarray, float]] = {}  # name -> (position, rgba, radius)

    def mark(self, name: str, pos, rgba=(0.1, 0.9, 0.2, 0.8), radius_m: float = 0.02) -> None:
        """Draw a sphere at ``pos`` in every later frame (a target, a goal); drawn only, not part of the physics."""
        self.markers[name] = (np.asarray(pos, float).reshape(3), np.asarray(rgba, np.float32), float(radius_m))

    def maybe_capture(self, data) -> None:
        """A frame when ``data.time`` has reached the next frame time (``data``: anything with ``time`` and
        ``qpos``)."""
        if data.time + 1e-9 < self._next_t:
            return
        self._next_t += self.period_s
        vis = self._vis
        vis.qpos[:] = data.qpos
        for stage in (mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_camlight):  # what drawing needs, no more
            stage(self.model, vis)
        self.cam.lookat[:] = vis.xpos[self._pelvis] + self.offset
        self.renderer.update_scene(vis, camera=self.cam)
        scn = self.renderer.scene
        for pos, rgba, r in self.markers.values():
            if scn.ngeom >= scn.maxgeom:
                break
            mujoco.mjv_initGeom(scn.geoms[scn.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE, np.full(3, r), pos,
                                np.eye(3).ravel(), rgba)
            scn.ngeom += 1
        self.writer.append_data(self.renderer.render())
        self.frames += 1

    def close(self) -> None:
        self.writer.close()
        self.renderer.close()
        os.replace(self._part, self.path)
