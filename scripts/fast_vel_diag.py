"""Experiment: the controller's CoM velocity against the simulator's truth through the gait cycle, walking forward
at --vx after a slow ramp (--acc m/s^2, so the speed itself is what is measured, not the start). Prints the error's
mean / RMS in 20 ms bins of double support (d) and single support (s), and its RMS over the walk (ground truth for
printing only). --foot-mu and --contact-solref change the *simulated* G1 (its foot spheres' friction, 0.6 in the
menagerie model, which has them take precedence over the floor; the contact's time constant, 0.02 s): diagnostics
of what limits the speed, not settings of the stack.

usage: python scripts/fast_vel_diag.py [--vx 0.7 --acc 0.15] [--foot-mu 1.0] [--contact-solref 0.005] [--set ...]
"""
import argparse
import json

import numpy as np

import g1_stack.sim.scene as SC
import g1_stack.sim.world as WO
import g1_stack.tasks.walk as TW
from control.locomotion import walking as W
from models.config import apply_overrides, from_dict
from g1_stack.scenario import Scenario

ap = argparse.ArgumentParser()
ap.add_argument("--vx", type=float, default=0.7)
ap.add_argument("--acc", type=float, default=0.15, help="the command's forward acceleration limit [m/s^2]")
ap.add_argument("--hold", type=float, default=12.0)
ap.add_argument("--foot-mu", type=float, default=0.0, help="simulated foot friction (0: the model's)")
ap.add_argument("--contact-solref", type=float, default=0.0, help="simulated foot contact time constant (0: the model's)")
ap.add_argument("--set", action="append", default=[])
a = ap.parse_args()
raw = {"task": "walk", "scene": {"kind": "flat"},
       "commands": [{"vx": a.vx, "vy": 0, "wz": 0, "duration_s": a.hold}, {"vx": 0, "vy": 0, "wz": 0, "duration_s": 1}],
       "command_limits": {"max_vx_m_s": max(1.0, a.vx), "max_acc": [a.acc, 0.8, 1.0]}}
scn = from_dict(Scenario, apply_overrides(raw, a.set), "")
scn.name = "fast_vel_diag"

add_scene = SC.add_scene_to_spec


def _add_scene(spec, *args, **kw):
    add_scene(spec, *args, **kw)
    for g in spec.geoms:
        if g.priority == 1:  # the G1's foot spheres
            if a.foot_mu > 0:
                g.friction = [a.foot_mu, 0.005, 0.0001]
            if a.contact_solref > 0:
                g.solref = [a.contact_solref, 1.0]


WO.add_scene_to_spec = _add_scene
box, log = {}, []
make_robot, step = TW.make_robot, W.WalkingController.step


def _make_robot(*args, **kw):  # keep the simulator's handle for the truth
    box["robot"] = make_robot(*args, **kw)
    return box["robot"]


def _step(self, state, t):
    out = step(self, state, t)
    log.append([t, self.phase.kind == "ss", self.t_in, self.diag["com_vel"][0], box["robot"].data.subtree_com[0][0]])
    return out


TW.make_robot, W.WalkingController.step = _make_robot, _step
m = TW.run_walk(scn, 0, None)
L = np.array(log)
T = L[:, 0]
true_v = np.convolve(np.gradient(L[:, 4], T), np.ones(5) / 5, "same")  # finite differences, 10 ms smoothing
err = L[:, 3] - true_v
t0 = scn.walk_sim.stand_before_s  # the walk starts; the ramp reaches --vx a.vx / a.acc later
steady = (T > t0 + a.vx / a.acc) & (T < (m["fall_time_s"] or 1e9) - 0.5)
bins = []
for ss, tag in ((0, "d"), (1, "s")):
    for lo in np.arange(0.0, 0.30, 0.02):
        k = steady & (L[:, 1] == ss) & (L[:, 2] >= lo) & (L[:, 2] < lo + 0.02)
        if k.sum():
            bins.append(f"{tag}{lo:.2f} {err[k].mean():+.2f}/{np.sqrt(np.mean(err[k] ** 2)):.2f}")
print("CoM velocity error mean/RMS by phase time [m/s]:", " ".join(bins))
print(f"RMS over the walk at speed: {np.sqrt(np.mean(err[steady] ** 2)):.3f} m/s ({steady.sum()} ticks)")
end = min(t0 + a.hold, (m["fall_time_s"] or 1e9) - 0.5)
last = (T > end - 4.0) & (T < end)
print(f"achieved forward velocity over the 4 s before {end:.1f} s: {true_v[last].mean():.3f} m/s (truth, CoM)")
print(json.dumps({k: m[k] for k in ("fell", "fall_time_s", "vel_tracking_rms", "yaw_rate_tracking_rms", "foot_slip_m")}))
