"""The planner's data set on disk: labelled samples, shards and the subsets they come in. Pure numpy: training reads
these without the simulator (``planner.simdata`` makes them).

Shards: ``DIR/<subset>_<shard>.npz`` (compressed), ``DIR/manifest.json``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class Sample:
    rgb: np.ndarray  # (64, 64, 3) uint8
    trav: np.ndarray  # (64, 64) uint8 {0, 1}
    attn: np.ndarray  # (64, 64) uint8 {0, 1}
    depth: np.ndarray  # (64, 64) float16 [m]
    traj_px: np.ndarray  # (K + 2, 2) float32: K waypoints, then start, then goal [pixels]
    wp_depth: np.ndarray  # (K,) float32, in the task's depth unit (m or cm)
    task: int
    scale: int
    T_world_cam: np.ndarray  # (4, 4)
    goal_world: np.ndarray  # (3,)
    scene_seed: int
    view: int
    target_geom_ids: tuple = ()
    target_item: str = ""  # scene item the attention marks (goal_nav, pregrasp)


# subset (shard prefix) -> (task, views): goal_nav targets any visible object (its attention is given from
# outside, as for a reference image: no attention-predictor loss), goal_table the nearest visible
# table (autonomous goal navigation: the attention predictor learns to pick it)
SUBSETS = {"explore": ("explore", None), "goal_nav": ("goal_nav", None), "goal_table": ("goal_nav", "table"),
           "pregrasp": ("pregrasp", "near"), "pregrasp_far": ("pregrasp", "far")}
GIVEN_ATTENTION_SUBSETS = ("goal_nav",)
DEFAULT_SUBSETS = tuple(k for k in SUBSETS if k != "pregrasp_far")  # what `g1-stack planner data` makes by default

FIELDS = ("rgb", "trav", "attn", "depth", "traj_px", "wp_depth", "task", "scale", "T_world_cam", "goal_world",
          "scene_seed", "view")


def write_shard(path: Path, samples: list[Sample]) -> None:
    arrays = {f: np.stack([np.asarray(getattr(s, f)) for s in samples]) for f in FIELDS}
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    tmp.replace(path)


def load_dir(data_dir: Path | list[Path]) -> dict[str, np.ndarray]:
    """All shards of a folder (or of several: ordered by subset, then folder, then shard) concatenated."""
    dirs = [Path(d) for d in data_dir] if isinstance(data_dir, (list, tuple)) else [Path(data_dir)]
    parts: dict[str, list] = {f: [] for f in FIELDS}
    found = [(p.stem.rsplit("_", 1)[0], i, p.name, p) for i, d in enumerate(dirs) for p in d.glob("*.npz")
             if not p.name.endswith(".tmp.npz")]
    paths = [p for *_, p in sorted(found)]
    missing = [d for i, d in enumerate(dirs) if i not in {f[1] for f in found}]
    if missing:
        d = missing[0]
        raise FileNotFoundError(f"no dataset shards in {d}; make them with `g1-stack planner data --out {d}`")
    parts["subset"] = []  # the shard's subset (explore, goal_nav, pregrasp, pregrasp_far) per sample
    for p in paths:
        with np.load(p) as z:
            for f in FIELDS:
                parts[f].append(z[f])
            parts["subset"].append(np.full(len(z["task"]), p.stem.rsplit("_", 1)[0]))
    return {f: np.concatenate(v) for f, v in parts.items()}
