"""Experiment: per single support, how the heading is lost (ground truth, printing only).

For each step: the stance sole's yaw slip over the single support, the swing sole's landing yaw against its planned
target, the pelvis yaw change against the command's (wz x step period), and the stance sole's yaw against its plan;
then per stance side the means from 2.5 s on.

usage: python scripts/yaw_diag.py --cmd 0.3,-0.1,-0.4 --dur 6 [--set walking.k_cop=3.0 ...]
"""
import argparse
from pathlib import Path
from tempfile import mkdtemp

import numpy as np

from control.locomotion import walking as W
from models.config import apply_overrides, from_dict
from g1_stack.robot import mujoco_backend as MB
from g1_stack.scenario import Scenario
from g1_stack.tasks.walk import run_walk
from models.g1 import constants as C

ap = argparse.ArgumentParser()
ap.add_argument("--cmd", default="0.3,-0.1,-0.4", help="vx,vy,wz held after 1 s of standing")
ap.add_argument("--dur", type=float, default=6.0)
ap.add_argument("--set", action="append", default=[])
a = ap.parse_args()
vx, vy, wz = map(float, a.cmd.split(","))
raw = {"task": "walk", "scene": {"kind": "flat"},
       "commands": [{"vx": vx, "vy": vy, "wz": wz, "duration_s": a.dur}], "pushes": []}
scn = from_dict(Scenario, apply_overrides(raw, a.set), "")
scn.name = "yaw_diag"
sim = {}
read = MB.MujocoRobot.read


def read_and_keep(self):
    sim["d"], sim["m"] = self.data, self.model
    return read(self)


def wrap(x):
    return float(np.arctan2(np.sin(x), np.cos(x)))


def sole_yaw(side):
    R = sim["d"].xmat[sim["m"].body(C.FOOT_BODIES[side]).id].reshape(3, 3)
    return float(np.arctan2(R[1, 0], R[0, 0]))


def pelvis_yaw():
    q = sim["d"].qpos[3:7]
    return float(np.arctan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2)))


step = W.WalkingController.step
state = {"key": None, "start": None, "rows": []}


def step_and_log(self, st, t):
    out = step(self, st, t)
    ph = self.phase
    key = (ph.kind, self.steps)
    if key == state["key"]:
        return out
    state["key"] = key
    if ph.kind == "ss":
        sw = "left" if ph.to == "right" else "right"
        state["start"] = (t, ph.to, sw, sole_yaw(ph.to), pelvis_yaw(), ph.swing_to[2], ph.feet[ph.to][2])
    elif ph.kind == "ds" and state["start"] is not None:
        t0, stn, sw, y0, p0, target, planned = state["start"]
        slip, land, dp = wrap(sole_yaw(stn) - y0), wrap(sole_yaw(sw) - target), wrap(pelvis_yaw() - p0)
        off_plan = wrap(sole_yaw(stn) - planned)
        state["rows"].append((t0, stn, slip, land, dp))
        print(f"t={t0:5.2f} stance {stn:5s} slip {slip:+.3f}  swing lands {land:+.3f} off target  pelvis "
              f"{dp:+.3f} (command {wz * self.cfg.gait.step_period_s:+.3f})  stance off plan {off_plan:+.3f} rad")
    return out


MB.MujocoRobot.read = read_and_keep
W.WalkingController.step = step_and_log
m = run_walk(scn, 0, Path(mkdtemp(prefix="yaw_diag_")))
for side in ("left", "right"):
    rr = np.array([r[2:] for r in state["rows"] if r[1] == side and r[0] > 2.5])
    if len(rr):
        print(f"{side} stance: slip {rr[:, 0].mean():+.3f}, swing lands {rr[:, 1].mean():+.3f} off, pelvis "
              f"{rr[:, 2].mean():+.3f} rad per step (mean of {len(rr)})")
print(f"fell {m['fell']}  vel_tracking_rms {m['vel_tracking_rms']}  yaw_rate_tracking_rms {m['yaw_rate_tracking_rms']}")
