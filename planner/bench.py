"""``g1-stack planner bench``: plans per second (one 64x64 image to a Path3D) with 2 threads and
the peak memory of a process that only loads the planner and plans (``python -m planner.bench``)."""

from __future__ import annotations

import json
import resource
import sys
import time
from pathlib import Path

import numpy as np


def peak_rss_mb() -> float:
    """This process's peak resident memory [MB]: VmHWM, which starts afresh at exec (ru_maxrss
    of a child can carry its parent's peak)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def bench(checkpoint: Path, n: int = 50, threads: int = 2, n_samples: int = 8, steps: int = 10,
          device: str = "cpu") -> dict:
    from .policy import DiffusionPlanner

    planner = DiffusionPlanner(checkpoint, threads=threads, device=device)
    rng = np.random.default_rng(0)
    K = np.array([[57.73, 0, 31.5], [0, 57.73, 31.5], [0, 0, 1]])
    T = np.eye(4)
    T[:3, 3] = [0, 0, 1.2]
    imgs = rng.integers(0, 255, (n + 5, 64, 64, 3), dtype=np.uint8)
    for i in range(5):
        planner.plan(imgs[i], "explore", n_samples=n_samples, steps=steps)
    ts = []
    for i in range(n):
        t0 = time.perf_counter()
        p = planner.plan(imgs[5 + i], ("explore", "goal_nav", "pregrasp")[i % 3], n_samples=n_samples, steps=steps)
        p.lift(T, K)
        ts.append(time.perf_counter() - t0)
    return {"plan_hz": float(1.0 / np.mean(ts)), "plan_ms_median": float(np.median(ts) * 1e3),
            "plan_ms_p99": float(np.percentile(ts, 99) * 1e3), "threads": threads, "samples": n_samples,
            "sampler": f"ddim {steps} steps", "peak_rss_mb": peak_rss_mb(),
            "checkpoint": str(checkpoint), "device": str(planner.device)}


def bench_subprocess(checkpoint: Path, **kw) -> dict:
    """Run ``bench`` in a fresh interpreter so its peak memory is the planner's alone."""
    import subprocess

    args = [sys.executable, "-m", "planner.bench", str(checkpoint), json.dumps(kw)]
    out = subprocess.run(args, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


if __name__ == "__main__":
    print(json.dumps(bench(Path(sys.argv[1]), **json.loads(sys.argv[2] if len(sys.argv) > 2 else "{}"))))
