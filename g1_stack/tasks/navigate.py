"""Vision navigation tasks: ``goal_nav`` (walk to the table the planner's attention picks), ``ref_goal`` (to the
object shown once in a reference image: the attention matched from it, ``DiffusionPlanner.attention_from_reference``)
and ``explore`` (walk without collision), one ``Navigate`` phase each (``phases/navigate.py``: the planner in the
loop).

Success: ``goal_nav`` / ``ref_goal``: the true base position within ``nav.success_m`` of the goal point (the goal
table's or object's footprint ``GOAL_STANDOFF_M`` away, on the robot's side, as in the planner's labels), no
collision, no fall; ``explore``: no collision, no fall, and the base walked at least ``nav.explore_min_distance_m``
(its metrics also give the area covered and the clearance along the way). Baselines on the same scenes (``nav.planner``):
``gt_attention`` (the planner fed the true attention mask), ``straight`` (a straight line to the true goal), both
oracles; ``heuristic`` (planner-free: a straight line to a fixed point ahead, the depth stream measuring the goal);
``nomad`` (the NoMaD-style policy of ``planner.nomad``, the goal shown as a picture of the target).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planner import GOAL_STANDOFF_M
from planner.geometry import Occupancy

from ..robot.factory import RobotOptions
from ..scenario import NavScenario
from .episode import Episode
from .phases import Navigate, VisionNavigator, Walker
from .plots import plot_navigation, run_title


class PathLog:
    """Episode-wide truth log (a sampler): the base's path and its clearance to obstacles, walls and tables."""

    def __init__(self, ep: Episode):
        self.clearance = ep.obstacle_clearance()
        self.xy: list[np.ndarray] = []
        self._clear_sum, self._n = 0.0, 0

    def __call__(self, ep: Episode, t: float) -> None:
        self._clear_sum += self.clearance.update(ep.truth.data)
        self._n += 1
        self.xy.append(ep.truth.base_xy())

    @property
    def distance_m(self) -> float:
        xy = np.array(self.xy)
        return round(float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1))), 3) if len(xy) > 1 else 0.0

    @property
    def mean_clearance_m(self) -> float:
        """The robot's mean clearance to obstacles, walls and tables over the episode [m] (each sample capped at
        1 m)."""
        return round(self._clear_sum / self._n, 4) if self._n else float("nan")

    def area_covered_m2(self, radius_m: float, cell_m: float = 0.05) -> float:
        return round(area_covered_m2(np.array(self.xy), radius_m, cell_m), 3)


def area_covered_m2(xy: np.ndarray, radius_m: float, cell_m: float = 0.05) -> float:
    """The floor area within ``radius_m`` of a path (n, 2) [m^2], counted on a grid of ``cell_m`` cells (each cell
    by its centre); the path is taken at points at most a cell apart."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    if len(xy) == 0:
        return 0.0
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    pts = np.stack([np.interp(np.arange(0.0, s[-1] + cell_m, cell_m), s, xy[:, i]) for i in (0, 1)], axis=1) \
        if s[-1] > 0 else xy[:1]
    lo, hi = pts.min(axis=0) - radius_m, pts.max(axis=0) + radius_m
    gx, gy = (np.arange(a + cell_m / 2, b, cell_m) for a, b in zip(lo, hi))
    cells = np.stack(np.meshgrid(gx, gy, indexing="ij"), axis=-1).reshape(-1, 2)
    covered = np.zeros(len(cells), bool)
    for k in range(0, len(pts), 64):  # in chunks: cells x points distances
        d2 = ((cells[:, None, :] - pts[None, k:k + 64, :]) ** 2).sum(axis=-1)
        covered |= (d2 <= radius_m**2).any(axis=1)
    return float(covered.sum() * cell_m**2)


def face_a_table(scene, seed: int):
    """Turn the robot's start toward the nearest table (jittered): the goal is in view."""
    tables = [it for it in scene.items if it.kind == "table"]
    if not tables:
        raise ValueError("goal_nav needs a scene with a table (scene.kind: room)")
    x, y, _ = scene.robot_start_xy_yaw
    t = min(tables, key=lambda it: np.hypot(it.pos[0] - x, it.pos[1] - y))
    rng = np.random.default_rng([seed, 77])
    yaw = float(np.arctan2(t.pos[1] - y, t.pos[0] - x) + rng.uniform(-0.2, 0.2))
    scene.robot_start_xy_yaw = (x, y, yaw)
    return t


