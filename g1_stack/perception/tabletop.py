"""The table top and the target object measured by the head camera's depth stream.

The G1's head camera is a RealSense D435: besides the RGB the planner looks at, it gives a
metric depth image. The planner says *which* object and roughly where (its pre-grasp
trajectory ends on the object's surface, 2-7 cm off in height at a walked-to stance, measured);
the depth points around that approach point say where the table top and the object's sides
are, to millimetres. The pre-grasp pose is then built from the measured geometry by the task's
own rule (``models.g1.pregrasp``: palm beside the object, ``standoff_m`` from its side,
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

from dataclasses import dataclass, field

import numpy as np

from control.locomotion.gait import rot
from models.g1.pregrasp import side_of
from planner.geometry import lift

MIN_TOP_POINTS = 30
MIN_OBJECT_POINTS = 8
OBJECT_GRID_M = 0.01  # the cell of the above-top occupancy grid the objects are separated on


@dataclass
class TableTop:
    """What one depth image says around a pre-grasp approach point (world / heading frame)."""

    top_z_m: float  # table top height
    edge_fwd_m: float  # the top's near edge, as a coordinate along the heading (fwd . xy)
    object_center: np.ndarray | None  # (3,) x, y (from the sides and the front) and z (half-way up); None: not seen
    object_half_width_m: float  # half its extent across the heading
    n_top: int
    n_object: int
    top_centroid_xy: np.ndarray | None = None  # (2,) of the visible top
    normal_yaw_rad: float | None = None  # the top's near edge's normal, away from the robot (None: too little edge)
    # False: the top runs off the image's bottom where the object is: the near edge is out of view,
    # nearer than ``edge_fwd_m`` (then only a bound)
    edge_visible: bool = True
    # the other objects seen on the top (distractors), each (centre (3,), half-width across the heading) by the
    # target's rule; the reach's collision model holds them beside the target
    others: list[tuple[np.ndarray, float]] = field(default_factory=list)

    @property
    def has_object(self) -> bool:
        return self.object_center is not None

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


def depth_points(depth: np.ndarray, T_world_cam: np.ndarray, K: np.ndarray, max_range_m: float = 3.0,
                 with_rows: bool = False):
    """Valid depth pixels (0 < z < ``max_range_m``) lifted to world points (N, 3); with
    ``with_rows`` also each point's image row counted from the bottom (N,) (0: the bottom row)."""
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w]
    ok = (depth > 0) & (depth < max_range_m)
    px = np.stack([u[ok], v[ok]], axis=1).astype(float)
    pts = lift(px, depth[ok], T_world_cam, K)
    return (pts, (h - 1) - v[ok]) if with_rows else pts


def _plane_mode(pts: np.ndarray) -> np.ndarray | None:
    """The points within 1 cm of the densest 5 mm height bin (a horizontal surface seen from above)."""
    if len(pts) < MIN_TOP_POINTS:
        return None
    bins = np.arange(pts[:, 2].min(), pts[:, 2].max() + 0.01, 0.005)
    if len(bins) < 2:
        bins = np.array([pts[:, 2].min() - 0.005, pts[:, 2].max() + 0.005])
    hist, edges = np.histogram(pts[:, 2], bins)
    k = int(np.argmax(hist))
    top = pts[np.abs(pts[:, 2] - 0.5 * (edges[k] + edges[k + 1])) < 0.01]
    return top if len(top) >= MIN_TOP_POINTS else None


def _edge_line(top_pts: np.ndarray, heading_yaw: float) -> tuple[float, float] | None:
    """The near edge as a line fwd = a * lateral + b in the heading frame: the near-most top
    point (1st percentile) of each 2 cm strip across the heading, the line through two of them
    with the most strips within 1 cm (where the image's border, not the edge, bounds the top,
    the strips fall off that line), refitted to those; None if under 0.2 m of edge shows."""
    fwd, left = rot(heading_yaw).T
    f, lat = top_pts[:, :2] @ fwd, top_pts[:, :2] @ left
    strips = np.floor(lat / 0.02).astype(int)
    ls, fs = [], []
    for s in np.unique(strips):
        m = strips == s
        if m.sum() >= 3:
            ls.append(float(np.mean(lat[m])))
            fs.append(float(np.percentile(f[m], 1)))
    if len(ls) < 8:
        return None
    ls, fs = np.array(ls), np.array(fs)
    best = None
    for i in range(len(ls)):
        for j in range(i + 4, len(ls)):
            a = (fs[j] - fs[i]) / (ls[j] - ls[i])
            inl = np.abs(fs - (fs[i] + a * (ls - ls[i]))) < 0.01
            if best is None or inl.sum() > best.sum():
                best = inl
    if best is None or best.sum() < 8 or np.ptp(ls[best]) < 0.2:
        return None
    a, b = np.polyfit(ls[best], fs[best], 1)
    return float(a), float(b)


