"""``g1-stack planner data``: labelled shards written in parallel; a shard that exists is skipped, so an
interrupted run resumes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .. import K_WAYPOINTS
from ..data import write_shard
from .labels import samples_from_scene


def generate(out_dir: Path, seeds_per_task: dict[str, range], views_per_scene: dict[str, int],
             scenes_per_shard: int = 10, workers: int = 2, family: str = "plain") -> dict:
    """Write shards for every task from scenes of ``family`` (``plain`` or ``train``; ``novel`` is for evaluation
    only); existing shards are kept (resume)."""
    if family not in ("plain", "train"):
        raise ValueError(f"--family {family!r}: training data come from plain or train scenes; novel is held out "
                         "for evaluation")
    old = json.loads((out_dir / "manifest.json").read_text()) if (out_dir / "manifest.json").is_file() else {}
    if old and old.get("family", "plain") != family:
        raise ValueError(f"{out_dir} holds {old.get('family', 'plain')} scenes; write {family} ones elsewhere")
    from concurrent.futures import ProcessPoolExecutor
    import multiprocessing as mp

    from tqdm import tqdm

    out_dir.mkdir(parents=True, exist_ok=True)
    jobs = []
    for task, seeds in seeds_per_task.items():
        seeds = list(seeds)
        for i in range(0, len(seeds), scenes_per_shard):
            path = out_dir / f"{task}_{i // scenes_per_shard:04d}.npz"
            if not path.exists():
                jobs.append((task, seeds[i:i + scenes_per_shard], views_per_scene[task], str(path), family))
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        for _ in tqdm(pool.map(_shard_job, jobs), total=len(jobs), desc="dataset shards", unit="shard"):
            pass
    counts = {}
    for p in sorted(out_dir.glob("*.npz")):
        if p.name.endswith(".tmp.npz"):
            continue
        with np.load(p) as z:
            counts[p.stem.rsplit("_", 1)[0]] = counts.get(p.stem.rsplit("_", 1)[0], 0) + int(z["task"].shape[0])
    manifest = {"counts": counts, "family": family,
                "seeds": {**old.get("seeds", {}), **{t: [min(s), max(s) + 1] for t, s in seeds_per_task.items()}},
                "views_per_scene": {**old.get("views_per_scene", {}), **views_per_scene}, "k_waypoints": K_WAYPOINTS}
    (out_dir / "manifest.json").write_text(json.dumps(manifest, indent=2))
    return manifest


def _shard_job(args) -> int:
    task, seeds, n_views, path, family = args
    samples = []
    for s in seeds:
        samples += samples_from_scene(task, s, n_views, family)
    if samples:
        write_shard(Path(path), samples)
    return len(samples)


