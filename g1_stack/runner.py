"""Run scenarios: one seed (``run``), many seeds (``validate``) and parameter grids (``sweep``)."""

from __future__ import annotations

import csv
import itertools
import json
import multiprocessing as mp
import os
import traceback
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from .scenario import load_scenario
from .tasks import TASK_RUNNERS

SUMMARY_SKIP = {"seed", "final_qpos", "target_hand_pos_world_m", "target_hand_rot_world"}


def parse_seeds(text: str) -> list[int]:
    """'A:B' -> [A, ..., B-1]; 'N' -> [N]; 'a,b,c' -> [a, b, c]."""
    try:
        if ":" in text:
            a, b = text.split(":")
            seeds = list(range(int(a), int(b)))
        else:
            seeds = [int(x) for x in text.split(",")]
    except ValueError:
        raise ValueError(f"--seeds {text!r}: expected A:B (A included, B excluded), N or a,b,c") from None
    if not seeds:
        raise ValueError(f"--seeds {text!r}: selects no seed (B must be greater than A)")
    return seeds


def run_one(scenario_path: str, seed: int, out_dir: str | None, overrides: list[str] | None = None,
            video: bool = False, viewer: bool = False, robot_opts=None) -> dict:
    scn = load_scenario(scenario_path, overrides)
    return TASK_RUNNERS[scn.task](scn, seed, Path(out_dir) if out_dir else None, video=video, viewer=viewer,
                                  robot_opts=robot_opts)


def _run_star(args):
    """One job; an exception in it becomes that seed's row (``success`` false, ``error`` the exception, its traceback
    in the run folder's ``error.txt``), so one seed that raises does not lose the other seeds' summary."""
    _, seed, out_dir = args[:3]
    try:
        return run_one(*args)
    except Exception as e:  # noqa: BLE001 - reported per seed, counted in the summary
        if out_dir:
            Path(out_dir).mkdir(parents=True, exist_ok=True)
            (Path(out_dir) / "error.txt").write_text(traceback.format_exc())
        first = (str(e).strip().splitlines() or [""])[0]
        return {"seed": seed, "success": False, "error": f"{type(e).__name__}: {first}"}


def map_jobs(fn, jobs: list, workers: int, desc: str) -> list:
    """``[fn(job) for job in jobs]`` on ``workers`` processes (spawned; in line for 1), in order, with a progress
    bar."""
    from concurrent.futures import as_completed

    from tqdm import tqdm

    results: list = [None] * len(jobs)
    if workers <= 1:
        for i, job in enumerate(tqdm(jobs, desc=desc, unit="run")):
            results[i] = fn(job)
        return results
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        futs = {pool.submit(fn, job): i for i, job in enumerate(jobs)}
        for fut in tqdm(as_completed(futs), total=len(futs), desc=desc, unit="run"):
            results[futs[fut]] = fut.result()
    return results


def run_many(jobs: list[tuple], workers: int, desc: str) -> list[dict]:
    """Run (scenario, seed, out_dir, overrides, video) jobs; a job that raises becomes its seed's row."""
    return map_jobs(_run_star, jobs, workers, desc)


def summarize(rows: list[dict]) -> dict:
    """success_rate (a seed whose run raised counts as failed) plus mean/median/max of every numeric (and boolean)
    metric over the seeds that ran; ``errors`` maps each seed that raised to its exception."""
    out: dict = {"n": len(rows), "success_rate": float(np.mean([bool(r["success"]) for r in rows])) if rows else 0.0}
    ran = [r for r in rows if "error" not in r]
    keys = [k for k in ran[0] if k not in SUMMARY_SKIP] if ran else []
    for k in keys:
        vals = [r[k] for r in ran if isinstance(r.get(k), (int, float, bool)) and r.get(k) is not None]
        if len(vals) != len(ran):
            continue
        a = np.asarray(vals, dtype=float)
        out[k] = {"mean": float(a.mean()), "median": float(np.median(a)), "max": float(a.max())}
    out["failed_seeds"] = [r["seed"] for r in rows if not r["success"]]
    out["errors"] = {str(r["seed"]): r["error"] for r in rows if "error" in r}
    return out


