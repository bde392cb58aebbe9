"""``g1-stack planner eval``: held-out scenes, the paper's metrics, baselines and ablations.

Per task on scenes never used for training (seeds offset by ``EVAL_SEED_OFFSET``):
explore: collision rate (a lifted waypoint inside an obstacle footprint or off the floor) and
clearance; goal_nav: success (lifted goal within 0.5 m of the true goal, as in the paper) on
views of a table, the goal the attention predictor picks itself (autonomous goal navigation);
goal_nav_any_object: the same with the target any visible table or obstacle, which the
predicted attention cannot know (a harder definition, for comparison);
ref_goal: those views with the attention matched from a reference image of the target seen
once from another viewpoint; pregrasp: success within 3 cm. Also ADE/FDE in pixels and metres,
traversability IoU, plan rate and peak memory; rows for two baselines on the same samples (a
straight line to the true goal; the pipeline fed ground-truth attention).
"""

from __future__ import annotations

import json
import resource
import time
from pathlib import Path

import numpy as np

from g1_stack.sim.views import SceneRenderer, reference_crop
from models.g1.pregrasp import STANDOFF_M, camera_heading_yaw, pose_from_surface_point

from .. import K_WAYPOINTS
from ..data import SUBSETS
from ..geometry import Occupancy, lift
from ..policy import DiffusionPlanner
from .labels import nav_sample, pregrasp_sample, scene_for

EVAL_SEED_OFFSET = 100_000
NAV_SUCCESS_M = 0.5
PREGRASP_SUCCESS_M = 0.03
OFF_FLOOR_M = 0.25


def pregrasp_palm(p_surface: np.ndarray, T_world_cam: np.ndarray, standoff_m: float = STANDOFF_M) -> np.ndarray:
    """Pre-grasp palm position from the planned approach point on the object's surface (``models.g1.pregrasp``),
    the heading taken from the camera's horizontal axes."""
    return pose_from_surface_point(p_surface, T_world_cam[:3, 3], camera_heading_yaw(T_world_cam), standoff_m).p_world


def _nav_metrics(occ: Occupancy, pts: np.ndarray, goal_gt: np.ndarray) -> dict:
    clear = occ.clearance(pts[:, :2])
    collide = bool(np.any(clear <= 0.0) or np.any(np.abs(pts[:, 2]) > OFF_FLOOR_M))
    return {"collision": collide, "min_clearance_m": float(clear.min()),
            "goal_error_m": float(np.linalg.norm(pts[-1, :2] - goal_gt[:2]))}


def _common(plan, s, K, pts) -> dict:
    gt_px = s.traj_px[:K_WAYPOINTS]
    unit = 0.01 if s.scale == 1 else 1.0
    gt_pts = lift(gt_px, s.wp_depth * unit, s.T_world_cam, K)
    trav_pred = plan.traversability > 0.5
    gt = s.trav.astype(bool)
    iou = float((trav_pred & gt).sum() / max((trav_pred | gt).sum(), 1))
    return {"ade_px": float(np.linalg.norm(plan.waypoints_px - gt_px, axis=1).mean()),
            "fde_px": float(np.linalg.norm(plan.waypoints_px[-1] - gt_px[-1])),
            "ade_m": float(np.linalg.norm(pts - gt_pts, axis=1).mean()),
            "fde_m": float(np.linalg.norm(pts[-1] - gt_pts[-1])), "trav_iou": iou}


