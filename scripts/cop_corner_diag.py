"""Experiment: where the commanded CoP is clipped in single support, and how fast the stance sole turns then.

Per control tick of single support of a walk_random seed: whether the CoP demand (planned ZMP + DCM feedback) lies
past the sole's support patch along it, across it, both ("corner") or neither, and the stance sole's yaw rate (the
controller's own estimate, from the IMU and the leg kinematics); summed over the whole run, the 2.5 s after each
push, and the rest. (Fourteenth session: on a corner the sole turned at 1.3-1.4 rad/s after the pushes of seeds 30
and 116; control/locomotion/README.md.)

usage: python scripts/cop_corner_diag.py SEED [walking.cop_corner_cut=0 ...]
The run's files go to $WALK_EXP_OUT (default /tmp/cop_corner_SEED).
"""
import json
import os
import sys
from pathlib import Path

import numpy as np

from control.locomotion import walking as W
from g1_stack.scenario import load_scenario
from g1_stack.tasks.walk import run_walk

seed, sets = int(sys.argv[1]), sys.argv[2:]
scn = load_scenario("scenarios/walk_random.yaml", sets)
rec = []
orig_clip, orig_step = W.WalkingController._clip_to_sole, W.WalkingController.step


def clip(self, p, side):
    center, yaw = self._sole_pose(side)
    self._demand = W.G.rot(yaw).T @ (np.asarray(p) - center)
    return orig_clip(self, p, side)


def step(self, st, t):
    self._demand = None
    out = orig_step(self, st, t)
    if self.diag["phase"] == "ss" and self._demand is not None:
        over = np.abs(self._demand) > self.cfg.cop_half_m
        rec.append((t, self.diag["steps"], over[0], over[1], self._sole_pose(self.diag["stance"])[1]))
    return out


W.WalkingController._clip_to_sole, W.WalkingController.step = clip, step
m = run_walk(scn, seed, Path(os.environ.get("WALK_EXP_OUT", f"/tmp/cop_corner_{seed}")))
r = np.array(rec, float)
t, n, cx, cy, yaw = r[:, 0], r[:, 1], r[:, 2] > 0, r[:, 3] > 0, r[:, 4]
rate = np.zeros_like(yaw)
same = np.diff(n) == 0  # within one single support
rate[1:][same] = np.abs(np.angle(np.exp(1j * np.diff(yaw))))[same] / np.diff(t)[same]
post = np.zeros(len(t), bool)
for p in m["pushes"]:
    post |= (t > p[0]) & (t < p[0] + 2.5)
for name, k in (("all", np.ones(len(t), bool)), ("post-push", post), ("other", ~post)):
    for lab, c in (("none", ~cx & ~cy), ("along", cx & ~cy), ("across", ~cx & cy), ("corner", cx & cy)):
        kk = k & c
        print(f"{name:9s} {lab:6s} share {kk.sum() / max(k.sum(), 1):.2f}  "
              f"mean |yaw rate| {rate[kk].mean() if kk.any() else 0.0:.2f} rad/s")
print(json.dumps({k: m[k] for k in ("fell", "vel_tracking_rms", "yaw_rate_tracking_rms", "foot_slip_m")}))
