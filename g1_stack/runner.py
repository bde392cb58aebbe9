"""Run scenarios: one seed (``run``), many seeds (``validate``) and parameter grids (``sweep``)."""

from __future__ import annotations

import csv
import itertools
import json
import multiprocessing as mp
import os
import shutil
import traceback
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from models.config import to_dict

from . import atomic
from .provenance import provenance
from .run_folders import RESULT_FILES, read_json, seed_dirs, seeds_field
from .scenario import find_scenario, load_scenario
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
            video: bool = False, viewer: bool = False, robot_opts=None, log: bool = False) -> dict:
    """One seed; ``log``: also write the full-rate run log (``runlog.npz``, for ``g1-stack replay``)."""
    scn = load_scenario(scenario_path, overrides)
    return TASK_RUNNERS[scn.task](scn, seed, Path(out_dir) if out_dir else None, video=video, viewer=viewer,
                                  robot_opts=robot_opts, log=log)


def _run_star(args):
    """One job; an exception in it becomes that seed's row (``success`` false, ``error`` the exception; the row is its
    ``metrics.json``, the traceback its ``error.txt``), so one seed that raises does not lose the others' summary.
    A metrics.json or error.txt left in the folder from an earlier run is removed first: it never outlives this one."""
    scenario_path, seed, out_dir = args[:3]
    if out_dir:
        for name in ("metrics.json", "error.txt"):
            (Path(out_dir) / name).unlink(missing_ok=True)
    try:
        return run_one(*args)
    except Exception as e:  # noqa: BLE001 - reported per seed, counted in the summary
        first = (str(e).strip().splitlines() or [""])[0]
        row = {"seed": seed, "success": False, "error": f"{type(e).__name__}: {first}"}
        if out_dir:
            atomic.write_text(Path(out_dir) / "error.txt", traceback.format_exc())
            atomic.write_json(Path(out_dir) / "metrics.json",
                              {**row, "provenance": {**provenance(), "scenario_file": str(scenario_path)}})
        return row


def default_jobs() -> int:
    """Worker processes by default: the cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def map_jobs(fn, jobs: list, workers: int, desc: str, on_result=None, backend: str = "local") -> list:
    """``[fn(job) for job in jobs]``, in order, with a progress bar: on ``workers`` spawned processes (in line for 1),
    or as Ray tasks (``backend="ray"``: the cluster named by ``RAY_ADDRESS``, else a local one). ``on_result(i, r)``
    is called in this process as each job finishes."""
    from concurrent.futures import as_completed

    from tqdm import tqdm

    results: list = [None] * len(jobs)

    def done(i, r):
        results[i] = r
        if on_result is not None:
            on_result(i, r)

    if backend == "ray":
        _map_ray(fn, jobs, desc, done)
    elif workers <= 1:
        for i, job in enumerate(tqdm(jobs, desc=desc, unit="run")):
            done(i, fn(job))
    else:
        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
            futs = {pool.submit(fn, job): i for i, job in enumerate(jobs)}
            for fut in tqdm(as_completed(futs), total=len(futs), desc=desc, unit="run"):
                done(futs[fut], fut.result())
    return results


def _map_ray(fn, jobs: list, desc: str, done) -> None:
    try:
        import ray
    except ImportError:
        raise ValueError("--backend ray: Ray is not installed (pip install 'g1-stack[ray]')") from None
    from tqdm import tqdm

    started = not ray.is_initialized()
    if started:
        ray.init(include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        task = ray.remote(fn)
        refs = {task.remote(job): i for i, job in enumerate(jobs)}
        pending = list(refs)
        with tqdm(total=len(jobs), desc=desc, unit="run") as bar:
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                for ref in ready:
                    done(refs[ref], ray.get(ref))
                    bar.update(1)
    finally:
        if started:
            ray.shutdown()


def run_many(jobs: list[tuple], workers: int, desc: str, on_result=None, backend: str = "local") -> list[dict]:
    """Run (scenario, seed, out_dir, overrides, video) jobs; a job that raises becomes its seed's row."""
    return map_jobs(_run_star, jobs, workers, desc, on_result, backend)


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


