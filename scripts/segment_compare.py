"""Experiment: two walk_random validate folders (A, B) seed by seed, per command segment: the yaw-rate RMS (gait-cycle
averaged, as in metrics.json) by kind of command (stop, turn, walk, mixed; F: 0.4 m/s or more forward).

usage: python scripts/segment_compare.py runs/A runs/B
"""
import glob
import json
import sys
from collections import defaultdict

import numpy as np

from g1_stack.scenario import WalkSim
from g1_stack.tasks.walk import _tracking

WINDOW_S = 0.86  # two steps, as the walk task's metrics


def kind(c) -> str:
    if max(map(abs, c[:3])) < 1e-6:
        k = "stop"
    elif abs(c[0]) + abs(c[1]) < 1e-6:
        k = "turn"
    else:
        k = "walk" if abs(c[2]) < 1e-6 else "mixed"
    return k + ("F" if abs(c[0]) >= 0.4 else "")


def segments(folder: str) -> dict:
    out = {}
    for f in sorted(glob.glob(folder + "/seed_*/metrics.json")):
        m = json.load(open(f))
        tr = np.load(f.replace("metrics.json", "trace.npz"))
        T, V, CM = tr["t"], tr["v"], tr["cmd"]
        ch = [WalkSim.stand_before_s]
        for c in m["commands"]:
            ch.append(ch[-1] + c[3])
        for i, c in enumerate(m["commands"]):
            k = (T >= ch[i]) & (T < ch[i + 1])
            if k.sum() >= 10:
                y, _ = _tracking(T[k], V[k, 2:3], CM[k, 2:3], [ch[i]], WINDOW_S)
                out[(m["seed"], i)] = (kind(c), y)
    return out


a, b = segments(sys.argv[1]), segments(sys.argv[2])
acc = defaultdict(lambda: ([], []))
for key, (k, ya) in a.items():
    if key in b and np.isfinite(ya) and np.isfinite(b[key][1]):
        acc[k][0].append(ya)
        acc[k][1].append(b[key][1])
for k, (x, y) in sorted(acc.items()):
    print(f"{k:7s} n={len(x):3d} yaw-rate RMS A {np.sqrt(np.mean(np.square(x))):.3f} B {np.sqrt(np.mean(np.square(y))):.3f}")
