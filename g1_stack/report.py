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

from . import atomic
from .run_folders import read_json, seed_dirs

ERROR_KEYS = ("goal_error_m", "hand_pos_error_m")


def _seed_row(folder: Path, seed: int) -> dict:
    """The seed's metrics.json; a seed that raised (its error.txt, or a metrics.json older than its error.txt) or
    never ran is a failed row saying so."""
    m, err = folder / "metrics.json", folder / "error.txt"
    if m.is_file() and not (err.is_file() and err.stat().st_mtime > m.stat().st_mtime):
        row = json.loads(m.read_text())
        row.setdefault("seed", seed)
        return row
    if err.is_file():
        last = (err.read_text().strip().splitlines() or ["raised"])[-1]
        return {"seed": seed, "success": False, "error": last}
    return {"seed": seed, "success": False, "error": "not run (no metrics.json)"}


def load_rows(d: Path) -> tuple[list[dict], list[str]]:
    """(a row for every seed of the run in ``d``, notes on what was left out). The run's seeds are those its
    summary.json names; seed folders it does not name (left by an earlier run into the same folder) are not
    counted. A folder without a summary (``g1-stack run`` outputs) counts every seed folder."""
    d = Path(d)
    summary = read_json(d / "summary.json")
    dirs = seed_dirs(d)
    if summary is not None and "seed_list" in summary:
        seeds = list(summary["seed_list"])
        stale = sorted(set(dirs) - set(seeds))
    else:
        seeds, stale = sorted(dirs), []
    if not seeds:
        raise FileNotFoundError(f"{d}: no seed_*/metrics.json (run `g1-stack validate SCENARIO --seeds A:B --out {d}`)")
    notes = []
    if stale:
        notes.append(f"seed folders not part of this run, not counted: {stale}")
    if summary is not None and summary.get("complete") is False:
        notes.append("the run has not finished: seeds without a result count as failed")
    return [_seed_row(d / f"seed_{s}", s) for s in seeds], notes


def _rows(d: Path) -> list[dict]:
    return load_rows(d)[0]


def _why(m: dict) -> str:
    if m.get("error"):
        return f"raised: {m['error']}"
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
    err_key = next((k for k in ERROR_KEYS if any(r.get(k) is not None for r in rows)), None)
    errs = np.array([r[err_key] for r in rows if r.get(err_key) is not None]) if err_key else np.zeros(0)
    clear = np.array([r["min_clearance_m"] for r in rows if r.get("min_clearance_m") is not None])
    return {
        "name": name, "scenario": next((r["scenario"] for r in rows if r.get("scenario")), ""), "n": n,
        "raised": sum("error" in r for r in rows),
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
    loaded = [load_rows(d) for d in dirs]
    data = [(d, rows) for d, (rows, _) in zip(dirs, loaded)]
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
    for (name, (d, r)), (_, notes) in zip(zip(labels, data), loaded):
        lines += [f"## {name}", ""]
        failed = [m for m in r if not m.get("success")]
        lines.append(f"Failed seeds ({len(failed)}): " + (", ".join(f"{m['seed']} ({_why(m)})" for m in failed) or "none"))
        lines.append("")
        for note in notes:
            lines += [f"Note: {note}", ""]
        for m in r[:10]:
            for img in ("nav.png", "reach.png", "video.mp4"):
                p = d / f"seed_{m['seed']}" / img
                if p.is_file():
                    lines.append(f"- seed {m['seed']}: [{img}]({p.relative_to(out) if p.is_relative_to(out) else p})")
        lines.append("")
    path = out / "report.md"
    atomic.write_text(path, "\n".join(lines))
    atomic.write_json(out / "report.json", rows)
    return path


def _hist(data, labels: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    drawn = False
    for name, (d, rows) in zip(labels, data):
        key = next((k for k in ERROR_KEYS if any(r.get(k) is not None for r in rows)), None)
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
