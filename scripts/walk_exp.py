"""Experiment: a command sequence + pushes through the real walk task runner (safety layer
included), with a per-step printout of the controller's diagnostics (ground truth for printing).

usage: python scripts/walk_exp.py --seq "0.3,0,0,4;0,0.2,0,4" --push "6,0,0.3" [--set walking.k_step=1]
       python scripts/walk_exp.py --yaml scenarios/walk_velocity.yaml [--quiet]
       python scripts/walk_exp.py --yaml scenarios/walk_random.yaml --seed 16
The run's files go to $WALK_EXP_OUT (default /tmp/walk_exp): give parallel runs their own.
"""
import argparse
import json
import os
from pathlib import Path

import numpy as np

from control.locomotion import walking as W
from models.config import from_dict, apply_overrides
from g1_stack.scenario import Scenario, load_scenario
from g1_stack.tasks.walk import run_walk

ap = argparse.ArgumentParser()
ap.add_argument("--seq", default="")
ap.add_argument("--push", action="append", default=[])
ap.add_argument("--yaml", default="")
ap.add_argument("--set", action="append", default=[])
ap.add_argument("--quiet", action="store_true")
ap.add_argument("--seed", type=int, default=0, help="scene seed (and the drawn sequence of a random_commands file)")
ap.add_argument("--tail", type=float, default=3.0, help="print the steps this long before a fall")
ap.add_argument("--all", action="store_true", help="print every step, fall or not")
a = ap.parse_args()

if a.yaml:
    scn = load_scenario(a.yaml, a.set)
else:
    raw = {"task": "walk", "scene": {"kind": "flat"}, "commands": [], "pushes": []}
    for s in a.seq.split(";"):
        vx, vy, wz, d = map(float, s.split(","))
        raw["commands"].append({"vx": vx, "vy": vy, "wz": wz, "duration_s": d})
    for p in a.push:
        t, dx, dy = map(float, p.split(","))
        raw["pushes"].append({"t_s": t, "dv_mps": [dx, dy, 0.0]})
    raw = apply_overrides(raw, a.set)
    scn = from_dict(Scenario, raw, "")
    scn.name = "exp"

lines = []
orig = W.WalkingController.step
state = {"last": None}


def step(self, st, t):
    out = orig(self, st, t)
    dg = self.diag
    key = (dg["phase"], dg["steps"])
    if key != state["last"]:
        state["last"] = key
        lines.append((t, f"t={t:6.2f} {dg['phase']:5s} st={dg['stance'][0]} n={dg['steps']:2d} "
                         f"cmd=({self.command[0]:+.2f},{self.command[1]:+.2f},{self.command[2]:+.2f}) "
                         f"exi=({dg['e_xi'][0]:+.3f},{dg['e_xi'][1]:+.3f}) v=({dg['com_vel'][0]:+.2f},{dg['com_vel'][1]:+.2f}) "
                         f"off=({self.swing_offset[0]:+.3f},{self.swing_offset[1]:+.3f}) "
                         f"L=({self.phase.feet['left'][0]:+.2f},{self.phase.feet['left'][1]:+.2f},{self.phase.feet['left'][2]:+.2f}) "
                         f"R=({self.phase.feet['right'][0]:+.2f},{self.phase.feet['right'][1]:+.2f},{self.phase.feet['right'][2]:+.2f})"))
    return out


W.WalkingController.step = step
out = Path(os.environ.get("WALK_EXP_OUT", "/tmp/walk_exp"))
m = run_walk(scn, a.seed, out)
from g1_stack.tasks.walk import _tracking
tr = np.load(out / "trace.npz")
T, V, CM = tr["t"], tr["v"], tr["cmd"]
t0 = scn.walk_sim.stand_before_s
chg = [t0] + list(t0 + np.cumsum([c.duration_s for c in scn.commands]))
win = 2 * scn.walking.gait.step_period_s
seg = []
for i, c in enumerate(scn.commands):
    k = (T >= chg[i]) & (T < chg[i + 1])
    if k.sum() > 10:
        v, _ = _tracking(T[k], V[k, :2], CM[k, :2], [chg[i]], win)
        y, _ = _tracking(T[k], V[k, 2:3], CM[k, 2:3], [chg[i]], win)
        seg.append(f"[{c.vx:+.1f},{c.vy:+.1f},{c.wz:+.1f}] v{v:.3f} y{y:.3f}")
print(" | ".join(seg))
if a.all:
    for t, l in lines:
        print(l)
elif not a.quiet:
    if m["fell"]:
        tf = m["fall_time_s"] or 1e9
        for t, l in lines:
            if t > tf - a.tail:
                print(l)
keys = ["fell", "fall_time_s", "vel_tracking_rms", "yaw_rate_tracking_rms", "vel_tracking_rms_instant",
        "yaw_rate_tracking_rms_instant", "distance_m", "max_tilt_rad", "foot_slip_m", "steps", "capture_steps", "real_time_factor"]
print(json.dumps({k: m[k] for k in keys}))
print("safety", {k: v for k, v in m["safety"]["counts"].items() if v})