def _pick_reference_goal(scene, seed: int):
    """ref_goal: an obstacle or table at least ``REF_MIN_DISTANCE_M`` away and in view from the
    start (faced, jittered), and its reference image: the object seen once from another
    viewpoint, cropped around it, as a user would show it. Returns (item, reference rgb)."""
    from ..sim.views import SceneRenderer, reference_crop

    x, y, _ = scene.robot_start_xy_yaw
    rng = np.random.default_rng([seed, 78])
    cands = [it for it in scene.items if it.kind in ("table", "obstacle")
             and np.hypot(it.pos[0] - x, it.pos[1] - y) >= REF_MIN_DISTANCE_M]
    if not cands:
        raise ValueError(f"ref_goal: no obstacle or table {REF_MIN_DISTANCE_M} m or more from the start in this scene")
    r = SceneRenderer(scene)
    try:
        for i in rng.permutation(len(cands)):
            it = cands[i]
            yaw = float(np.arctan2(it.pos[1] - y, it.pos[0] - x) + rng.uniform(-0.2, 0.2))
            r.set_view(x, y, yaw)
            seen = np.isin(r.render()[2], r.world.item_geoms[it.name]).sum()
            if seen < REF_MIN_PIXELS:
                continue
            ref = reference_crop(r, it, rng)
            if ref is not None:
                scene.robot_start_xy_yaw = (x, y, yaw)
                return it, ref
    finally:
        r.close()
    raise ValueError("ref_goal: no candidate goal object is in view from the start in this scene")


REF_MIN_DISTANCE_M = 1.5
REF_MIN_PIXELS = 15


def goal_point(scene, table, start_xy):
    occ = Occupancy(scene)
    to_robot = np.asarray(start_xy, float) - np.array(table.pos[:2])
    to_robot /= max(np.linalg.norm(to_robot), 1e-9)
    for dist in np.arange(0.05, 2.5, 0.05):
        p = np.array(table.pos[:2]) + dist * to_robot
        if occ.clearance(p)[0] >= GOAL_STANDOFF_M:
            return p
    return np.array(table.pos[:2]) + 1.0 * to_robot


def nav_attention(scn, planner, camera, world, goal_item, reference) -> object:
    """The attention source for ``nav.planner`` and the task (None: predicted from RGB; the NoMaD-style policy has
    none)."""
    if scn.nav.planner == "nomad":
        return None
    if scn.nav.planner == "gt_attention" and goal_item is not None:
        ids = world.item_geoms[goal_item.name]
        return lambda rgb, data: np.isin(camera.segmentation(data), ids).astype(np.float32)
    if reference is not None:
        return lambda rgb, data: planner.attention_from_reference(rgb, reference)
    return None


def _sim_only(scn, robot_opts) -> None:
    if robot_opts is not None and robot_opts.backend != "sim":
        raise ValueError(f"task {scn.task}: runs on the in-process simulator (it renders the head camera)")