def measure_tabletop(points: np.ndarray, p_hint: np.ndarray, heading_yaw: float,
                     top_search_m: tuple[float, float] = (-0.20, 0.05), top_radius_m: float = 0.30,
                     object_radius_m: float = 0.10, object_search_m: float = 0.50,
                     rows: np.ndarray | None = None) -> TableTop | None:
    """The table top and the object near ``p_hint`` (the planner's approach point); None when
    no table top is in view, ``object_center`` None when no object is seen on it.

    Top: the densest 5 mm height bin of the points within ``top_radius_m`` (horizontally) whose
    height is within ``top_search_m`` of the hint's (seen from above, a table top is the
    largest horizontal surface there), or, when the hint is too far off for that, of all the
    points 0.3-1.5 m high; refined to the median of the points within 1 cm; its near edge: the
    line fitted to all the top in view (``_edge_line``) where the hint is, its normal from that
    line (without one, the 2nd percentile of the top's points along the heading); with ``rows``
    (``depth_points(with_rows=True)``) whether that edge is in view. Object: the points more
    than 8 mm above the top within ``object_radius_m`` of the hint, or else those within ``object_radius_m`` of the object
    point nearest the hint inside ``object_search_m``; across the heading their 2nd..98th
    percentiles are its sides; its centre lies one half-width behind its front-most point
    (round and square objects, the task's shapes); its centre height half-way between the top
    and its highest point."""
    p_hint = np.asarray(p_hint, float)
    fwd, left = rot(heading_yaw).T
    r = np.linalg.norm(points[:, :2] - p_hint[:2], axis=1)
    dz = points[:, 2] - p_hint[2]
    top_pts = _plane_mode(points[(r < top_radius_m) & (dz > top_search_m[0]) & (dz < top_search_m[1])])
    if top_pts is None:
        top_pts = _plane_mode(points[(points[:, 2] > 0.3) & (points[:, 2] < 1.5)])
    if top_pts is None:
        return None
    top = float(np.median(top_pts[:, 2]))
    whole = points[np.abs(points[:, 2] - top) < 0.01]  # all of the top in view, for its edge
    line = _edge_line(whole, heading_yaw)
    if line is None:
        edge, normal = float(np.percentile(top_pts[:, :2] @ fwd, 2)), None
    else:  # the edge where the hint is across the heading; the normal points away from the robot
        edge, normal = line[0] * float(p_hint[:2] @ left) + line[1], float(heading_yaw - np.arctan(line[0]))
    out = TableTop(top, edge, None, 0.0, len(top_pts), 0, whole[:, :2].mean(axis=0), normal)
    if rows is not None:
        # below a visible edge the bottom rows see the top's front face or the floor; where they see
        # only the top, the edge is under the view
        bottom = (rows <= 1) & (np.abs((points[:, :2] - p_hint[:2]) @ left) < 0.15)
        if bottom.any():
            out.edge_visible = bool(np.mean(points[bottom, 2] < top - 0.01) > 0.3)
    above = (points[:, 2] > top + 0.008) & (points[:, 2] < top + 0.30)
    obj = points[above & (r < object_radius_m)]
    if len(obj) < MIN_OBJECT_POINTS:
        cand = above & (r < object_search_m)
        if cand.sum() < MIN_OBJECT_POINTS:
            return out
        seed_pt = points[cand][np.argmin(r[cand])]
        obj = points[above & (np.linalg.norm(points[:, :2] - seed_pt[:2], axis=1) < object_radius_m)]
        if len(obj) < MIN_OBJECT_POINTS:
            return out
    out.object_center, out.object_half_width_m = _object_geometry(obj, top, fwd, left)
    out.n_object = len(obj)
    # the target's own cluster: the one whose footprint holds the target's centre
    out.others = [(c, h) for c, h in objects_on_top(points[above], whole, top, heading_yaw)
                  if np.linalg.norm(c[:2] - out.object_center[:2]) > h + 0.01]
    return out