def parse_shard(text: str | None) -> tuple[int, int] | None:
    """'i/n' (0 <= i < n) -> (i, n): this job runs every n-th seed starting at the i-th."""
    if not text:
        return None
    try:
        i, n = (int(x) for x in text.split("/"))
    except ValueError:
        raise ValueError(f"--shard {text!r}: expected i/n, e.g. 0/4 (shards 0 to n-1 of n)") from None
    if n < 1 or not 0 <= i < n:
        raise ValueError(f"--shard {text!r}: i must be in 0..n-1 and n at least 1")
    return i, n


def _prepare_out(out_dir: Path, scn, seeds: list[int], resume: bool, force: bool) -> dict[int, dict]:
    """Refuse an ``out_dir`` that holds an earlier run's results unless told what to do with them: ``force``
    deletes them (the seed folders and the summary files, nothing else), ``resume`` keeps the finished seeds of the
    same resolved scenario (returned by seed) and reruns the rest."""
    if resume and force:
        raise ValueError("--resume and --force: choose one (finish the earlier run, or delete it)")
    old_seeds = seed_dirs(out_dir)
    old_files = [f for f in RESULT_FILES if (out_dir / f).exists()]
    if not old_seeds and not old_files:
        return {}
    if force:
        for d in old_seeds.values():
            shutil.rmtree(d)
        for f in old_files:
            (out_dir / f).unlink()
        return {}
    if not resume:
        shown = ", ".join([f"seed_{k}" for k in sorted(old_seeds)[:3]] + old_files[:2])
        raise ValueError(f"--out {out_dir}: holds an earlier run's results ({shown}, ...); --resume finishes that run "
                         "(the same scenario and overrides), --force deletes them first")
    old = read_json(out_dir / "summary.json")
    want = to_dict(scn)
    if old is None or old.get("provenance", {}).get("scenario") != want:
        raise ValueError(f"--resume {out_dir}: its summary.json is missing or was made from another scenario or other "
                         "--set overrides; --force deletes it and starts again")
    done = {}
    for seed in seeds:
        m = read_json(out_dir / f"seed_{seed}" / "metrics.json")
        if m is not None and "error" not in m and m.get("provenance", {}).get("scenario") == want:
            done[seed] = m
    return done


def validate(scenario_path: str, seeds: list[int], out_dir: Path, overrides: list[str] | None = None,
             workers: int | None = None, video: bool = False, resume: bool = False, force: bool = False,
             backend: str = "local", shard: tuple[int, int] | None = None, log: bool = False) -> dict:
    """Run ``seeds`` (this shard's part of them) into ``out_dir/seed_<N>/``; ``summary.json`` is rewritten as each
    seed finishes (``complete`` false until the last) and says which seeds belong to the run."""
    scn = load_scenario(scenario_path, overrides)  # fail fast on a bad file before spawning workers
    if shard is not None:
        n_all, seeds = len(seeds), seeds[shard[0]::shard[1]]
        if not seeds:
            raise ValueError(f"--shard {shard[0]}/{shard[1]}: none of the {n_all} seeds falls in this shard")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = _prepare_out(out_dir, scn, seeds, resume, force)
    head = _summary_head(str(scenario_path), seeds, overrides or [], provenance(scn),
                         shard=list(shard) if shard else None, resumed_seeds=sorted(rows))

    def write(complete: bool) -> dict:
        return _write_summary(out_dir, rows, seeds, head, complete)

    write(False)
    todo = [s for s in seeds if s not in rows]
    # absolute paths: a worker (a Ray task on another node) may run in another folder
    path = str(find_scenario(scenario_path).resolve())
    jobs = [(path, s, str((out_dir / f"seed_{s}").resolve()), overrides, video, False, None, log) for s in todo]

    def on_result(i, row):
        rows[todo[i]] = row
        write(False)

    run_many(jobs, workers or default_jobs(), f"validate {Path(scenario_path).stem}", on_result, backend)
    return write(True)


