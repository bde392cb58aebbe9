"""Video of a run from a third-person camera that follows the robot (H.264 mp4 via imageio-ffmpeg)."""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")


class VideoRecorder:
    def __init__(self, model: mujoco.MjModel, path: Path, fps: int = 25, width: int = 480, height: int = 360,
                 azimuth_deg: float = 135.0, elevation_deg: float = -20.0, distance_m: float = 2.2):
        try:
            import imageio.v2 as imageio
        except ImportError as e:  # pragma: no cover - dependency of the project
            raise RuntimeError("video needs imageio and imageio-ffmpeg: pip install imageio imageio-ffmpeg") from e
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        self.renderer = mujoco.Renderer(model, height=height, width=width)
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.cam.azimuth, self.cam.elevation, self.cam.distance = azimuth_deg, elevation_deg, distance_m
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.writer = imageio.get_writer(str(self.path), fps=fps, codec="libx264", quality=7, macro_block_size=8)
        self.period_s = 1.0 / fps
        self._next_t = 0.0
        self.frames = 0

    def maybe_capture(self, data: mujoco.MjData, look_at: np.ndarray) -> None:
        if data.time + 1e-9 < self._next_t:
            return
        self._next_t += self.period_s
        self.cam.lookat[:] = look_at
        self.renderer.update_scene(data, camera=self.cam)
        self.writer.append_data(self.renderer.render())
        self.frames += 1

    def close(self) -> None:
        self.writer.close()
        self.renderer.close()