def _object_geometry(obj: np.ndarray, top: float, fwd: np.ndarray, left: np.ndarray) -> tuple[np.ndarray, float]:
    """(centre (3,), half-width) of one object's points above a top at ``top``: across the heading their 2nd..98th
    percentiles are its sides; its centre lies one half-width behind its front-most point; its centre height
    half-way between the top and its highest point."""
    lat = obj[:, :2] @ left
    lo, hi = np.percentile(lat, [2, 98])
    half = 0.5 * float(hi - lo)
    front = float(np.percentile(obj[:, :2] @ fwd, 2))
    c_fwd, c_lat = front + half, 0.5 * float(lo + hi)
    c_z = 0.5 * (top + float(np.percentile(obj[:, 2], 98)))
    return np.array([*(c_fwd * fwd + c_lat * left), c_z]), half


def objects_on_top(above: np.ndarray, top_pts: np.ndarray, top: float, heading_yaw: float,
                   over_top_m: float = 0.12) -> list[tuple[np.ndarray, float]]:
    """Every object standing on a table top: the points ``above`` the top (8 mm-30 cm over it) within
    ``over_top_m`` of a point of the top in view (``top_pts``: nothing beyond the table's outline), split into
    objects by the connected cells of their ``OBJECT_GRID_M`` occupancy grid (grown by a cell, 8-connected: objects
    closer than about two cells merge), each with at least ``MIN_OBJECT_POINTS`` points; each object's (centre, half-width) by the
    target's rule (``_object_geometry``), nearest the robot first."""
    import cv2
    from scipy.spatial import cKDTree

    if len(above) < MIN_OBJECT_POINTS or len(top_pts) == 0:
        return []
    above = above[cKDTree(top_pts[:, :2]).query(above[:, :2])[0] < over_top_m]
    if len(above) < MIN_OBJECT_POINTS:
        return []
    fwd, left = rot(heading_yaw).T
    uv = np.floor(np.stack([above[:, :2] @ fwd, above[:, :2] @ left], axis=1) / OBJECT_GRID_M).astype(int)
    uv -= uv.min(axis=0)
    grid = np.zeros(uv.max(axis=0) + 1, np.uint8)
    grid[uv[:, 0], uv[:, 1]] = 1
    # grown by a cell first: dropped pixels and the points' spacing leave holes in one object's cells
    n, labels = cv2.connectedComponents(cv2.dilate(grid, np.ones((3, 3), np.uint8)), connectivity=8)
    lab = labels[uv[:, 0], uv[:, 1]]
    found = []
    for k in range(1, n):
        obj = above[lab == k]
        if len(obj) >= MIN_OBJECT_POINTS:
            found.append(_object_geometry(obj, top, fwd, left))
    return sorted(found, key=lambda ch: float(ch[0][:2] @ fwd))


def median_tabletop(ms: list[TableTop]) -> TableTop | None:
    """Element-wise median of several looks' measurements of the object (None when none saw it), with every other
    object any of them saw."""
    ms = [m for m in ms if m.has_object]
    if not ms:
        return None
    normals = [m.normal_yaw_rad for m in ms if m.normal_yaw_rad is not None]
    others: list[tuple[np.ndarray, float]] = []  # every other object any look saw, once (a look can miss one)
    for m in ms:
        for c, h in m.others:
            if all(np.linalg.norm(c[:2] - c2[:2]) > max(h, h2) for c2, h2 in others):
                others.append((c, h))
    return TableTop(float(np.median([m.top_z_m for m in ms])), float(np.median([m.edge_fwd_m for m in ms])),
                    np.median(np.array([m.object_center for m in ms]), axis=0),
                    float(np.median([m.object_half_width_m for m in ms])),
                    int(np.median([m.n_top for m in ms])), int(np.median([m.n_object for m in ms])),
                    np.median(np.array([m.top_centroid_xy for m in ms]), axis=0),
                    float(np.median(normals)) if normals else None, all(m.edge_visible for m in ms), others)


