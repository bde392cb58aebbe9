"""The table top and the target object measured by the head camera's depth stream.

The G1's head camera is a RealSense D435: besides the RGB the planner looks at, it gives a
metric depth image. The planner says *which* object and roughly where (its pre-grasp
trajectory ends on the object's surface, 2-7 cm off in height at a walked-to stance, measured);
the depth points around that approach point say where the table top and the object's sides
are, to millimetres. The pre-grasp pose is then built from the measured geometry by the task's
own rule (``pregrasp.pregrasp_target``: palm beside the object, ``standoff_m`` from its side,
at the object's centre height but at least ``palm_above_table_m`` over the top), and the
reach's collision model uses the measured top and front edge.

Depth noise: the simulator's depth is exact; ``noisy_depth`` adds a D435-like error (assumed,
not measured here): Gaussian with sigma = ``sigma_at_1m_m`` * z^2 (stereo depth error grows
with the square of the distance) and a fraction of pixels dropped (no depth), as a stereo
camera loses texture-less or occluded pixels.

Frames: points in the controller's (odometry) world frame, via the camera pose from forward
kinematics of the estimated state, like the planner's lifting. The heading frame (fwd, left)
is the robot's reach heading.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from control.locomotion.gait import rot
from planner.geometry import lift

MIN_TOP_POINTS = 30
MIN_OBJECT_POINTS = 8


@dataclass
class TableTop:
    """What one depth image says around a pre-grasp approach point (world / heading frame)."""

    top_z_m: float  # table top height
    edge_fwd_m: float  # the top's near edge, as a coordinate along the heading (fwd . xy)
    object_center: np.ndarray  # (3,) x, y (from the sides and the front) and z (half-way up)
    object_half_width_m: float  # half its extent across the heading
    n_top: int
    n_object: int

    def surface_point(self, lateral_sign: float, heading_yaw: float, palm_above_table_m: float) -> np.ndarray:
        """The point where the palm's lateral approach meets the object's side, at palm height:
        on the side ``lateral_sign`` (+1: the object's left side, approached by the left hand)."""
        _, left = rot(heading_yaw).T
        p = self.object_center.copy()
        p[:2] += lateral_sign * self.object_half_width_m * left
        p[2] = max(self.object_center[2], self.top_z_m + palm_above_table_m)
        return p


def noisy_depth(depth: np.ndarray, sigma_at_1m_m: float, dropout: float, rng: np.random.Generator) -> np.ndarray:
    """``depth`` with D435-like noise; dropped pixels are 0 (no depth), as the camera reports."""
    z = np.asarray(depth, np.float64)
    out = z + rng.normal(0.0, 1.0, z.shape) * sigma_at_1m_m * z**2
    out[rng.uniform(size=z.shape) < dropout] = 0.0
    return out


def depth_points(depth: np.ndarray, T_world_cam: np.ndarray, K: np.ndarray, max_range_m: float = 3.0) -> np.ndarray:
    """Valid depth pixels (0 < z < ``max_range_m``) lifted to world points (N, 3)."""
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w]
    ok = (depth > 0) & (depth < max_range_m)
    px = np.stack([u[ok], v[ok]], axis=1).astype(float)
    return lift(px, depth[ok], T_world_cam, K)


