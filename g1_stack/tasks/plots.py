"""The plots a run writes beside its metrics: reach.png (the palm's approach) and nav.png (where the robot walked and
what the head camera saw)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from models.g1.pregrasp import PreGraspTarget


def run_title(m: dict) -> str:
    """'scenario, seed N: success' or '...: failed (status, why)' from a run's metrics."""
    why = [str(m["status"])] if m.get("status") else []
    if m.get("fell"):
        why.append("fell")
    if m.get("collisions"):
        why.append(f"{m['collisions']} collision(s)")
    if m.get("hand_pos_error_m") is not None:
        why.append(f"palm {100 * m['hand_pos_error_m']:.1f} cm off")
    elif m.get("goal_error_m") is not None:
        why.append(f"goal {m['goal_error_m']:.2f} m off")
    outcome = "success" if m.get("success") else "failed" + (f" ({', '.join(why)})" if why else "")
    return f"{m.get('scenario', '')}, seed {m.get('seed')}: {outcome}"


def plot_reach(trace: np.ndarray, target: PreGraspTarget, path: Path, tol_m: float, title: str = "") -> None:
    """reach.png: the palm's distance to the pre-grasp target over time, with the success tolerance (the scenario's
    ``success.pos_tol_m``), and the balance controller's commanded CoP and measured DCM; ``title`` above both."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if len(trace) == 0:
        return
    t = trace[:, 0]
    err = np.linalg.norm(trace[:, 1:4] - target.p_world, axis=1)
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].plot(t, 100 * err, label="palm error")
    ax[0].axhline(100 * tol_m, color="r", ls="--", lw=0.8, label=f"success tolerance {100 * tol_m:g} cm")
    ax[0].set(xlabel="t [s]", ylabel="palm error [cm]", title="palm to pre-grasp target", yscale="log")
    ax[0].legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=2)
    ax[1].plot(t, trace[:, 4], label="CoP x")
    ax[1].plot(t, trace[:, 6], label="DCM x")
    ax[1].plot(t, trace[:, 5], label="CoP y")
    ax[1].plot(t, trace[:, 7], label="DCM y")
    ax[1].set(xlabel="t [s]", ylabel="position [m]", title="balance: commanded CoP and measured DCM")
    ax[1].legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=4)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)


def plot_navigation(scene, xy, plans, goal, frames, path: Path, measured=None, goal_tol_m: float | None = None,
                    title: str = "") -> None:
    """nav.png: the bird's-eye trajectory with obstacles, planned goals and depth-measured goals, the goal with its
    success radius (``goal_tol_m``), and head-camera frames with their plans and attention; ``title`` above all."""
    from matplotlib.patches import Circle

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    n = 1 + len(frames)
    fig, ax = plt.subplots(1, n, figsize=(4 * n, 4))
    ax = np.atleast_1d(ax)
    a = ax[0]
    for it in scene.items:
        if it.kind in ("table", "obstacle", "wall"):
            for g in it.geoms:
                hx, hy = (g.size[0], g.size[1]) if g.shape == "box" else (g.size[0], g.size[0])
                c, s = np.cos(it.yaw_rad), np.sin(it.yaw_rad)
                px = it.pos[0] + c * g.pos[0] - s * g.pos[1]
                py = it.pos[1] + s * g.pos[0] + c * g.pos[1]
                a.add_patch(Rectangle((px - hx, py - hy), 2 * hx, 2 * hy, angle=float(np.degrees(it.yaw_rad)),
                                      rotation_point="center", color="0.6"))
    if len(xy):
        a.plot(xy[:, 0], xy[:, 1], "b-", label="base (truth)")
    if len(plans):
        a.plot(plans[:, 1], plans[:, 2], "g.", ms=3, label="planned goals")
    if measured is not None and len(measured):
        a.plot(measured[:, 0], measured[:, 1], "m+", ms=5, label="goal measured by depth")
    if goal is not None:
        a.plot(goal[0], goal[1], "r*", ms=12, label="true goal")
        if goal_tol_m:
            a.add_patch(Circle((goal[0], goal[1]), goal_tol_m, fill=False, color="r", ls="--", lw=0.8,
                               label=f"success radius {goal_tol_m:g} m"))
    a.set_aspect("equal")
    a.set(xlabel="x [m]", ylabel="y [m]", title="bird's-eye view")
    a.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.16), ncol=2)
    for i, (rgb, px, attn, name) in enumerate(frames):
        b = ax[i + 1]
        b.imshow(rgb)
        if attn is not None:
            b.imshow(attn, alpha=0.35, cmap="magma")
        if px is not None:
            b.plot(px[:, 0], px[:, 1], "c.-")
        b.set_title(name, fontsize=8)
        b.axis("off")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90, bbox_inches="tight")  # the legends below the axes stay in the picture
    plt.close(fig)
