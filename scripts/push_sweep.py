"""Experiment: push survival over a whole gait cycle. Walking at --vx, one instant push of --dv m/s in each of the
four directions at --phases times spread over 0.9 s (two steps) from t = 4 s; prints the survived count and the
pushes that ended in a fall.

usage: python scripts/push_sweep.py --dv 0.3 --vx 0.3 [--set walking.k_cop=3.0 ...] [--jobs 2]
"""
import argparse
import itertools
from multiprocessing import Pool
from pathlib import Path
from tempfile import mkdtemp

from models.config import apply_overrides, from_dict
from g1_stack.scenario import Scenario
from g1_stack.tasks.walk import run_walk

ap = argparse.ArgumentParser()
ap.add_argument("--dv", type=float, default=0.3)
ap.add_argument("--vx", type=float, default=0.3)
ap.add_argument("--phases", type=int, default=9)
ap.add_argument("--set", action="append", default=[])
ap.add_argument("--jobs", type=int, default=2)
a = ap.parse_args()
OUT = Path(mkdtemp(prefix="push_sweep_"))


def one(job):
    t, (dx, dy) = job
    raw = {"task": "walk", "scene": {"kind": "flat"},
           "commands": [{"vx": a.vx, "vy": 0, "wz": 0, "duration_s": 6}, {"vx": 0, "vy": 0, "wz": 0, "duration_s": 1}],
           "pushes": [{"t_s": t, "dv_mps": [dx * a.dv, dy * a.dv, 0.0]}]}
    scn = from_dict(Scenario, apply_overrides(raw, a.set), "")
    scn.name = "push"
    m = run_walk(scn, 0, OUT / f"{t:.2f}_{dx:+d}{dy:+d}")
    return t, dx, dy, m["fell"]


if __name__ == "__main__":
    jobs = list(itertools.product([4.0 + 0.9 * i / a.phases for i in range(a.phases)], [(1, 0), (-1, 0), (0, 1), (0, -1)]))
    with Pool(a.jobs) as pool:
        res = pool.map(one, jobs)
    fell = [r for r in res if r[3]]
    print(f"push {a.dv} m/s walking {a.vx} m/s {a.set}: survived {len(res) - len(fell)}/{len(res)}; fell: "
          + " ".join(f"{t:.2f}({dx:+d},{dy:+d})" for t, dx, dy, _ in fell))