def measure_tabletop(points: np.ndarray, p_hint: np.ndarray, heading_yaw: float, top_search_m: tuple[float, float] = (-0.20, 0.05),
                     top_radius_m: float = 0.30, object_radius_m: float = 0.10) -> TableTop | None:
    """The table top and the object near ``p_hint`` (the planner's approach point), or None when
    the image does not show enough of either (the caller keeps the planner's point).

    Top: the densest 5 mm height bin of the points within ``top_radius_m`` (horizontally) whose
    height is within ``top_search_m`` of the hint's (seen from above, a table top is the
    largest horizontal surface there), refined to the median of the points within 1 cm; its
    near edge: the 2nd percentile of those points along the heading. Object: the points more
    than 8 mm above the top within ``object_radius_m`` of the hint; across the heading its
    2nd..98th percentiles are its sides; its centre lies one half-width behind its front-most
    point (round and square objects, the task's shapes); its centre height half-way between
    the top and its highest point."""
    p_hint = np.asarray(p_hint, float)
    fwd, left = rot(heading_yaw).T
    dxy = points[:, :2] - p_hint[:2]
    r = np.linalg.norm(dxy, axis=1)
    dz = points[:, 2] - p_hint[2]
    near = points[(r < top_radius_m) & (dz > top_search_m[0]) & (dz < top_search_m[1])]
    if len(near) < MIN_TOP_POINTS:
        return None
    bins = np.arange(near[:, 2].min(), near[:, 2].max() + 0.01, 0.005)
    if len(bins) < 2:
        bins = np.array([near[:, 2].min() - 0.005, near[:, 2].max() + 0.005])
    hist, edges = np.histogram(near[:, 2], bins)
    z0 = 0.5 * (edges[np.argmax(hist)] + edges[np.argmax(hist) + 1])
    top_pts = near[np.abs(near[:, 2] - z0) < 0.01]
    if len(top_pts) < MIN_TOP_POINTS:
        return None
    top = float(np.median(top_pts[:, 2]))
    edge = float(np.percentile(top_pts[:, :2] @ fwd, 2))
    sel = (r < object_radius_m) & (points[:, 2] > top + 0.008) & (points[:, 2] < top + 0.30)
    obj = points[sel]
    if len(obj) < MIN_OBJECT_POINTS:
        return None
    lat = obj[:, :2] @ left
    lo, hi = np.percentile(lat, [2, 98])
    half = 0.5 * float(hi - lo)
    front = float(np.percentile(obj[:, :2] @ fwd, 2))
    c_fwd, c_lat = front + half, 0.5 * float(lo + hi)
    c_z = 0.5 * (top + float(np.percentile(obj[:, 2], 98)))
    c = np.array([*(c_fwd * fwd + c_lat * left), c_z])
    return TableTop(top, edge, c, half, len(top_pts), len(obj))


def median_tabletop(ms: list[TableTop]) -> TableTop | None:
    """Element-wise median of several looks' measurements (None when there are none)."""
    if not ms:
        return None
    return TableTop(float(np.median([m.top_z_m for m in ms])), float(np.median([m.edge_fwd_m for m in ms])),
                    np.median(np.array([m.object_center for m in ms]), axis=0),
                    float(np.median([m.object_half_width_m for m in ms])),
                    int(np.median([m.n_top for m in ms])), int(np.median([m.n_object for m in ms])))


def refine_with_depth(p_surface: np.ndarray, depth: np.ndarray, T_world_cam: np.ndarray, K: np.ndarray,
                      heading_yaw: float, depth_cfg, palm_above_table_m: float,
                      rng: np.random.Generator) -> tuple[np.ndarray, TableTop | None]:
    """The planner's approach point ``p_surface`` refined by one depth image (rendered exact,
    noise added per ``depth_cfg``): the measured object's side at palm height, on the side the
    planner's point is on (seen from the camera along the heading). Returns the point and the
    measurement; where the image shows too little (``measure_tabletop`` is None), the planner's
    point unchanged and None."""
    p_surface = np.asarray(p_surface, float)
    if not np.all(np.isfinite(p_surface)):
        return p_surface, None
    pts = depth_points(noisy_depth(depth, depth_cfg.sigma_at_1m_m, depth_cfg.dropout, rng), T_world_cam, K)
    top = measure_tabletop(pts, p_surface, heading_yaw)
    if top is None:
        return p_surface, None
    _, left = rot(heading_yaw).T
    side = 1.0 if float((p_surface[:2] - T_world_cam[:2, 3]) @ left) >= 0 else -1.0
    return top.surface_point(side, heading_yaw, palm_above_table_m), top