def format_summary(summary: dict) -> str:
    lines = [f"runs: {summary['n']}   success_rate: {summary['success_rate']:.3f}",
             f"{'metric':<22}{'mean':>12}{'median':>12}{'max':>12}"]
    for k, v in summary.items():
        if isinstance(v, dict) and "mean" in v:
            lines.append(f"{k:<22}{v['mean']:>12.4g}{v['median']:>12.4g}{v['max']:>12.4g}")
    if summary.get("failed_seeds"):
        lines.append(f"failed seeds: {summary['failed_seeds']}")
    for seed, err in summary.get("errors", {}).items():
        lines.append(f"seed {seed} raised (traceback in its error.txt): {err}")
    return "\n".join(lines)


def validate(scenario_path: str, seeds: list[int], out_dir: Path, overrides: list[str] | None = None,
             workers: int | None = None, video: bool = False) -> dict:
    load_scenario(scenario_path, overrides)  # fail fast on a bad file before spawning workers
    out_dir.mkdir(parents=True, exist_ok=True)
    workers = workers or min(os.cpu_count() or 1, 2)
    jobs = [(scenario_path, s, str(out_dir / f"seed_{s}"), overrides, video) for s in seeds]
    rows = run_many(jobs, workers, f"validate {Path(scenario_path).stem}")
    summary = summarize(rows)
    summary["scenario"] = str(scenario_path)
    summary["seeds"] = [seeds[0], seeds[-1] + 1] if seeds == list(range(seeds[0], seeds[-1] + 1)) else seeds
    summary["overrides"] = overrides or []
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def split_values(text: str) -> list:
    """'a,b,[1,2]' -> ['a', 'b', [1, 2]] (commas inside brackets are kept)."""
    import yaml

    parts, depth, cur = [], 0, ""
    for ch in text:
        if ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    parts.append(cur)
    return [yaml.safe_load(p) for p in parts if p.strip() != ""]


def sweep(scenario_path: str, grid: list[str], seeds: list[int], out_dir: Path, base_overrides: list[str] | None = None,
          workers: int | None = None) -> list[dict]:
    """Cartesian product of ``key=v1,v2,...`` settings; one validate per setting."""
    axes = []
    for g in grid:
        if "=" not in g:
            raise ValueError(f"--set {g!r}: expected key=v1,v2,...")
        k, vals = g.split("=", 1)
        axes.append((k.strip(), split_values(vals)))
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for combo in itertools.product(*[[(k, v) for v in vs] for k, vs in axes]):
        overrides = list(base_overrides or []) + [f"{k}={json.dumps(v)}" for k, v in combo]
        tag = "__".join(f"{k}={v}" for k, v in combo).replace("/", "_").replace(" ", "")
        summ = validate(scenario_path, seeds, out_dir / tag, overrides, workers)
        row = {k: v for k, v in combo}
        row["success_rate"] = summ["success_rate"]
        for m, v in summ.items():
            if isinstance(v, dict) and "mean" in v:
                row[f"{m}_mean"] = v["mean"]
        rows.append(row)
    keys = list(rows[0].keys())
    with open(out_dir / "sweep.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    _plot_sweep(rows, [k for k, _ in axes], out_dir / "sweep.png")
    return rows


def _plot_sweep(rows: list[dict], keys: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [", ".join(f"{k.split('.')[-1]}={r[k]}" for k in keys) for r in rows]
    x = np.arange(len(rows))
    fig, ax = plt.subplots(1, 2, figsize=(max(8, len(rows) * 1.2), 4))
    ax[0].bar(x, [r["success_rate"] for r in rows])
    ax[0].set(ylabel="success rate", ylim=(0, 1.05), title="success rate per setting")
    err = [r.get("hand_pos_error_m_mean", np.nan) * 100 for r in rows]
    ax[1].bar(x, err, color="tab:orange")
    ax[1].set(ylabel="mean palm error [cm]", title="palm position error")
    for a in ax:
        a.set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