def run_navigate(scn: NavScenario, seed: int, out_dir: Path | None = None, video: bool = False, viewer: bool = False,
                 robot_opts: RobotOptions | None = None, log: bool = False) -> dict:
    _sim_only(scn, robot_opts)
    nav = scn.nav
    scene = scn.scene.build(seed)
    goal_directed = scn.task in ("goal_nav", "ref_goal")
    reference = None
    if scn.task == "ref_goal":
        goal_item, reference = _pick_reference_goal(scene, seed)
    else:
        goal_item = face_a_table(scene, seed) if goal_directed else None
    goal_image = None  # nav.planner nomad: the goal as a picture (ref_goal's reference; goal_nav: the table's)
    if nav.planner == "nomad" and goal_directed:
        goal_image = reference if reference is not None else _reference_of(scene, goal_item, seed)
    with Episode(scn, seed, out_dir, video, viewer, robot_opts, scene=scene, log=log) as ep:
        # one torch thread: beside the controller (numpy/BLAS, pinocchio) two threads starve each other on 2 cores
        if nav.planner == "nomad":
            from planner.nomad import DEFAULT_NOMAD, NomadPolicy
            planner = NomadPolicy(DEFAULT_NOMAD, threads=1)
        elif nav.planner not in ("straight", "heuristic"):
            from planner.policy import DiffusionPlanner
            planner = DiffusionPlanner(threads=1)
        else:
            planner = None
        cam = ep.camera()
        start = ep.start_pose()
        goal_true = goal_point(scene, goal_item, start[:2]) if goal_directed else None
        if goal_true is not None:
            ep.mark("goal", [goal_true[0], goal_true[1], 0.02], (1.0, 0.1, 0.1, 0.8), 0.05)
        depth_cam = ep.camera(nav.depth.size_px) if goal_directed and nav.goal_refine == "depth" else None
        navigator = VisionNavigator(scn, "goal_nav" if goal_directed else "explore", planner, cam,
                                    ep.plan_world.model, ep.world.joints, seed,
                                    nav_attention(scn, planner, cam, ep.world, goal_item, reference),
                                    _line_goal(nav, goal_true, start), depth_cam, goal_image)
        log = PathLog(ep)
        walker = Walker(ep, scn.walking, scn.command_limits)
        ep.run([Navigate(walker, navigator, nav)], nav.max_duration_s, samplers=[log])
        m = _metrics(ep, navigator, log, goal_directed, goal_true, goal_item, start)
        m["command_limiter"] = walker.limiter.counters()
        if nav.planner == "nomad":
            m["nomad_goal_image"] = goal_image is not None
        ep.write(m, {"xy": np.array(log.xy), "plans": np.array(navigator.log_plan)})
        if out_dir is not None:
            frames = list(navigator.frames)
            shown = reference if reference is not None else goal_image
            if shown is not None:
                frames.insert(0, (shown, None, None, "reference image (shown once)"))
            plot_navigation(scene, np.array(log.xy), np.array(navigator.log_plan), goal_true, frames[:4],
                            Path(out_dir) / "nav.png", np.array(navigator.goal_measured),
                            scn.nav.success_m if goal_directed else None, run_title(m))
    return m


def _reference_of(scene, item, seed: int) -> np.ndarray | None:
    """The goal table seen once from another viewpoint, cropped around it (the NoMaD-style baseline's goal image on
    goal_nav, where the planner's own attention picks the table); None where no view shows it."""
    from ..sim.views import SceneRenderer, reference_crop

    r = SceneRenderer(scene)
    try:
        return reference_crop(r, item, np.random.default_rng([seed, 80]))
    finally:
        r.close()


def _line_goal(nav, goal_true, start):
    """The straight line's end for the line baselines: the true goal (``straight``, an oracle) or the point
    ``nav.heuristic_ahead_m`` ahead of the start pose (``heuristic``, planner-free); None for the planner."""
    if nav.planner == "straight":
        return goal_true
    if nav.planner == "heuristic":
        x, y, yaw = start
        return np.array([x + nav.heuristic_ahead_m * np.cos(yaw), y + nav.heuristic_ahead_m * np.sin(yaw)])
    return None


def _metrics(ep: Episode, navigator: VisionNavigator, log: PathLog, goal_directed: bool, goal_true, goal_item,
             start) -> dict:
    fell = bool(ep.contacts.fell)
    if fell:
        status = "fell"
    elif navigator.arrived_t is not None:
        status = "arrived"
    elif navigator.stopped_no_plan:
        status = "stopped_no_plan"
    else:
        status = "timeout" if goal_directed else "explored"
    nav = ep.scn.nav
    goal_err = float(np.linalg.norm(ep.truth.base_xy() - goal_true)) if goal_directed else None
    env_hits = ep.contacts.scene_collisions
    walked = goal_directed or log.distance_m >= nav.explore_min_distance_m
    if not walked and status == "explored":
        status = "walked_too_little"
    explore = {} if goal_directed else {"area_covered_m2": log.area_covered_m2(nav.coverage_radius_m),
                                        "explore_min_distance_m": nav.explore_min_distance_m}
    return {
        **ep.common_metrics(), "planner": nav.planner,
        "success": bool(not fell and env_hits == 0 and walked and (goal_err is None or goal_err <= nav.success_m)),
        "status": status, "collisions": env_hits, "self_contacts": ep.contacts.self_contacts,
        "min_clearance_m": round(log.clearance.min_clearance_m, 4), "mean_clearance_m": log.mean_clearance_m,
        **explore,
        "goal_error_m": None if goal_err is None else round(goal_err, 4),
        "goal_true_xy": None if goal_true is None else [float(v) for v in goal_true],
        "goal_item": goal_item.name if goal_item is not None else None,
        "distance_m": log.distance_m, **navigator.report(), "plan_hz_sim": nav.plan_hz,
        "start_xy_yaw": [float(v) for v in start], "end_xy_yaw": list(ep.truth.base_xy_yaw()),
    }
