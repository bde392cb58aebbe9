"""``g1-stack bench``: speed and capability measured by running the stack, each figure from one process in one run
(ratios are meaningful on a shared, noisy machine; absolute times vary): ``stack`` (physics, IK, ruckig, balance,
camera), ``closed_loop`` (planning and control rates of the closed-loop scenarios), ``walking`` (command and push
ladders, push sweeps, the fast-walking cases). The DDS bridge's is ``g1_stack.bridge.bench``."""

from __future__ import annotations

import time

import numpy as np


def timeit(fn, n: int) -> dict:
    """Median and 99th-percentile wall time of ``n`` calls of ``fn`` [us]."""
    ts = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        fn()
        ts[i] = time.perf_counter() - t0
    return {"median_us": float(np.median(ts) * 1e6), "p99_us": float(np.percentile(ts, 99) * 1e6), "n": n}