def refine_with_depth(p_surface: np.ndarray, depth: np.ndarray, T_world_cam: np.ndarray, K: np.ndarray,
                      heading_yaw: float, depth_cfg, palm_above_table_m: float,
                      rng: np.random.Generator, side: float | None = None) -> tuple[np.ndarray, TableTop | None]:
    """The planner's approach point ``p_surface`` refined by one depth image (rendered exact,
    noise added per ``depth_cfg``): the measured object's side at palm height, on the side the
    planner's point is on (seen from the camera along the heading), or on ``side`` (+1: its
    left). Returns the point and the measurement; where no object is seen near the point (``TableTop.has_object`` false, or no
    table at all: None), the planner's point unchanged."""
    p_surface = np.asarray(p_surface, float)
    if not np.all(np.isfinite(p_surface)):
        return p_surface, None
    pts, rows = depth_points(noisy_depth(depth, depth_cfg.sigma_at_1m_m, depth_cfg.dropout, rng), T_world_cam, K,
                             with_rows=True)
    top = measure_tabletop(pts, p_surface, heading_yaw, rows=rows)
    if top is None or not top.has_object:
        return p_surface, top
    if side is None:
        side = side_of(p_surface, T_world_cam[:3, 3], heading_yaw)
    return top.surface_point(side, heading_yaw, palm_above_table_m), top


def table_approach_point(points: np.ndarray, goal_hint_xy, origin_xy, standoff_m: float,
                         search_m: float = 0.9, max_shift_m: float = 1.5, min_height_m: float = 0.15,
                         from_xy=None, path_clearance_m: float = 0.3, min_top_points: int = 80,
                         min_top_spread_m: float = 0.05, max_top_offset_m: float = 0.7) -> np.ndarray | None:
    """Navigation's goal point measured by depth: ``standoff_m`` from the table's top, on the
    line from the top's centre toward ``origin_xy`` (where the robot came from), as the
    navigation task defines its goal.

    The table: the densest horizontal surface 0.3-1.5 m high within ``search_m`` of where the
    planner's goal ``goal_hint_xy`` puts it (one standoff beyond the goal, away from the origin).
    It must look like a top: at least ``min_top_points`` points spreading at least
    ``min_top_spread_m`` (std) across their narrow axis (a slice through vertical faces or legs
    is thin or sparse), centred within ``max_top_offset_m`` of that expected place. From the
    head camera a 0.65 m top is in view only within about 1.6 m. None when there is no such top,
    when the point would move the hint by more than ``max_shift_m``, when it lies closer than
    ``path_clearance_m`` to anything above the floor (points over ``min_height_m``: the floor's
    depth noise stays under it), or, given ``from_xy`` (the robot), when the straight walk from
    there passes that close to anything."""
    from scipy.spatial import cKDTree

    hint, origin = np.asarray(goal_hint_xy, float)[:2], np.asarray(origin_xy, float)[:2]
    away = hint - origin
    expected = hint + standoff_m * away / max(np.linalg.norm(away), 1e-9)
    above = points[(points[:, 2] > min_height_m) & (points[:, 2] < 2.0)]
    near = above[np.linalg.norm(above[:, :2] - expected, axis=1) < search_m]
    top = _plane_mode(near[(near[:, 2] > 0.3) & (near[:, 2] < 1.5)])
    if top is None or len(top) < min_top_points or \
            np.sqrt(np.linalg.eigvalsh(np.cov(top[:, :2].T))[0]) < min_top_spread_m:
        return None
    c = top[:, :2].mean(axis=0)
    if np.linalg.norm(c - expected) > max_top_offset_m:
        return None  # a surface aside (another object's top), not the table the planner points at
    z = float(np.median(top[:, 2]))
    whole = above[(np.abs(above[:, 2] - z) < 0.015) & (np.linalg.norm(above[:, :2] - c, axis=1) < 1.2)]
    u = origin - c
    u /= max(np.linalg.norm(u), 1e-9)
    ray = c + np.arange(0.0, 3.0, 0.01)[:, None] * u
    clear = cKDTree(whole[:, :2]).query(ray)[0] >= standoff_m
    if not clear.any():
        return None
    p = ray[int(np.argmax(clear))]
    if np.linalg.norm(p - hint) > max_shift_m:
        return None
    walk = p[None] if from_xy is None else np.linspace(np.asarray(from_xy, float)[:2], p, 50)
    if cKDTree(above[:, :2]).query(walk)[0].min() < path_clearance_m:
        return None
    return p
