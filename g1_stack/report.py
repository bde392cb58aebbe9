"""``g1-stack report DIR [DIR ...]``: a Markdown report of one or more ``validate`` outputs.

For each directory: the paper's metrics (success rate, collision-free rate, fall rate, mean
clearance, goal / pre-grasp error; "collision-free" counts contacts with the scene, and where
a run reports them, the robot touching itself is its own column), a histogram of the error, the failed seeds with why, and
links to each seed's plots (``nav.png``: bird's-eye trajectory and head-camera frames with
attention and the plan; ``reach.png``). Several directories (e.g. the planner and its
baselines on the same seeds) become rows of one table. Writes ``DIR/report.md`` (the first
directory, or ``--out``) and ``errors.png``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

ERROR_KEYS = ("goal_error_m", "hand_pos_error_m")


def _rows(d: Path) -> list[dict]:
    rows = []
    for f in sorted(d.glob("seed_*/metrics.json"), key=lambda p: int(p.parent.name.split("_")[1])):
        rows.append(json.loads(f.read_text()))
    if not rows:
        raise FileNotFoundError(f"{d}: no seed_*/metrics.json (run `g1-stack validate SCENARIO --seeds A:B --out {d}`)")
    return rows


def _why(m: dict) -> str:
    if m.get("fell"):
        return "fell"
    if m.get("collisions"):
        return f"{m['collisions']} collision(s)"
    if m.get("status") and m["status"] not in ("arrived", "explored", "reached"):
        return m["status"]
    for k in ERROR_KEYS:
        if m.get(k) is not None:
            return f"{k} {m[k]:.3f}"
    return "criteria not met"


def table_row(name: str, rows: list[dict]) -> dict:
    n = len(rows)
    err_key = next((k for k in ERROR_KEYS if rows[0].get(k) is not None), None)
    errs = np.array([r[err_key] for r in rows if r.get(err_key) is not None]) if err_key else np.zeros(0)
    clear = np.array([r["min_clearance_m"] for r in rows if r.get("min_clearance_m") is not None])
    return {
        "name": name, "scenario": rows[0].get("scenario", ""), "n": n,
        "success_rate": sum(bool(r.get("success")) for r in rows) / n,
        "collision_free_rate": sum(r.get("collisions", 0) == 0 for r in rows) / n,
        "fall_rate": sum(bool(r.get("fell")) for r in rows) / n,
        "self_contact_rate": (sum(r.get("self_contacts", 0) > 0 for r in rows) / n) if "self_contacts" in rows[0] else None,
        "min_clearance_m_mean": float(clear.mean()) if len(clear) else None,
        "error_key": err_key,
        "error_median": float(np.median(errs)) if len(errs) else None,
        "error_mean": float(errs.mean()) if len(errs) else None,
        "seeds": [r["seed"] for r in rows],
    }


def _labels(dirs: list[Path]) -> list[str]:
    """Each run's name: its folder's, or parent/folder where two runs share a folder name."""
    names = [d.name for d in dirs]
    return [f"{d.parent.name}/{d.name}" if names.count(d.name) > 1 else d.name for d in dirs]


def report(dirs: list[Path], out: Path | None = None) -> Path:
    out = out or dirs[0]
    out.mkdir(parents=True, exist_ok=True)
    data = [(d, _rows(d)) for d in dirs]
    labels = _labels(dirs)
    rows = [table_row(name, r) for name, (d, r) in zip(labels, data)]
    lines = ["# Validation report", "",
             "| run | scenario | seeds | n | success | collision-free | falls | self-contact | mean min clearance | "
             "error (median / mean) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for t, (d, r) in zip(rows, data):
        cl = f"{t['min_clearance_m_mean']:.3f} m" if t["min_clearance_m_mean"] is not None else "-"
        er = (f"{t['error_key']}: {t['error_median']:.3f} / {t['error_mean']:.3f} m" if t["error_median"] is not None
              else "-")
        sc = f"{t['self_contact_rate']:.2f}" if t["self_contact_rate"] is not None else "-"
        seeds = f"{min(m['seed'] for m in r)}-{max(m['seed'] for m in r)}" if r else "-"
        lines.append(f"| {t['name']} | {t['scenario']} | {seeds} | {t['n']} | {t['success_rate']:.2f} | "
                     f"{t['collision_free_rate']:.2f} | {t['fall_rate']:.2f} | {sc} | {cl} | {er} |")
    _hist(data, labels, out / "errors.png")
    lines += ["", "![errors](errors.png)", ""]
    for name, (d, r) in zip(labels, data):
        lines += [f"## {name}", ""]
        failed = [m for m in r if not m.get("success")]
        lines.append(f"Failed seeds ({len(failed)}): " + (", ".join(f"{m['seed']} ({_why(m)})" for m in failed) or "none"))
        lines.append("")
        for m in r[:10]:
            for img in ("nav.png", "reach.png", "video.mp4"):
                p = d / f"seed_{m['seed']}" / img
                if p.is_file():
                    lines.append(f"- seed {m['seed']}: [{img}]({p.relative_to(out) if p.is_relative_to(out) else p})")
        lines.append("")
    path = out / "report.md"
    path.write_text("\n".join(lines))
    (out / "report.json").write_text(json.dumps(rows, indent=2))
    return path


def _hist(data, labels: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    drawn = False
    for name, (d, rows) in zip(labels, data):
        key = next((k for k in ERROR_KEYS if rows and rows[0].get(k) is not None), None)
        if key is None:
            continue
        e = [r[key] for r in rows if r.get(key) is not None]
        ax.hist(e, bins=15, alpha=0.5, label=f"{name} ({key})")
        drawn = True
    ax.set(xlabel="error [m]", ylabel="seeds", title="final error per seed")
    if drawn:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