def evaluate(checkpoint: Path, seeds: list[int], out_dir: Path, views: int = 2, with_baselines: bool = True,
             ablation_checkpoints: dict[str, Path] | None = None, device: str = "cpu", family: str = "plain",
             nomad_checkpoint: Path | None = None) -> dict:
    """The planner on ``seeds`` (offset by ``EVAL_SEED_OFFSET``) of the scene ``family`` (``labels.scene_for``);
    with ``nomad_checkpoint`` the NoMaD-style baseline (``planner.nomad``) on the same navigation views: exploring
    (no goal) on explore views, and given the reference crop of the target on the goal views (``goal_nav``: the
    table; ``ref_goal``: any object, the crop the planner's reference matching gets)."""
    from tqdm import tqdm

    planner = DiffusionPlanner(checkpoint, device=device)
    nomad = None
    if nomad_checkpoint is not None:
        from ..nomad import NomadPolicy

        nomad = NomadPolicy(nomad_checkpoint)
    rows: dict[str, list[dict]] = {"explore": [], "goal_nav": [], "goal_nav_any_object": [], "ref_goal": [],
                                   "pregrasp": [], "pregrasp_far": []}
    base_rows: dict[str, dict[str, list[dict]]] = {"straight_line": {k: [] for k in rows},
                                                    "gt_attention": {k: [] for k in rows}}
    nomad_rows: dict[str, list[dict]] = {k: [] for k in rows}
    plan_times = []
    examples = []
    for seed in tqdm(seeds, desc="planner eval", unit="seed"):
        eseed = EVAL_SEED_OFFSET + seed
        for subset in SUBSETS:
            # pregrasp_far: pre-grasp views from where navigation hands over (up to 0.65 m further back);
            # goal_table: autonomous goal navigation (the table, by the predicted attention); goal_nav:
            # any visible object, its attention matched from a reference image (ref_goal)
            task, pviews = SUBSETS[subset]
            rng = np.random.default_rng([eseed, 7] + {"far": [1], "table": [2]}.get(pviews, []))
            scene = scene_for(task, eseed, family)
            r = SceneRenderer(scene)
            occ = Occupancy(scene) if task != "pregrasp" else None
            K = r.cam.intrinsics.K
            got = 0
            nomad_pending: list = []  # goal_table samples whose reference view the baseline still needs
            for v in range(views * 4):
                if got >= views:
                    break
                s = (pregrasp_sample(r, rng, eseed, v, pviews) if task == "pregrasp"
                     else nav_sample(r, occ, task, rng, eseed, v, pviews))
                if s is None:
                    continue
                got += 1
                variants = [({"goal_table": "goal_nav", "goal_nav": "goal_nav_any_object"}.get(subset, subset), None)]
                if subset == "goal_nav":
                    ref = reference_crop(r, scene.item(s.target_item), rng)
                    if ref is not None:
                        variants.append(("ref_goal", planner.attention_from_reference(s.rgb, ref)))
                if nomad is not None and task != "pregrasp":
                    if subset == "goal_table":  # its reference view rendered after the planner's views (below)
                        nomad_pending.append((s, v))
                    elif subset == "explore" or ref is not None:
                        _nomad_row(nomad, nomad_rows, subset, s, occ, K, None if subset == "explore" else ref, v)
                for name, att in variants:
                    t0 = time.perf_counter()
                    plan = planner.plan(s.rgb, "goal_nav" if name == "ref_goal" else task, attention=att, seed=v)
                    pts = plan.lift(s.T_world_cam, K).points_world
                    plan_times.append(time.perf_counter() - t0)
                    m = _common(plan, s, K, pts)
                    if task == "pregrasp":
                        m["goal_error_m"] = float(np.linalg.norm(pregrasp_palm(pts[-1], s.T_world_cam) - s.goal_world))
                        m["success"] = m["goal_error_m"] <= PREGRASP_SUCCESS_M
                    else:
                        m.update(_nav_metrics(occ, pts, s.goal_world))
                        m["success"] = (not m["collision"]) and (task == "explore" or m["goal_error_m"] <= NAV_SUCCESS_M)
                    rows[name].append(m)
                    if len(examples) < 12 and v == 0:
                        examples.append((name, s, plan))
                    if not with_baselines:
                        continue
                    # baselines on the same sample: straight line to the true goal; ground-truth attention
                    unit = 0.01 if s.scale == 1 else 1.0
                    gt_pts = lift(s.traj_px[:K_WAYPOINTS], s.wp_depth * unit, s.T_world_cam, K)
                    line = np.linspace(gt_pts[0], s.goal_world, K_WAYPOINTS)
                    bl = {"goal_error_m": 0.0, "success": True}
                    if task != "pregrasp":
                        bl.update(_nav_metrics(occ, line, s.goal_world))
                        bl["success"] = not bl["collision"]
                    base_rows["straight_line"][name].append(bl)
                    if name != "ref_goal":
                        p2 = planner.plan(s.rgb, task, attention=s.attn.astype(np.float32), seed=v)
                        pts2 = p2.lift(s.T_world_cam, K).points_world
                        if task == "pregrasp":
                            e = float(np.linalg.norm(pregrasp_palm(pts2[-1], s.T_world_cam) - s.goal_world))
                            base_rows["gt_attention"][name].append({"goal_error_m": e, "success": e <= PREGRASP_SUCCESS_M})
                        else:
                            mm = _nav_metrics(occ, pts2, s.goal_world)
                            mm["success"] = (not mm["collision"]) and (task == "explore" or mm["goal_error_m"] <= NAV_SUCCESS_M)
                            base_rows["gt_attention"][name].append(mm)
            for s, v in nomad_pending:  # after the planner's views: its renders stay exactly as without the baseline
                goal_img = reference_crop(r, scene.item(s.target_item), np.random.default_rng([eseed, 7, 3, v]))
                if goal_img is not None:
                    _nomad_row(nomad, nomad_rows, subset, s, occ, K, goal_img, v)
            r.close()
    summary = _summarise(rows)
    summary["plan_hz"] = float(1.0 / np.mean(plan_times)) if plan_times else 0.0
    summary["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    summary["checkpoint"] = str(checkpoint)
    summary["family"] = family
    summary["seeds"] = [EVAL_SEED_OFFSET + seeds[0], EVAL_SEED_OFFSET + seeds[-1] + 1]
    if with_baselines:
        summary["baselines"] = {k: _summarise(v) for k, v in base_rows.items()}
    if nomad is not None:
        summary["nomad"] = {**{k: v for k, v in _summarise(nomad_rows).items() if v["n"]},
                            "checkpoint": str(nomad_checkpoint)}
    if ablation_checkpoints:
        summary["ablations"] = {}
        for name, path in ablation_checkpoints.items():
            summary["ablations"][name] = evaluate(path, seeds, out_dir / f"ablation_{name}", views, False,
                                                  device=device, family=family)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    _plot_examples(examples, out_dir / "examples.png")
    return summary


def _nomad_row(nomad, nomad_rows: dict, subset: str, s, occ: Occupancy, K: np.ndarray, goal_img, v: int) -> None:
    """The NoMaD-style baseline on one navigation view, into its row (goal_table views: goal_nav; goal_nav views,
    any object: ref_goal)."""
    task = "explore" if subset == "explore" else "goal_nav"
    pts = nomad.plan(s.rgb, s.T_world_cam, goal_img, seed=v)
    m = _nav_metrics(occ, pts, s.goal_world)
    m["success"] = (not m["collision"]) and (task == "explore" or m["goal_error_m"] <= NAV_SUCCESS_M)
    gt = lift(s.traj_px[:K_WAYPOINTS], s.wp_depth, s.T_world_cam, K)
    m["ade_m"] = float(np.linalg.norm(pts[:, :2] - gt[:, :2], axis=1).mean())
    m["fde_m"] = float(np.linalg.norm(pts[-1, :2] - gt[-1, :2]))
    nomad_rows[{"goal_table": "goal_nav", "goal_nav": "ref_goal"}.get(subset, subset)].append(m)


def _summarise(rows: dict[str, list[dict]]) -> dict:
    out = {}
    for task, rs in rows.items():
        if not rs:
            out[task] = {"n": 0}
            continue
        d: dict = {"n": len(rs)}
        if task == "explore":
            d["collision_rate"] = float(np.mean([r["collision"] for r in rs]))
            d["min_clearance_m_mean"] = float(np.mean([r["min_clearance_m"] for r in rs]))
        else:
            d["success_rate"] = float(np.mean([r["success"] for r in rs]))
            d["goal_error_m_median"] = float(np.median([r["goal_error_m"] for r in rs]))
            if "collision" in rs[0]:
                d["collision_rate"] = float(np.mean([r["collision"] for r in rs]))
        for k in ("ade_px", "fde_px", "ade_m", "fde_m", "trav_iou"):
            if k in rs[0]:
                d[k] = float(np.mean([r[k] for r in rs]))
        out[task] = d
    return out


def _plot_examples(examples, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not examples:
        return
    n = len(examples)
    fig, axes = plt.subplots(2, n, figsize=(2.2 * n, 4.6))
    axes = np.atleast_2d(axes).reshape(2, n)
    for i, (name, s, plan) in enumerate(examples):
        ax = axes[0, i]
        ax.imshow(s.rgb)
        ax.plot(s.traj_px[:K_WAYPOINTS, 0], s.traj_px[:K_WAYPOINTS, 1], "g.-", lw=1, ms=3, label="truth")
        for smp in plan.samples_px:
            ax.plot(smp[:K_WAYPOINTS, 0], smp[:K_WAYPOINTS, 1], "w-", lw=0.4, alpha=0.5)
        ax.plot(plan.waypoints_px[:, 0], plan.waypoints_px[:, 1], "r.-", lw=1.2, ms=3, label="plan")
        ax.set_title(name, fontsize=8)
        ax.set_xlim(-8, 71)
        ax.set_ylim(71, -8)
        ax.axis("off")
        axes[1, i].imshow(plan.attention, vmin=0, vmax=1, cmap="magma")
        axes[1, i].set_title("attention", fontsize=7)
        axes[1, i].axis("off")
    axes[0, 0].legend(fontsize=6, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
