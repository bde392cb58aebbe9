"""Experiment: the controller's base velocity against the simulator's truth per tick, on a walk with one push
(ground truth for printing only): error RMS / max and the tick-to-tick change (the chatter) of the estimate and of
the truth, before the push, 1.5 s after it, and overall.

usage: python scripts/vel_diag.py [--vx 0.5 --dv 0.3 --pt 5.0 --dir 0,1] [--set walking.base_vel_crossover_hz=10]
"""
import argparse
import json

import numpy as np
import pinocchio as pin

import g1_stack.tasks.walk as TW
from control.locomotion import walking as W
from models.config import apply_overrides, from_dict
from g1_stack.scenario import Scenario

ap = argparse.ArgumentParser()
ap.add_argument("--set", action="append", default=[])
ap.add_argument("--dv", type=float, default=0.5, help="push [m/s]")
ap.add_argument("--vx", type=float, default=0.3, help="forward command [m/s]")
ap.add_argument("--pt", type=float, default=4.0, help="push time [s]")
ap.add_argument("--dir", default="0,1", help="push direction x,y (world)")
a = ap.parse_args()
dx, dy = map(float, a.dir.split(","))
raw = {"task": "walk", "scene": {"kind": "flat"},
       "commands": [{"vx": a.vx, "vy": 0, "wz": 0, "duration_s": 6}, {"vx": 0, "vy": 0, "wz": 0, "duration_s": 1}],
       "pushes": [{"t_s": a.pt, "dv_mps": [dx * a.dv, dy * a.dv, 0.0]}]}
scn = from_dict(Scenario, apply_overrides(raw, a.set), "")
scn.name = "vel_diag"

box = {}
make_robot = TW.make_robot


def _make_robot(*args, **kw):  # keep the simulator's handle for the truth
    box["robot"] = make_robot(*args, **kw)
    return box["robot"]


log = []
step = W.WalkingController.step


def _step(self, state, t):
    out = step(self, state, t)
    e = self.odometry._last
    R = pin.Quaternion(np.array(e.q[3:7])).toRotationMatrix()
    log.append([t, *(R @ e.v[0:3]), *box["robot"].data.qvel[0:3]])
    return out


TW.make_robot = _make_robot
W.WalkingController.step = _step
m = TW.run_walk(scn, 0, None)
L = np.array(log)
T, est, tru = L[:, 0], L[:, 1:4], L[:, 4:7]


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


for lo, hi, name in ((2.5, a.pt, "before push"), (a.pt, a.pt + 1.5, "1.5 s after push"), (T[0], T[-1], "all")):
    k = (T >= lo) & (T < hi)
    err = est[k, :2] - tru[k, :2]
    hf = np.diff(est[k, :2], axis=0)
    ht = np.diff(tru[k, :2], axis=0)
    print(f"{name:18s} xy err rms {rms(err):.3f} max {np.abs(err).max():.2f}  tick-to-tick rms {rms(hf):.4f} "
          f"max {np.abs(hf).max():.3f}  (truth: {rms(ht):.4f} max {np.abs(ht).max():.3f})")
print(json.dumps({k: m[k] for k in ("fell", "fall_time_s", "vel_tracking_rms", "yaw_rate_tracking_rms")}))