def merge(dirs: list[Path], out_dir: Path, force: bool = False) -> dict:
    """Combine validate outputs of one scenario (shards, or runs of other seeds) into ``out_dir``: the seed folders
    copied, one ``summary.json`` over all of them, as one validate of the union of seeds would have written it."""
    heads = []
    for d in dirs:
        s = read_json(Path(d) / "summary.json")
        if s is None:
            raise FileNotFoundError(f"{d}: no summary.json (a validate output folder?)")
        if not s.get("complete"):
            raise ValueError(f"{d}: its run did not finish (summary.json complete: false); finish it with --resume")
        heads.append(s)
    scn = [h.get("provenance", {}).get("scenario") for h in heads]
    if any(x != scn[0] for x in scn):
        raise ValueError("merge: the folders were run from different scenarios or overrides")
    seeds = sorted(s for h in heads for s in h["seed_list"])
    if len(set(seeds)) != len(seeds):
        raise ValueError("merge: a seed appears in more than one folder")
    out_dir = Path(out_dir)
    if out_dir.exists() and (seed_dirs(out_dir) or (out_dir / "summary.json").exists()):
        if not force:
            raise ValueError(f"--out {out_dir}: holds results already; --force deletes them first")
        for d in seed_dirs(out_dir).values():
            shutil.rmtree(d)
    rows = {}
    for d, h in zip(dirs, heads):
        for s in h["seed_list"]:
            src = Path(d) / f"seed_{s}"
            rows[s] = read_json(src / "metrics.json") or {"seed": s, "success": False,
                                                           "error": "no metrics.json in its folder"}
            if src.is_dir():
                shutil.copytree(src, out_dir / f"seed_{s}")
    head = _summary_head(heads[0]["scenario"], seeds, heads[0]["overrides"], {**provenance(None), "scenario": scn[0]},
                         shard=None, resumed_seeds=[], merged_from=[str(d) for d in dirs])
    return _write_summary(out_dir, rows, seeds, head, True)


def _summary_head(scenario: str, seeds: list[int], overrides: list[str], prov: dict, **extra) -> dict:
    """What summary.json says of the run besides its statistics: which scenario, seeds and overrides, provenance."""
    return {"scenario": scenario, "seeds": seeds_field(seeds), "seed_list": seeds, "overrides": overrides,
            **extra, "provenance": prov}


def _write_summary(out_dir: Path, rows: dict[int, dict], seeds: list[int], head: dict, complete: bool) -> dict:
    """summary.json over the seeds that have a row so far (in seed order), written whole."""
    summary = summarize([rows[s] for s in seeds if s in rows])
    summary.update(head, complete=complete, n_planned=len(seeds))
    atomic.write_json(out_dir / "summary.json", summary)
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
          workers: int | None = None, resume: bool = False, force: bool = False) -> list[dict]:
    """Cartesian product of ``key=v1,v2,...`` settings; one validate per setting. A sweep chooses settings, so it
    runs on development seeds only (``eval_sets``)."""
    from .eval_sets import require

    require(seeds, "development", "sweep")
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
        summ = validate(scenario_path, seeds, out_dir / tag, overrides, workers, resume=resume, force=force)
        row = {k: v for k, v in combo}
        row["success_rate"] = summ["success_rate"]
        for m, v in summ.items():
            if isinstance(v, dict) and "mean" in v:
                row[f"{m}_mean"] = v["mean"]
        rows.append(row)
    keys = list(rows[0].keys())
    with atomic.replacing(out_dir / "sweep.csv") as tmp, open(tmp, "w", newline="") as f:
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
