"""Self-supervised labels from procedural scenes through the G1 head camera.

The simulator plays the part that AnyTraverse (traversability, attention) and ML-Depth-Pro (metric depth) play in
the paper: segmentation gives free floor and the task's attention, depth gives metric depth, and a planner over the
scene's free space (with the attention's object as the goal) gives the ground-truth image-space trajectory with
per-waypoint depth.

Tasks: ``explore`` (rooms; goal: farthest free point ahead), ``goal_nav`` (rooms; goal: in front of a visible table,
or of a visible obstacle with its own attention, which teaches attention-directed goals for reference images),
``pregrasp`` (robot at a table; goal: the pre-grasp palm pose beside the target; depths in centimetres).
Deterministic by seed.
"""

from __future__ import annotations

import numpy as np

from g1_stack.sim.scene import PRIMITIVES, CorridorParams, LRoomParams, RoomParams, TableParams, generate_scene
from g1_stack.sim.truth import scene_pregrasp_target
from g1_stack.sim.views import SceneRenderer
from models.g1.pregrasp import STANDOFF_M

from .. import GOAL_STANDOFF_M, K_WAYPOINTS, TASK_SCALE, TASKS
from ..data import SUBSETS, Sample
from ..geometry import Occupancy, project

ROBOT_RADIUS_M = 0.3
PREGRASP_APPROACH_BACK_M = 0.10


def _in_image(px: np.ndarray, margin: float = 0.5) -> bool:
    """All pixels inside the 64x64 frame, ``margin`` px from its border (negative: outside allowed)."""
    return bool(np.all((px >= margin) & (px <= 63 - margin)))


def _free_line(occ: Occupancy, a: np.ndarray, b: np.ndarray, clearance: float) -> bool:
    n = max(2, int(np.linalg.norm(b - a) / 0.05))
    pts = a[None] + np.linspace(0, 1, n)[:, None] * (b - a)[None]
    return bool(np.all(occ.clearance(pts) >= clearance))


def plan_floor_path(occ: Occupancy, start: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
    """Free 2D path start -> goal: the straight line, else the shortest one-detour path.

    Detours are sampled perpendicular to the straight line; each leg must keep the robot's
    radius clear of every footprint. Returns (M, 2) corner points or None.
    """
    if _free_line(occ, start, goal, ROBOT_RADIUS_M):
        return np.stack([start, goal])
    d = goal - start
    L = np.linalg.norm(d)
    n = np.array([-d[1], d[0]]) / max(L, 1e-9)
    best, best_len = None, np.inf
    for s in np.linspace(0.2, 0.8, 4):
        for off in (0.3, -0.3, 0.6, -0.6, 0.9, -0.9, 1.2, -1.2):
            m = start + s * d + off * n
            if _free_line(occ, start, m, ROBOT_RADIUS_M) and _free_line(occ, m, goal, ROBOT_RADIUS_M):
                length = np.linalg.norm(m - start) + np.linalg.norm(goal - m)
                if length < best_len:
                    best, best_len = np.stack([start, m, goal]), length
    return best


def resample(poly: np.ndarray, k: int) -> np.ndarray:
    """k points evenly spaced by arc length along a polyline (M, D)."""
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0, s[-1], k)
    return np.stack([np.interp(t, s, poly[:, j]) for j in range(poly.shape[1])], axis=1)


