"""The head camera's pinhole intrinsics from its vertical field of view: square pixels, the principal point at the
image centre (how MuJoCo renders a camera)."""

from __future__ import annotations

import numpy as np

from . import constants as C


def pinhole(fovy_deg: float = C.HEAD_CAMERA_FOVY_DEG, width: int = C.HEAD_CAMERA_SIZE_PX,
            height: int = C.HEAD_CAMERA_SIZE_PX) -> tuple[float, float, float, float]:
    """(fx, fy, cx, cy) [px]: fy = (H / 2) / tan(fovy / 2), fx = fy, cx = (W - 1) / 2, cy = (H - 1) / 2."""
    fy = 0.5 * height / np.tan(0.5 * np.deg2rad(fovy_deg))
    return float(fy), float(fy), (width - 1) / 2, (height - 1) / 2


def head_camera_K(width: int = C.HEAD_CAMERA_SIZE_PX, height: int = C.HEAD_CAMERA_SIZE_PX) -> np.ndarray:
    fx, fy, cx, cy = pinhole(C.HEAD_CAMERA_FOVY_DEG, width, height)
    return np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
