"""Camera projection and lifting, the square image crop around a mask, and the top-down occupancy used for labels
and metrics.

Camera convention: MuJoCo's camera looks along its -z axis with +y up. Pixel (u, v) has u to
the right and v down; depth is the distance along the optical axis [m]. With intrinsics
fx, fy, cx, cy:  x_cam = (u - cx) d / fx,  y_cam = -(v - cy) d / fy,  z_cam = -d.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


def project(p_world: np.ndarray, T_world_cam: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) -> pixels (N, 2) and depths (N,) [m] along the optical axis."""
    R, t = T_world_cam[:3, :3], T_world_cam[:3, 3]
    pc = (np.asarray(p_world) - t) @ R  # (N, 3) in the camera frame
    d = -pc[:, 2]
    u = K[0, 0] * pc[:, 0] / d + K[0, 2]
    v = -K[1, 1] * pc[:, 1] / d + K[1, 2]
    return np.stack([u, v], axis=1), d


def lift(pixels: np.ndarray, depths_m: np.ndarray, T_world_cam: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Pixels (N, 2) with depths (N,) [m] -> world points (N, 3). Inverse of ``project``."""
    pixels = np.asarray(pixels, float)
    d = np.asarray(depths_m, float)
    x = (pixels[:, 0] - K[0, 2]) * d / K[0, 0]
    y = -(pixels[:, 1] - K[1, 2]) * d / K[1, 1]
    pc = np.stack([x, y, -d], axis=1)
    return pc @ T_world_cam[:3, :3].T + T_world_cam[:3, 3]


def square_crop(rgb: np.ndarray, mask: np.ndarray, size: int) -> np.ndarray:
    """The square around ``mask``'s pixels (2 px margin, clipped to the image) of ``rgb``, resized to ``size``: the
    object-centred picture a reference image is."""
    vs, us = np.nonzero(mask)
    c_u, c_v = (us.min() + us.max()) / 2, (vs.min() + vs.max()) / 2
    half = max(us.max() - us.min(), vs.max() - vs.min()) / 2 + 2
    h, w = mask.shape
    u0, u1 = int(max(0, c_u - half)), int(min(w, c_u + half + 1))
    v0, v1 = int(max(0, c_v - half)), int(min(h, c_v + half + 1))
    return cv2.resize(rgb[v0:v1, u0:u1], (size, size), interpolation=cv2.INTER_LINEAR)


@dataclass
class Path3D:
    """Waypoints in the world frame, time-stamped for a nominal speed."""

    points_world: np.ndarray  # (K, 3) [m]
    t_s: np.ndarray  # (K,) [s]
    frame: str = "world"

    @classmethod
    def from_points(cls, pts: np.ndarray, speed_m_s: float = 0.3) -> "Path3D":
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        return cls(np.asarray(pts), np.concatenate([[0.0], np.cumsum(seg)]) / speed_m_s)


def _footprint_reach(item) -> float:
    """The largest |x| or |y| of an item's footprint (its first geom's, as ``Occupancy`` reads it) [m]."""
    g = item.geoms[0]
    hx, hy = (g.size[0], g.size[0]) if g.shape != "box" else (g.size[0], g.size[1])
    c, s = np.cos(item.yaw_rad), np.sin(item.yaw_rad)
    corners = np.array([[c * x - s * y, s * x + c * y] for x in (-hx, hx) for y in (-hy, hy)]) + np.asarray(item.pos[:2])
    return float(np.abs(corners).max())


class Occupancy:
    """2D occupancy of a scene's footprints (tables, obstacles, walls) on a grid."""

    def __init__(self, scene, half_size_m: float | None = None, res_m: float = 0.05):
        """``half_size_m``: the grid's extent about the origin (default: 5 m, or more to hold every item)."""
        if half_size_m is None:
            half_size_m = max([5.0] + [_footprint_reach(it) + 0.5 for it in scene.items])
        self.res = res_m
        self.half = half_size_m
        n = int(2 * half_size_m / res_m)
        xs = (np.arange(n) + 0.5) * res_m - half_size_m
        X, Y = np.meshgrid(xs, xs, indexing="ij")
        occ = np.zeros((n, n), dtype=bool)
        self.shapes = []
        for it in scene.items:
            if it.kind not in ("table", "obstacle", "wall"):
                continue
            c, s = np.cos(it.yaw_rad), np.sin(it.yaw_rad)
            lx = c * (X - it.pos[0]) + s * (Y - it.pos[1])
            ly = -s * (X - it.pos[0]) + c * (Y - it.pos[1])
            g = it.geoms[0]
            if it.kind == "table":
                hx, hy = g.size[0], g.size[1]
                occ |= (np.abs(lx) <= hx) & (np.abs(ly) <= hy)
                self.shapes.append(("box", it.pos[:2], it.yaw_rad, (hx, hy)))
            elif g.shape in ("cylinder", "sphere", "capsule"):  # upright: a disc
                occ |= lx**2 + ly**2 <= g.size[0] ** 2
                self.shapes.append(("circle", it.pos[:2], 0.0, (g.size[0],)))
            else:
                hx, hy = g.size[0], g.size[1]
                occ |= (np.abs(lx) <= hx) & (np.abs(ly) <= hy)
                self.shapes.append(("box", it.pos[:2], it.yaw_rad, (hx, hy)))
        self.occ = occ
        self._X, self._Y = X, Y
        from scipy.ndimage import distance_transform_edt

        self.dist = distance_transform_edt(~occ) * res_m  # distance to the nearest footprint [m]

    def index(self, xy: np.ndarray) -> np.ndarray:
        i = np.clip(((np.asarray(xy) + self.half) / self.res).astype(int), 0, self.occ.shape[0] - 1)
        return i

    def clearance(self, xy: np.ndarray) -> np.ndarray:
        """Distance [m] from points (N, 2) to the nearest footprint (0 inside)."""
        i = self.index(np.atleast_2d(xy))
        return self.dist[i[:, 0], i[:, 1]]