def nav_sample(r: SceneRenderer, occ: Occupancy, task: str, rng, seed: int, view: int,
                target: str | None = None) -> Sample | None:
    """One labelled navigation view. goal_nav ``target`` (the subset's views): None faces a table or obstacle and
    targets a visible table half the time, else any visible object (the attention then names
    the goal: reference-image goals); "table" faces a table and targets it (autonomous goal
    navigation: the attention predictor's own choice is the table)."""
    scene = r.scene
    for _ in range(20):  # a free robot pose
        xy = rng.uniform(-occ.half + 0.8, occ.half - 0.8, 2) * 0.7
        if occ.clearance(xy)[0] > 0.6:
            break
    else:
        return None
    yaw = rng.uniform(-np.pi, np.pi)
    if task == "goal_nav":  # face roughly toward an object so one is in view
        cands = [it for it in scene.items if it.kind in (("table",) if target == "table" else ("table", "obstacle"))]
        if not cands:
            return None
        it = cands[rng.integers(len(cands))]
        yaw = np.arctan2(it.pos[1] - xy[1], it.pos[0] - xy[0]) + rng.uniform(-0.35, 0.35)
    T = r.set_view(xy[0], xy[1], yaw, rng)
    rgb, depth, seg = r.render()
    floor = seg == r.world.floor_geom
    fwd = np.array([np.cos(yaw), np.sin(yaw)])
    start = xy + 0.5 * fwd
    K = r.cam.intrinsics.K
    if task == "explore":
        best = None
        for a in np.linspace(-0.4, 0.4, 17):
            dirv = np.array([np.cos(yaw + a), np.sin(yaw + a)])
            free = 0.0
            for dist in np.arange(0.3, 3.01, 0.1):
                if occ.clearance(start + dist * dirv)[0] < ROBOT_RADIUS_M:
                    break
                free = dist
            if best is None or free > best[0] + 1e-9:
                best = (free, dirv)
        if best is None or best[0] < 1.0:
            return None
        goal = start + min(best[0] - 0.2, 2.8) * best[1]
        attn = floor
        target_ids: tuple = ()
        target_item = ""
    else:
        vis = []
        for it in scene.items:
            if it.kind not in ("table", "obstacle"):
                continue
            ids = r.world.item_geoms[it.name]
            mask = np.isin(seg, ids)
            if mask.sum() >= 15:
                vis.append((it, mask, ids))
        if not vis:
            return None
        tables = [v for v in vis if v[0].kind == "table"]
        if target == "table":
            if not tables:
                return None
            pick = min(tables, key=lambda v: np.hypot(v[0].pos[0] - xy[0], v[0].pos[1] - xy[1]))
        else:
            pick = tables[0] if tables and rng.uniform() < 0.5 else vis[rng.integers(len(vis))]
        it, attn, target_ids = pick
        target_item = it.name
        # goal: GOAL_STANDOFF_M from the footprint, on the robot's side of the object
        to_robot = xy - np.array(it.pos[:2])
        to_robot /= max(np.linalg.norm(to_robot), 1e-9)
        goal = None
        for dist in np.arange(0.05, 2.0, 0.05):
            p = np.array(it.pos[:2]) + dist * to_robot
            if occ.clearance(p)[0] >= GOAL_STANDOFF_M:
                goal = p
                break
        if goal is None or np.linalg.norm(goal - xy) < 0.9:
            return None
    poly = plan_floor_path(occ, start, goal)
    if poly is None:
        return None
    wp = resample(poly, K_WAYPOINTS)
    wp3 = np.column_stack([wp, np.zeros(len(wp))])
    px, d = project(wp3, T, K)
    if not _in_image(px) or np.any(d <= 0.1):
        return None
    traj = np.concatenate([px, px[:1], px[-1:]], axis=0).astype(np.float32)
    return Sample(rgb, floor.astype(np.uint8), attn.astype(np.uint8), depth.astype(np.float16), traj,
                  d.astype(np.float32), TASKS.index(task), TASK_SCALE[task], T, wp3[-1], seed, view, target_ids,
                  target_item)


# Robot poses for pre-grasp views, relative to the scene's start (table edge 0.20-0.26 m ahead):
# x back, y across, yaw. "near": standing at the table, where the reach starts. "far": up to
# 0.65 m further back and up to 0.35 m aside, where navigation hands over to pre-grasp (walk_then_reach),
# so the pre-grasp mode's depth is learned over the hand-over distances too.
PREGRASP_VIEWS = {"near": ((-0.03, 0.03), (-0.05, 0.05), (-0.15, 0.15)),
                  "far": ((-0.65, -0.03), (-0.35, 0.35), (-0.25, 0.25))}


def pregrasp_sample(r: SceneRenderer, rng, seed: int, view: int, views: str = "near") -> Sample | None:
    (x0, x1), (y0, y1), (a0, a1) = PREGRASP_VIEWS[views]
    x, y, yaw = rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(a0, a1)
    r.scene.robot_start_xy_yaw = (x, y, yaw)
    T = r.set_view(x, y, yaw, rng)
    rgb, depth, seg = r.render()
    ids = r.world.item_geoms[r.scene.target]
    attn = np.isin(seg, ids)
    if attn.sum() < 4:
        return None
    tgt = scene_pregrasp_target(r.scene)
    # The image-space trajectory ends on the object's surface where the palm's approach axis meets
    # it (in view, unlike the palm pose itself, which is beside the object and often past the
    # frame's edge); the pre-grasp palm pose is that point backed off by the stand-off.
    p_surface = tgt.p_world + STANDOFF_M * tgt.approach_world
    p_start = p_surface - PREGRASP_APPROACH_BACK_M * tgt.approach_world + np.array([0, 0, 0.05])
    wp3 = resample(np.stack([p_start, p_surface]), K_WAYPOINTS)
    px, d = project(wp3, T, r.cam.intrinsics.K)
    if not _in_image(px, margin=-12.0):  # the approach starts beside the object, possibly past the frame's edge
        return None
    traj = np.concatenate([px, px[:1], px[-1:]], axis=0).astype(np.float32)
    floor = seg == r.world.floor_geom
    return Sample(rgb, floor.astype(np.uint8), attn.astype(np.uint8), depth.astype(np.float16), traj,
                  (d * 100.0).astype(np.float32), TASKS.index("pregrasp"), TASK_SCALE["pregrasp"], T, tgt.p_world,
                  seed, view, ids, r.scene.target)


FAMILIES = ("plain", "train", "novel")


def scene_for(task: str, seed: int, family: str = "plain"):
    """The scene of a task's sample. ``plain``: the flat-shaded rooms and tables; ``train``: the same generators
    with randomised appearance, blocks of random aspect on the tables and clutter on the floors (what the planner
    trains on); ``novel``, for evaluation only: corridors and L-shaped rooms with chairs and shelves, mugs and bottles
    on the tables, the held-out appearance (``g1_stack.sim.appearance.NOVEL``)."""
    if family not in FAMILIES:
        raise ValueError(f"scene family {family!r}: allowed {', '.join(FAMILIES)}")
    if task == "pregrasp":  # one object on the table: the target is the object the camera sees
        shapes = {"plain": TableParams().object_shapes, "train": PRIMITIVES + ("block",), "novel": ("mug", "bottle")}
        return generate_scene("table", TableParams(n_distractors=(0, 0), object_shapes=shapes[family]), seed, family)
    if family == "novel":
        return (generate_scene("corridor", CorridorParams(), seed, family) if seed % 2 == 0
                else generate_scene("lroom", LRoomParams(), seed, family))
    return generate_scene("room", RoomParams(n_clutter=(1, 4)) if family == "train" else RoomParams(), seed, family)


def samples_from_scene(subset: str, seed: int, n_views: int, family: str = "plain") -> list[Sample]:
    """Up to ``n_views`` labelled samples of a subset (a task, see ``SUBSETS``) from scene
    ``seed`` of ``family`` (``scene_for``; deterministic)."""
    if subset not in SUBSETS:
        raise ValueError(f"dataset subset {subset!r}: allowed {', '.join(SUBSETS)}")
    task, views = SUBSETS[subset]
    rng = np.random.default_rng([seed, TASKS.index(task)] + ([] if views in (None, "near") else [1]))
    scene = scene_for(task, seed, family)
    r = SceneRenderer(scene)
    occ = Occupancy(scene) if task != "pregrasp" else None
    out = []
    try:
        for v in range(n_views * 3):
            s = (pregrasp_sample(r, rng, seed, v, views) if task == "pregrasp"
                 else nav_sample(r, occ, task, rng, seed, v, views))
            if s is not None:
                out.append(s)
            if len(out) >= n_views:
                break
    finally:
        r.close()
    return out


